"""DEM from Python: mills from keywords or files and scenes give the command line's numbers
(``dem mill`` / ``dem run --json``); particles and energies as arrays; checkpoints continue a
run as the command line's ``--resume`` does."""

import pickle

import numpy as np
import pytest

import comminute as cm

from conftest import EXAMPLES

SMALL = dict(
    diameter_m=0.15, length_m=0.1, ball_filling=0.2, ball_mm=20.0, settle_s=0.05, warmup_revolutions=0.02,
    measure_revolutions=0.3,
)
SMALL_ARGS = [
    "--diameter-m", "0.15", "--length-m", "0.1", "--ball-filling", "0.2", "--ball-mm", "20", "--settle-s", "0.05",
    "--warmup-revolutions", "0.02", "--measure-revolutions", "0.3", "--quiet",
]


def untimed(v):
    if isinstance(v, dict):
        return {k: (None if any(t in k for t in ("wall", "steps_per_s", "threads")) else untimed(x)) for k, x in v.items()}
    if isinstance(v, list):
        return [untimed(x) for x in v]
    if isinstance(v, np.ndarray):
        return untimed(v.tolist())
    return v


def test_a_mill_from_keywords_gives_the_command_line_s_numbers(cli):
    ref = cli("dem", "mill", *SMALL_ARGS, "--json")
    run = cm.dem_mill(**SMALL, threads=1)
    assert untimed(run.summary) == untimed(ref)
    n = ref["n_balls"]
    assert run.positions_m.shape == (n, 3) and run.velocities_m_s.shape == (n, 3)
    assert run.positions_m.dtype == np.float64 and np.allclose(run.radii_m, 0.01)
    # Every ball inside the drum (its axis is y, from 0 to the length).
    r = np.hypot(run.positions_m[:, 0], run.positions_m[:, 2])
    assert r.max() <= 0.075 - 0.01 + 1e-4
    assert run.positions_m[:, 1].min() >= 0.01 - 1e-4 and run.positions_m[:, 1].max() <= 0.1 - 0.01 + 1e-4
    assert run.power_w == ref["power_torque_w"] and run.frequency_per_s == ref["collision_frequency_per_s"]
    # The energies are those of the spectrum above the cut-off.
    assert run.energies_ball_ball_j.min() >= ref["cutoff_j"]
    f_bb = len(run.energies_ball_ball_j) / ref["measured_s"]
    # (the spectrum's window closes half a time step after the measuring window)
    assert np.isclose(f_bb, ref["collision_frequency_ball_ball_per_s"], rtol=1e-4)


def test_a_mill_file_with_keywords_over_it():
    base = cm.dem_mill(EXAMPLES / "dem-lab-mill.toml", measure_revolutions=0.05, warmup_revolutions=0.02, settle_s=0.02)
    assert base.summary["mill"]["measure_revolutions"] == 0.05
    assert base.summary["n_balls"] > 400


def test_a_checkpoint_continues_the_run_as_the_command_line_s_resume(cli, tmp_path):
    cp = tmp_path / "a.json"
    cli("dem", "mill", *SMALL_ARGS, "--checkpoint", cp, "--json")
    ref = cli("dem", "mill", *SMALL_ARGS, "--resume", cp, "--json")
    first = cm.dem_mill(**SMALL)
    assert first.checkpoint == cp.read_text()
    again = cm.dem_mill(**SMALL, resume=first.checkpoint)
    assert untimed(again.summary) == untimed(ref)
    first.save_checkpoint(tmp_path / "b.json")
    from_file = cm.dem_mill(**SMALL, resume=tmp_path / "b.json")
    assert untimed(from_file.summary) == untimed(ref)
    other = dict(SMALL, ball_mm=15.0)
    with pytest.raises(ValueError, match="checkpoint"):
        cm.dem_mill(**other, resume=first.checkpoint)
    with pytest.raises(ValueError, match="checkpoint"):
        cm.dem_mill(**SMALL, resume=first.checkpoint.replace('"format"', '"formats"', 1))


def test_a_scene_gives_the_command_line_s_numbers(cli):
    for name in ("dem-two-balls.toml", "dem-impact-breakage.toml"):
        ref = cli("dem", "run", EXAMPLES / name, "--quiet", "--json")
        run = cm.dem_scene(EXAMPLES / name)
        assert untimed(run.summary) == untimed(ref), name
        assert run.positions_m.shape[1] == 3


def test_a_scene_continues_from_its_checkpoint_as_the_command_line_s_resume(cli, tmp_path):
    cfg = EXAMPLES / "dem-two-balls.toml"
    cp = tmp_path / "s.json"
    cli("dem", "run", cfg, "--quiet", "--checkpoint", cp, "--json")
    ref = cli("dem", "run", cfg, "--quiet", "--resume", cp, "--json")
    first = cm.dem_scene(cfg)
    again = cm.dem_scene(cfg, resume=first.checkpoint)
    assert untimed(again.summary) == untimed(ref)
    assert again.summary["simulated_s"] > first.summary["simulated_s"]


def test_bad_mill_keys_raise_value_error_naming_the_key(cli):
    msg = cli("dem", "mill", *SMALL_ARGS, "--ball-filling", "0.9", ok=False)
    with pytest.raises(ValueError) as e:
        cm.dem_mill(**dict(SMALL, ball_filling=0.9))
    assert "ball_filling" in str(e.value)
    assert msg
    with pytest.raises(ValueError, match="diameter_mm"):
        cm.dem_mill(diameter_mm=150)
    with pytest.raises(ValueError, match="not a mill"):
        cm.dem_mill(EXAMPLES / "dem-two-balls.toml")
    with pytest.raises(ValueError, match="not a scene"):
        cm.dem_scene(EXAMPLES / "dem-lab-mill.toml")


def test_a_stopped_mill_returns_nothing_and_runs_pickle():
    def stop(f):
        if f > 0.1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cm.dem_mill(**SMALL, progress=stop)
    run = cm.dem_mill(**SMALL)
    back = pickle.loads(pickle.dumps(run))
    assert np.array_equal(back.positions_m, run.positions_m) and back.checkpoint == run.checkpoint


def test_an_stl_drum_is_read_and_a_bad_one_named():
    assert cm._native.drum_stl_triangles(str(EXAMPLES / "data" / "chute-20deg.stl"), 1.0) > 0
    with pytest.raises(ValueError, match="reading the drum STL"):
        cm._native.drum_stl_triangles(str(EXAMPLES / "no-such.stl"), 1.0)
