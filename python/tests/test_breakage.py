import pickle

import numpy as np
import pytest

import comminute as cm
from conftest import DATA, EXAMPLES


def by_n(ref, ns):
    """The command line's t_n values (keyed by n as text) in the order of ``ns``."""
    return [ref["tn_pct"][f"{n:g}"] for n in ns]


def test_tn_matches_the_command_line(cli):
    ref = cli("--json", "breakage", "tn", "--material", "copper_ore", "--t10", "20")
    r = cm.tn("copper_ore", 20)
    assert r.family == ref["family"] and r.material == "copper_ore"
    assert r.n.dtype == np.float64 and r.n.shape == (8,) and r.tn_pct.shape == (8,)
    np.testing.assert_allclose(r.tn_pct, by_n(ref, r.n), rtol=1e-12)
    ref = cli("--json", "breakage", "tn", "--material", "copper_ore", "--t10", "20", "--family", "king",
              "--alpha", "0.9", "--n", "2,4,25")
    r = cm.tn("copper_ore", 20, "king", alpha=0.9, n=np.array([2, 4, 25]))
    np.testing.assert_allclose(r.tn_pct, by_n(ref, r.n), rtol=1e-12)
    assert r.family == ref["family"]


def test_tabulated_family_from_a_file_and_a_dataframe(cli):
    pd = pytest.importorskip("pandas")
    table = DATA / "jk-t-family-table.csv"
    ref = cli("--json", "breakage", "tn", "--material", "copper_ore", "--t10", "15", "--family", "tabulated",
              "--table", table)
    a = cm.tn("copper_ore", 15, "tabulated", table=table)
    b = cm.tn("copper_ore", 15, "tabulated", table=pd.read_csv(table, comment="#"))
    np.testing.assert_allclose(a.tn_pct, by_n(ref, a.n), rtol=1e-12)
    np.testing.assert_array_equal(a.tn_pct, b.tn_pct)


@pytest.mark.parametrize("args,kwargs", [
    (["--material", "iron_ore_2", "--top-mm", "4.75", "--ratio", "sqrt2", "--classes", "13", "--energy-j-kg", "500"],
     dict(model="beta", material="iron_ore_2", top_mm=4.75, ratio="sqrt2", classes=13, energy_j_kg=500)),
    (["--material", "granulite", "--t10", "20", "--ratio", "root4-2", "--classes", "9", "--form", "cumulative"],
     dict(model="beta", material="granulite", t10_pct=20, ratio="root4-2", classes=9, form="cumulative")),
    (["--model", "austin", "--phi", "0.6", "--gamma", "1.0", "--beta", "4.0", "--sieves-mm", "4.75,3.35,2.36,1.7,1.18"],
     dict(model="austin", phi=0.6, gamma=1.0, beta=4.0, sieves_mm=[4.75, 3.35, 2.36, 1.7, 1.18])),
    (["--model", "abrasion", "--material", "copper_ore", "--form", "normalised", "--classes", "6"],
     dict(model="abrasion", material="copper_ore", form="normalised", classes=6)),
    (["--model", "king", "--material", "copper_ore", "--alpha", "0.8", "--ecs-kwh-t", "0.5", "--ratio", "1.5",
      "--classes", "7"],
     dict(model="king", material="copper_ore", alpha=0.8, ecs_kwh_t=0.5, ratio=1.5, classes=7)),
])
def test_matrices_match_the_command_line(cli, same, args, kwargs):
    ref = cli("--json", "breakage", "matrix", *args)
    r = cm.breakage_matrix(**kwargs)
    n = len(ref["sieves_mm"])
    assert r.matrix.shape == (n, n) and r.matrix.dtype == np.float64 and r.sieves_mm.dtype == np.float64
    same(r.to_dict(), ref)
    assert pickle.loads(pickle.dumps(r)).to_dict() == r.to_dict()


def test_a_material_object_or_dict_is_the_named_material():
    m = cm.get_material("copper_ore")
    a = cm.breakage_matrix("beta", m, t10_pct=25, classes=6)
    b = cm.breakage_matrix("beta", m.to_dict(), t10_pct=25, classes=6)
    c = cm.breakage_matrix("beta", "copper_ore", t10_pct=25, classes=6)
    np.testing.assert_array_equal(a.matrix, c.matrix)
    np.testing.assert_array_equal(b.matrix, c.matrix)
    lib = cm.MaterialLibrary(EXAMPLES / "my-ore.toml")
    assert cm.tn("my_ore", 10, library=lib).material == "my_ore"
    assert cm.tn("my_ore", 10, library=EXAMPLES / "my-ore.toml").material == "my_ore"


def test_bad_inputs_raise_value_errors_with_the_command_lines_text(cli):
    want = cli("breakage", "matrix", "--model", "austin", "--phi", "0.6", "--gamma", "1", "--beta", "4",
               "--sieves-mm", "4.75,-3.35,2.36", ok=False)
    with pytest.raises(ValueError) as e:
        cm.breakage_matrix("austin", phi=0.6, gamma=1, beta=4, sieves_mm=[4.75, -3.35, 2.36])
    assert str(e.value).rstrip() == want.replace("--sieves-mm", "sieves_mm")
    with pytest.raises(ValueError, match="t10_pct must be a percentage between 0 and 100, got 120"):
        cm.tn("copper_ore", 120)
    with pytest.raises(ValueError, match="n values must exceed 1"):
        cm.tn("copper_ore", 20, n=[0.5])
    with pytest.raises(ValueError, match="classes must be at least 2"):
        cm.breakage_matrix("beta", "copper_ore", t10_pct=20, classes=-3)
    with pytest.raises(ValueError, match="material is required"):
        cm.breakage_matrix("beta", t10_pct=20)
    with pytest.raises(ValueError, match="not beta, king, tabulated, austin or abrasion"):
        cm.breakage_matrix("nope", "copper_ore", t10_pct=20)
