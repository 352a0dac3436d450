"""From laboratory data to ball-mill breakage rates, in Python.

1. Characterise the ore: JK A and b from drop-weight results, Tavares' t10 parameters A and b'
   from (E/E50, t10) pairs and the spread of single-particle fracture energies, fitted to the
   CSV files in examples/data.
2. Make it a material: the built-in copper ore with the fitted t10 parameters and spread.
3. DEM of the lab mill of de Carvalho & Tavares (2013): 0.30 x 0.30 m, 25 mm balls, J = 0.30,
   68 % of critical speed, eight square lifters: power and collision energy spectra.
4. The mechanistic ball mill model (M-40 .. M-43) of that ore in that mill: the product over
   time and the breakage rate of every size class.
5. Plots (matplotlib): the spectra, the products and the rates, as PNG files.

Run from the repository root (about two minutes on two cores; COMMINUTE_EXAMPLE_QUICK=1 runs
a short DEM for a smoke test):

    python examples/python/lab_mill_study.py --out lab-mill-study
"""

import argparse
import os
import tomllib
from pathlib import Path

import numpy as np

import comminute as cm

DATA = Path(__file__).resolve().parents[1] / "data"
QUICK = os.environ.get("COMMINUTE_EXAMPLE_QUICK") == "1"


def characterise():
    """Step 1: the fits, with their standard errors and R^2."""
    jk = cm.fit_jk(DATA / "drop-weight.csv")
    tav = cm.fit_tavares(DATA / "tavares-t10.csv")
    frac = cm.fit_fracture(DATA / "fracture-energies.csv")
    print(f"JK: A = {jk.A_pct:.1f} +- {jk.A_std_error_pct:.1f} %, b = {jk.b_t_per_kwh:.3f} t/kWh, "
          f"A*b = {jk.Axb:.1f} +- {jk.Axb_std_error:.1f} (R^2 {jk.r2:.4f})")
    print(f"Tavares t10: A = {tav.A_pct:.1f} %, b' = {tav.b_prime:.4f} (R^2 {tav.r2:.4f})")
    print(f"fracture energies: E50 = {frac.E50:.0f} J/kg, sigma = {frac.sigma:.3f} ({frac.n} particles)")
    return jk, tav, frac


def material(jk, tav, frac):
    """Step 2: the copper ore of the library with the fitted t10 parameters and spread."""
    d = cm.get_material("copper_ore").to_dict()
    d.update(
        name="fitted_ore",
        source="examples/python/lab_mill_study.py: copper_ore with fitted A, b', sigma",
        A_pct=tav.A_pct,
        b_prime=tav.b_prime,
        sigma_inf=frac.sigma,
        jk={"A_pct": jk.A_pct, "b_t_per_kwh": jk.b_t_per_kwh},
    )
    return cm.material_from_dict(d)


def mill_keys():
    """The lab mill's [mill] keys (the embedded default of `comminute simulate`)."""
    mill = tomllib.loads(cm.default_config())["mill"]
    if QUICK:
        mill.update(warmup_revolutions=0.1, measure_revolutions=0.3)
    return mill


def dem(mill):
    """Step 3: the DEM of the lab mill."""
    run = cm.dem_mill(**mill, progress=True)
    s = run.summary
    print(f"DEM: {s['n_balls']} balls, {run.power_w:.1f} W (shell torque), "
          f"{run.frequency_per_s:.0f} collisions/s above {s['cutoff_j'] * 1e3:.1f} mJ")
    return run


def simulate(ore, mill):
    """Step 4: the mechanistic model of the fitted ore in the lab mill (its own DEM run)."""
    cfg = tomllib.loads(cm.default_config())
    cfg["mill"] = mill
    cfg["material"] = {"name": ore.name}
    lib = cm.MaterialLibrary().with_materials([ore])
    sim = cm.simulate(cfg, library=lib, progress=True)
    print(f"S1 (rate at 1 mm) = {sim.S1_per_min:.3f} /min, P80 {sim.p80_um[0]:.0f} -> {sim.p80_um[-1]:.0f} um")
    return sim


def plots(run, sim, out):
    """Step 5: the spectra, the products and the rates."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots()
    for name, e in (("ball-ball", run.energies_ball_ball_j), ("ball-wall", run.energies_ball_wall_j)):
        e = np.sort(e)
        ax.semilogx(e, np.arange(1, e.size + 1) / e.size, label=f"{name} ({e.size} collisions)")
    ax.set(xlabel="collision energy [J]", ylabel="cumulative fraction", title="Lab mill: collision energy spectra")
    ax.legend()
    fig.savefig(out / "spectra.png", dpi=120)
    fig, ax = plt.subplots()
    for t, p in zip(sim.times_min, sim.passing_pct):
        ax.semilogx(sim.sieves_mm, p, marker="o", label=f"{t:g} min")
    ax.set(xlabel="size [mm]", ylabel="passing [%]", title="Products of batch grinding")
    ax.legend()
    fig.savefig(out / "products.png", dpi=120)
    fig, ax = plt.subplots()
    ax.loglog(sim.rate_size_mm, sim.k_per_min, marker="o")
    ax.set(xlabel="size [mm]", ylabel="breakage rate k [1/min]", title="Breakage rates (mechanistic model)")
    fig.savefig(out / "rates.png", dpi=120)
    plt.close("all")
    print(f"plots: {out / 'spectra.png'}, {out / 'products.png'}, {out / 'rates.png'}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("lab-mill-study"), help="folder of the plots")
    a = ap.parse_args()
    jk, tav, frac = characterise()
    ore = material(jk, tav, frac)
    mill = mill_keys()
    run = dem(mill)
    sim = simulate(ore, mill)
    plots(run, sim, a.out)


if __name__ == "__main__":
    main()
