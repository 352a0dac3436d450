import csv
import pickle

import numpy as np
import pytest

import comminute as cm
from conftest import DATA


def columns(path):
    """The columns of a CSV data file as NumPy arrays (text columns as lists)."""
    rows = [r for r in csv.reader(l for l in path.read_text().splitlines() if l and not l.startswith("#"))]
    head, body = rows[0], rows[1:]
    out = {}
    for k, name in enumerate(head):
        vals = [r[k] for r in body]
        try:
            out[name] = np.array([float(v) for v in vals])
        except ValueError:
            out[name] = vals
    return out


CASES = [
    ("jk", "drop-weight.csv", [], cm.fit_jk, {}),
    ("king", "king-tn.csv", [], cm.fit_king, {}),
    ("alpha", "king-alpha.csv", ["--form", "power"], cm.fit_alpha, {"form": "power"}),
    ("alpha", "king-alpha.csv", ["--form", "linear", "--terms", "size,ln_ecs"], cm.fit_alpha,
     {"form": "linear", "terms": ["size", "ln_ecs"]}),
    ("tavares", "tavares-t10.csv", [], cm.fit_tavares, {}),
    ("beta", "t-family.csv", [], cm.fit_beta, {}),
    ("fracture", "fracture-energies.csv", ["--e-max"], cm.fit_fracture, {"e_max": True}),
    ("austin", "austin-b.csv", [], cm.fit_austin, {}),
    ("rate", "disappearance.csv", [], cm.fit_rate, {}),
]


@pytest.mark.parametrize("cmd,file,args,fit,kwargs", CASES, ids=[c[0] + "-" + "-".join(c[2]) for c in CASES])
def test_fits_match_the_command_line(cli, same, cmd, file, args, fit, kwargs):
    ref = cli("--json", "fit", cmd, "--data", DATA / file, *args)
    from_file = fit(DATA / file, **kwargs)
    same(from_file.to_dict(), ref)
    cols = columns(DATA / file)
    from_columns = fit(**cols, **kwargs)
    from_mapping = fit(cols, **kwargs)
    assert from_columns.to_dict() == from_file.to_dict() == from_mapping.to_dict()
    back = pickle.loads(pickle.dumps(from_file))
    assert type(back) is type(from_file) and back.to_dict() == from_file.to_dict()


def test_fit_results_hold_parameters_errors_and_r2(cli):
    jk = cm.fit_jk(DATA / "drop-weight.csv")
    ref = cli("--json", "fit", "jk", "--data", DATA / "drop-weight.csv")
    assert jk.Axb == pytest.approx(ref["Axb"], rel=1e-12) and jk.A_std_error_pct > 0 and 0.99 < jk.r2 <= 1
    assert [p.size_mm for p in jk.per_size] == [p["size_mm"] for p in ref["per_size"]]
    king = cm.fit_king(DATA / "king-tn.csv")
    assert king.t10.dtype == np.float64 and king.tests == ["T1", "T2", "T3"] and king.per_test[0].test == "T1"
    tav = cm.fit_tavares(e_over_e50=np.array([0.5, 1, 2, 4, 8, 16, 32.0]),
                         t10_pct=[1.1, 2.1, 4.3, 8.4, 15.2, 26.0, 40.1])
    assert tav.A_pct > 0 and tav.b_prime_std_error is not None and tav.n == 7
    frac = cm.fit_fracture(DATA / "fracture-energies.csv")
    assert frac.unit == "j_kg" and "E_max_j_kg" not in frac.to_dict() and frac.E50 > 0


def test_selection_matches_the_command_line(cli, same):
    ref = cli("--json", "fit", "selection", "--data", DATA / "batch-grinding.csv", "--fix", "a=1")
    f = cm.fit_selection(DATA / "batch-grinding.csv", fix={"a": 1.0})
    same(f.to_dict(), ref)
    assert f.parameters["a"].value == 1.0 and "a" not in f.free_parameters
    assert f.correlation.shape == (len(f.free_parameters),) * 2
    assert pickle.loads(pickle.dumps(f)).to_dict() == f.to_dict()


def test_dataframes_give_the_files_numbers():
    pd = pytest.importorskip("pandas")
    for fit, file in [(cm.fit_jk, "drop-weight.csv"), (cm.fit_king, "king-tn.csv"),
                      (cm.fit_selection, "batch-grinding.csv")]:
        df = pd.read_csv(DATA / file, comment="#")
        assert fit(df).to_dict() == fit(DATA / file).to_dict()


def test_bad_data_raises_the_command_lines_message(cli, tmp_path):
    bad = tmp_path / "dw.csv"
    bad.write_text("ecs_kwh_t,t10_pct\n0.1,5\n0.2,105\n0.3,20\n")
    want = cli("fit", "jk", "--data", bad, ok=False)
    with pytest.raises(ValueError) as e:
        cm.fit_jk(bad)
    assert str(e.value).rstrip() == want and "line 3, field 't10_pct'" in want
    with pytest.raises(ValueError, match="^<data>, line 3, field 't10_pct'"):
        cm.fit_jk(ecs_kwh_t=[0.1, 0.2, 0.3], t10_pct=[5, 105, 20])
    with pytest.raises(ValueError, match="field 'ecs_kwh_t'.*must not be negative"):
        cm.fit_jk(ecs_kwh_t=[0.1, -0.2, 0.3], t10_pct=[5, 10, 20])
    with pytest.raises(ValueError, match="missing column 'e_over_e50'"):
        cm.fit_tavares({"e_over_e5": [1, 2, 3], "t10_pct": [1, 2, 3]})
    with pytest.raises(ValueError, match="differ in length"):
        cm.fit_tavares(e_over_e50=[1, 2, 3], t10_pct=[1, 2])
    with pytest.raises(ValueError, match="not both"):
        cm.fit_jk(DATA / "drop-weight.csv", t10_pct=[1, 2, 3])
    with pytest.raises(ValueError, match="unknown parameter 'b'"):
        cm.fit_selection(DATA / "batch-grinding.csv", fix={"b": 1.0})
    with pytest.raises(FileNotFoundError):
        cm.fit_jk(tmp_path / "none.csv")


def test_dataframe_errors_are_named():
    pd = pytest.importorskip("pandas")
    df = pd.DataFrame({"ecs_kwh_t": [0.1, 0.2, float("nan")], "t10_pct": [5.0, 10.0, 20.0]})
    with pytest.raises(ValueError, match="^<DataFrame>, line 4, field 'ecs_kwh_t'"):
        cm.fit_jk(df)
