"""Shared fixtures: the repository's examples and the command line, whose ``--json`` output the
tests compare the package's numbers with."""

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"
DATA = EXAMPLES / "data"


def cli_binary() -> Path:
    """The command line: $COMMINUTE_BIN, else target/release/comminute, else target/debug."""
    env = os.environ.get("COMMINUTE_BIN")
    if env:
        return Path(env)
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "comminute"
        if p.exists():
            return p
    pytest.fail("no comminute binary: build it (cargo build --release) or set COMMINUTE_BIN")


def run_cli(*args, ok=True):
    """Runs the command line in the repository root; its JSON (``ok``) or its error message
    (the stderr line after ``error: ``)."""
    p = subprocess.run([str(cli_binary()), *map(str, args)], cwd=REPO, capture_output=True, text=True)
    if ok:
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout)
    assert p.returncode != 0, p.stdout
    msg = p.stderr.strip()
    assert msg.startswith("error: "), msg
    return msg[len("error: "):]


@pytest.fixture
def cli():
    return run_cli


def assert_same(py, ref, path="", skip=("config", "output")):
    """``py`` (a result's ``to_dict()``) equals the command line's JSON ``ref``: every key of
    ``ref`` (but ``skip``), numbers to 1e-12 relative."""
    if isinstance(ref, dict):
        assert isinstance(py, dict), f"{path}: {py!r}"
        for k, v in ref.items():
            if k in skip:
                continue
            assert k in py, f"{path}.{k} missing from {sorted(py)}"
            assert_same(py[k], v, f"{path}.{k}", skip)
    elif isinstance(ref, list):
        py = py.tolist() if isinstance(py, np.ndarray) else py
        assert isinstance(py, list) and len(py) == len(ref), f"{path}: {py!r} != {ref!r}"
        for k, (a, b) in enumerate(zip(py, ref)):
            assert_same(a, b, f"{path}[{k}]", skip)
    elif isinstance(ref, bool) or ref is None or isinstance(ref, str):
        assert py == ref, f"{path}: {py!r} != {ref!r}"
    else:
        assert isinstance(py, (int, float)) and not isinstance(py, bool), f"{path}: {py!r}"
        assert math.isclose(py, ref, rel_tol=1e-12, abs_tol=1e-300), f"{path}: {py!r} != {ref!r}"


@pytest.fixture
def same():
    return assert_same
