"""The cost of a Python call against the command line for the same work: a JK fit, a batch
population balance, and the main job on spectra tables (no DEM) and on a small DEM mill.

For each, the median wall time of ``repeats`` runs, alternating the three ways:
- ``cli``: ``comminute ... --json`` as a process (start, read, compute, print JSON);
- ``python``: the call in a running interpreter (the package already imported);
- ``python_process``: ``python -c "import comminute; ..."`` as a process (interpreter start,
  import and call), the like-for-like of the command line.

Run from the repository root, the package installed and the release binary built:

    python python/benchmarks/overhead.py [--repeats 15] [--bin target/release/comminute]
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import comminute as cm

REPO = Path(__file__).resolve().parents[2]
SMALL_MILL = "crates/comminute-cli/tests/golden/simulate-small-mill.toml"

CASES = {
    "fit jk": (["fit", "jk", "--data", "examples/data/drop-weight.csv"], "cm.fit_jk('examples/data/drop-weight.csv')"),
    "pbm batch": (["pbm", "batch", "examples/batch-austin.toml"], "cm.pbm_batch('examples/batch-austin.toml')"),
    "simulate (spectra tables)": (
        ["simulate", "examples/simulate-from-spectra.toml", "--quiet", "--out", "{tmp}/s"],
        "cm.simulate('examples/simulate-from-spectra.toml')",
    ),
    "simulate (small DEM mill)": (
        ["simulate", SMALL_MILL, "--quiet", "--out", "{tmp}/m"],
        f"cm.simulate('{SMALL_MILL}')",
    ),
}


def timed(f):
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--bin", default=str(REPO / "target" / "release" / "comminute"))
    a = ap.parse_args()
    tmp = tempfile.mkdtemp()
    print(f"comminute {cm.__version__}, {a.repeats} repeats, medians (min - max) in ms")
    print(f"{'work':28} {'cli':>22} {'python':>22} {'python_process':>22}")
    for name, (args, call) in CASES.items():
        args = [x.replace("{tmp}", tmp) for x in args]
        ways = {
            "cli": lambda: subprocess.run([a.bin, *args, "--json"], cwd=REPO, check=True, capture_output=True),
            "python": lambda: eval(call, {"cm": cm}),
            "python_process": lambda: subprocess.run(
                [sys.executable, "-c", f"import comminute as cm; {call}"], cwd=REPO, check=True, capture_output=True
            ),
        }
        times = {k: [] for k in ways}
        for k, f in ways.items():  # one warm-up each
            f()
        for _ in range(a.repeats):
            for k, f in ways.items():
                times[k].append(timed(f) * 1e3)
        cells = [f"{statistics.median(t):8.1f} ({min(t):.1f}-{max(t):.1f})" for t in times.values()]
        print(f"{name:28} " + " ".join(f"{c:>22}" for c in cells))


if __name__ == "__main__":
    import os

    os.chdir(REPO)
    main()
