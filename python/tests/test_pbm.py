import pickle
import tomllib

import numpy as np
import pytest

import comminute as cm
from conftest import EXAMPLES


def load(name):
    with open(EXAMPLES / name, "rb") as f:
        return tomllib.load(f)


def test_batch_matches_the_command_line(cli, same):
    ref = cli("--json", "pbm", "batch", EXAMPLES / "batch-austin.toml")
    r = cm.pbm_batch(EXAMPLES / "batch-austin.toml")
    same(r.to_dict(), ref)
    assert r.w.shape == (len(ref["times_min"]), len(ref["sieves_mm"])) and r.w.dtype == np.float64
    assert r.times_min.dtype == np.float64 and r.rate_per_min.shape == (len(ref["sieves_mm"]),)
    np.testing.assert_allclose(r.w.sum(axis=1), r.feed_retained.sum(), rtol=1e-12)
    from_dict = cm.pbm_batch(load("batch-austin.toml"))
    np.testing.assert_array_equal(from_dict.w, r.w)
    assert from_dict.config == "<dict>"
    back = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(back.w, r.w)
    assert back.to_dict() == r.to_dict()


@pytest.mark.parametrize("name", ["continuous-ball-mill.toml", "dynamic-ball-mill.toml", "tanks-in-series.toml"])
def test_continuous_matches_the_command_line(cli, same, name):
    ref = cli("--json", "pbm", "continuous", EXAMPLES / name)
    r = cm.pbm_continuous(EXAMPLES / name)
    same(r.to_dict(), ref)
    assert r.product_retained.shape == r.sieves_mm.shape
    assert cm.pbm_continuous(load(name)).to_dict()["product_retained"] == r.to_dict()["product_retained"]
    assert pickle.loads(pickle.dumps(r)).to_dict() == r.to_dict()


def test_circuit_matches_the_command_line(cli, same):
    ref = cli("--json", "pbm", "circuit", EXAMPLES / "circuit-ball-mill.toml")
    r = cm.pbm_circuit(EXAMPLES / "circuit-ball-mill.toml")
    same(r.to_dict(), ref)
    assert set(r.streams) == {"fresh_feed", "mill_feed", "mill_product", "classifier_feed", "recycle", "product"}
    assert r.streams["product"].retained.dtype == np.float64
    assert pickle.loads(pickle.dumps(r)).to_dict() == r.to_dict()
    with pytest.raises(ValueError, match="run it with pbm_circuit"):
        cm.pbm_continuous(EXAMPLES / "circuit-ball-mill.toml")


def test_bad_configurations_raise_the_command_lines_message(cli, tmp_path):
    text = (EXAMPLES / "batch-austin.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("Lambda", "Lamda"))
    want = cli("pbm", "batch", bad, ok=False)
    with pytest.raises(ValueError) as e:
        cm.pbm_batch(bad)
    assert str(e.value).rstrip() == want and "Lamda" in want and "line" in want
    cfg = load("batch-austin.toml")
    cfg["selection"]["austin"]["Lamda"] = cfg["selection"]["austin"].pop("Lambda")
    with pytest.raises(ValueError, match="(?s)^<dict>.*Lamda"):
        cm.pbm_batch(cfg)
    cfg = load("batch-austin.toml")
    cfg["selection"]["austin"]["mu_mm"] = -3.0
    bad.write_text(text.replace("mu_mm = 3.0", "mu_mm = -3.0"))
    want = cli("pbm", "batch", bad, ok=False)
    assert "selection.austin.mu_mm" in want
    with pytest.raises(ValueError) as e:
        cm.pbm_batch(cfg)
    assert str(e.value).rstrip() == want.replace(str(bad), "<dict>")
    with pytest.raises(TypeError):
        cm.pbm_batch(42)
