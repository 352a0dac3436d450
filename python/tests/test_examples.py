"""The Python examples run (with a short DEM): the script writes its plots, and the notebook's
code cells run in order."""

import json
import os
import subprocess
import sys

import pytest

from conftest import REPO

EXAMPLE = REPO / "examples" / "python"


@pytest.fixture
def quick(monkeypatch):
    monkeypatch.setenv("COMMINUTE_EXAMPLE_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")


def test_the_script_writes_its_plots(quick, tmp_path):
    pytest.importorskip("matplotlib")
    p = subprocess.run(
        [sys.executable, str(EXAMPLE / "lab_mill_study.py"), "--out", str(tmp_path / "out")],
        cwd=REPO, capture_output=True, text=True, env=os.environ.copy(),
    )
    assert p.returncode == 0, p.stderr
    assert "S1 (rate at 1 mm)" in p.stdout and "JK: A =" in p.stdout
    for name in ("spectra.png", "products.png", "rates.png"):
        f = tmp_path / "out" / name
        assert f.stat().st_size > 10_000, name
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_notebook_runs(quick, monkeypatch):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    nb = json.loads((EXAMPLE / "lab_mill_study.ipynb").read_text())
    cells = ["".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code"]
    assert len(cells) == 5
    monkeypatch.chdir(REPO)
    ns: dict = {}
    for src in cells:
        exec(compile(src, "lab_mill_study.ipynb", "exec"), ns)
    assert ns["sim"].k_per_min.size == ns["sim"].sieves_mm.size - 1
    assert ns["run"].power_w > 0
