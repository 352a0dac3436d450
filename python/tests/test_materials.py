import pickle

import pytest

import comminute as cm
from conftest import EXAMPLES


def test_list_matches_the_command_line(cli):
    ref = cli("--json", "materials", "list")["materials"]
    got = cm.list_materials()
    assert [m.name for m in got] == [r["name"] for r in ref]
    assert [m.source for m in got] == [r["source"] for r in ref]
    assert [m.kappa for m in got] == [r["kappa"] for r in ref]
    with_file = cm.list_materials(EXAMPLES / "my-ore.toml")
    ref = cli("--materials", EXAMPLES / "my-ore.toml", "--json", "materials", "list")["materials"]
    assert [m.name for m in with_file] == [r["name"] for r in ref] and with_file[-1].name == "my_ore"


@pytest.mark.parametrize("name", ["copper_ore", "iron_ore_2", "Copper ore"])
def test_lookup_matches_materials_show(cli, name):
    ref = cli("--json", "materials", "show", name)
    m = cm.get_material(name)
    assert m.name == ref["name"] and m.source == ref["source"]
    pairs = {"e_inf_j_kg": "E_inf_j_kg", "d0_mm": "d0_mm", "phi": "phi", "sigma_inf": "sigma_inf",
             "d0_sigma_mm": "d0_sigma_mm", "theta": "theta", "e_max_j_kg": "E_max_j_kg", "gamma": "gamma",
             "density_g_cm3": "density_g_cm3", "beta_shape": "beta_shape", "A_pct": "A_pct", "b_prime": "b_prime",
             "ta_pct": "ta_pct", "jk_ta": "jk_ta", "kappa": "kappa", "dA_mm": "dA_mm", "k": "k",
             "king_alpha": "king_alpha", "bond_wi_kwh_t": "bond_wi_kwh_t", "notes": "notes",
             "kappa_source": "kappa_source"}
    for ours, theirs in pairs.items():
        assert getattr(m, ours) == ref[theirs], ours
    assert list(m.t_family.n) == ref["t_family"]["n"] and list(m.t_family.b) == ref["t_family"]["b"]


def test_user_file_dict_and_library_agree(cli):
    from_file = cm.read_materials(EXAMPLES / "my-ore.toml")[0]
    ref = cli("--materials", EXAMPLES / "my-ore.toml", "--json", "materials", "show", "my_ore")
    assert from_file.e_inf_j_kg == ref["E_inf_j_kg"] and from_file.jk == cm.JkParams(58.0, 0.9)
    again = cm.material_from_dict(from_file.to_dict())
    assert again == from_file
    lib = cm.MaterialLibrary(EXAMPLES / "my-ore.toml")
    assert lib.get("my_ore") == from_file
    assert lib.names()[-1] == "my_ore" and lib.user() == [from_file]
    renamed = cm.material_from_dict({**from_file.to_dict(), "name": "copper_ore", "e_inf_j_kg": 1.0})
    assert lib.with_materials([renamed]).get("copper_ore").e_inf_j_kg == 1.0
    assert cm.get_material("copper_ore").e_inf_j_kg == 60.0


def test_bad_key_and_value_raise_the_command_lines_message(cli, tmp_path):
    text = (EXAMPLES / "my-ore.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("beta_shape", "beta_shap"))
    want = cli("--materials", bad, "materials", "list", ok=False)
    with pytest.raises(ValueError) as e:
        cm.read_materials(bad)
    assert str(e.value).rstrip() == want and "beta_shap" in want and "line" in want
    bad.write_text(text.replace("A_pct = 55.0", "A_pct = 155.0"))
    want = cli("--materials", bad, "materials", "list", ok=False)
    with pytest.raises(ValueError, match="material\\[0\\].A_pct") as e:
        cm.read_materials(bad)
    assert str(e.value).rstrip() == want
    d = cm.get_material("copper_ore").to_dict()
    with pytest.raises(ValueError, match="beta_shap"):
        cm.material_from_dict({**d, "beta_shap": 0.6})
    with pytest.raises(ValueError, match="<dict>: material\\[0\\].d0_mm.*-1"):
        cm.material_from_dict({**d, "d0_mm": -1.0})
    with pytest.raises(ValueError) as e:
        cm.get_material("unobtainium")
    assert str(e.value).rstrip() == cli("materials", "show", "unobtainium", ok=False)
    with pytest.raises(FileNotFoundError):
        cm.read_materials(tmp_path / "none.toml")


def test_materials_and_libraries_pickle():
    m = cm.get_material("granulite")
    assert pickle.loads(pickle.dumps(m)) == m
    lib = cm.MaterialLibrary(EXAMPLES / "my-ore.toml")
    back = pickle.loads(pickle.dumps(lib))
    assert back == lib and back.get("my_ore") == lib.get("my_ore")
