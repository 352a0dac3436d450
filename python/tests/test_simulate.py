"""The main job from Python: the same numbers as ``comminute simulate`` / ``sweep`` (their
``--json``), arrays of the right shapes, progress, Ctrl-C, bad input and pickling."""

import os
import pickle
import signal
import threading
import time

import numpy as np
import pytest

import comminute as cm

from conftest import REPO, EXAMPLES

SMALL_MILL = REPO / "crates" / "comminute-cli" / "tests" / "golden" / "simulate-small-mill.toml"
SMALL_SWEEP = REPO / "crates" / "comminute-cli" / "tests" / "golden" / "sweep-small-mill.toml"
TIMING = ("wall_s", "particle_steps_per_s")


def untimed(v):
    """A summary without the machine's measures."""
    if isinstance(v, dict):
        return {k: (None if any(t in k for t in ("wall", "steps_per_s")) else untimed(x)) for k, x in v.items()}
    if isinstance(v, list):
        return [untimed(x) for x in v]
    if isinstance(v, np.ndarray):
        return untimed(v.tolist())
    return v


def test_simulate_from_spectrum_tables_gives_the_command_line_s_numbers(cli, same, tmp_path):
    ref = cli("simulate", EXAMPLES / "simulate-from-spectra.toml", "--out", tmp_path / "o", "--json")
    sim = cm.simulate(EXAMPLES / "simulate-from-spectra.toml")
    same(untimed(sim.summary), untimed(ref), skip=())
    n = len(sim.sieves_mm)
    t = len(sim.times_min)
    assert sim.retained.shape == (t, n) and sim.retained.dtype == np.float64
    assert sim.passing_pct.shape == (t, n)
    assert np.allclose(sim.retained.sum(axis=1), 1.0, atol=1e-6)
    assert sim.k_per_min.shape == (n - 1,) and sim.breakage_function.shape == (n, n - 1)
    assert np.allclose(sim.k_per_min, [r["k_per_min"] for r in ref["k_per_min"]], rtol=1e-12)
    assert sim.dem is None and set(sim.spectra) == {"ball-ball", "ball-wall"}
    assert sim.power_w == 111.4 and sim.S1_per_min == ref["S1_per_min"]
    # The P80 falls as the grinding goes on.
    assert all(b < a for a, b in zip(sim.p80_um, sim.p80_um[1:]))


def test_simulate_of_a_dem_mill_gives_the_command_line_s_numbers_for_any_threads(cli, same, tmp_path):
    ref = cli("simulate", SMALL_MILL, "--out", tmp_path / "o", "--quiet", "--json")
    seen = []
    sim = cm.simulate(SMALL_MILL, threads=1, progress=seen.append)
    same(untimed(sim.summary), untimed(ref), skip=())
    assert seen and seen[-1] == 1.0 and all(b >= a for a, b in zip(seen, seen[1:]))
    assert sim.dem.n_balls == ref["dem"]["n_balls"]
    assert sim.dem.energies_ball_ball_j.dtype == np.float64 and sim.dem.energies_ball_ball_j.min() >= 0
    two = cm.simulate(SMALL_MILL, threads=2)
    assert untimed(two.summary) == untimed(sim.summary)


def test_a_dict_configuration_is_the_same_as_its_file():
    import tomllib

    with open(SMALL_MILL, "rb") as f:
        doc = tomllib.load(f)
    a = cm.simulate(doc)
    b = cm.simulate(SMALL_MILL)
    assert untimed(a.summary) == untimed(b.summary)
    assert "[mill]" in cm.default_config()


def test_bad_input_raises_value_error_with_the_command_line_s_message(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL_MILL.read_text().replace("ball_filling = 0.20", "ball_filing = 0.20"))
    msg = cli("simulate", bad, "--out", tmp_path / "o", ok=False)
    with pytest.raises(ValueError) as e:
        cm.simulate(bad)
    assert str(e.value).strip() == msg
    assert "ball_filing" in str(e.value) and "bad.toml" in str(e.value)
    with pytest.raises(ValueError, match="no \\[sweep\\] table"):
        cm.sweep(SMALL_MILL)
    with pytest.raises(ValueError, match="unobtainium"):
        cm.simulate({**_small_doc(), "material": {"name": "unobtainium"}})
    with pytest.raises(TypeError):
        cm.simulate(3.5)


def _small_doc():
    import tomllib

    with open(SMALL_MILL, "rb") as f:
        return tomllib.load(f)


def test_an_exception_in_the_progress_callback_stops_the_run():
    def stop(f):
        if f > 0.2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cm.simulate(SMALL_MILL, progress=stop)


def test_ctrl_c_stops_a_simulation_with_keyboard_interrupt():
    doc = _small_doc()
    doc["mill"]["measure_revolutions"] = 50.0  # far longer than the test waits
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            cm.simulate(doc, threads=1)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert time.monotonic() - t0 < 30


def test_results_pickle_and_give_plain_dicts():
    sim = cm.simulate(EXAMPLES / "simulate-from-spectra.toml")
    back = pickle.loads(pickle.dumps(sim))
    assert np.array_equal(back.retained, sim.retained)
    assert untimed(back.summary) == untimed(sim.summary)
    assert back.spectra["ball-ball"].energy_j.tolist() == sim.spectra["ball-ball"].energy_j.tolist()
    d = sim.to_dict()
    assert isinstance(d["retained"], list) and d["summary"]["material"] == "copper_ore"


def test_a_sweep_gives_the_command_line_s_numbers_and_reuses_its_cache(cli, tmp_path):
    ref = cli("sweep", SMALL_SWEEP, "--out", tmp_path / "o", "--json")
    seen = []
    sw = cm.sweep(SMALL_SWEEP, cache=tmp_path / "cache", progress=seen.append)
    assert seen[-1] == 1.0
    assert untimed(sw.summary) == untimed(ref)
    assert len(sw.rows) == 4 and sw.header[0] == "material"
    cols = sw.columns()
    assert cols["S1_per_min"].dtype == np.float64 and cols["material"][0] == "copper_ore"
    again = cm.sweep(SMALL_SWEEP, cache=tmp_path / "cache")
    assert again.summary["dem_cached"] == 2 and again.summary["dem_runs"] == 0
    assert [p["S1_per_min"] for p in again.summary["points"]] == [p["S1_per_min"] for p in sw.summary["points"]]
    assert pickle.loads(pickle.dumps(sw)).rows == sw.rows
    pd = pytest.importorskip("pandas")
    df = sw.to_dataframe()
    assert isinstance(df, pd.DataFrame) and len(df) == 4
