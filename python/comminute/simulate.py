"""The main job, as ``comminute simulate`` and ``comminute sweep`` run it: the DEM of the mill
(or collision spectra from tables of another DEM code) -> the mechanistic ball mill model of
Tavares & Carvalho (M-40 .. M-43) -> products, rates and the summary.

The configuration is a TOML file or a dict in the same schema (``comminute simulate
--print-config`` shows the embedded default, :func:`default_config` returns it), or ``None``
for that default. Runs release the interpreter, report progress to ``progress`` (see
:mod:`comminute.progress`) and stop on Ctrl-C with ``KeyboardInterrupt``, returning nothing.

>>> import comminute as cm
>>> sim = cm.simulate("examples/simulate-from-spectra.toml")   # doctest: +SKIP
>>> sim.summary["S1_per_min"]                                   # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Dict, List, Mapping, Optional, Union

import numpy as np

from . import _native
from ._results import Result, array
from .materials import LibraryArg, library_spec
from .progress import ProgressArg, reporter

ConfigArg = Union[None, str, os.PathLike, Mapping[str, Any]]
"""A ``simulate`` configuration: a TOML file, a dict in its schema, or ``None`` (the default)."""


def _config(config: ConfigArg) -> Any:
    if config is None or isinstance(config, (str, Mapping)):
        return config
    if isinstance(config, os.PathLike):
        return os.fspath(config)
    raise TypeError(f"config must be a TOML file, a dict or None, not {type(config).__name__}")


def default_config() -> str:
    """The embedded default configuration of :func:`simulate` (TOML text): the CT13 lab mill
    grinding a narrow feed of the built-in copper ore."""
    return _native.default_simulate_config()


@dataclasses.dataclass(eq=False)
class Spectrum(Result):
    """A collision type's energy spectrum as the model used it: bin energies (J), their
    probabilities and the type's frequency (collisions per second above the cut-off)."""

    energy_j: np.ndarray
    probability: np.ndarray
    frequency_per_s: float

    def __post_init__(self) -> None:
        self.energy_j = array(self.energy_j)
        self.probability = array(self.probability)


@dataclasses.dataclass(eq=False)
class DemSpectra(Result):
    """What the DEM run of a simulation gave the model: the collision energies (J) of each type
    above the cut-off, their frequencies, the shell power (W) and the balls."""

    energies_ball_ball_j: np.ndarray
    energies_ball_wall_j: np.ndarray
    frequency_ball_ball_per_s: float
    frequency_ball_wall_per_s: float
    power_w: float
    n_balls: int

    def __post_init__(self) -> None:
        self.energies_ball_ball_j = array(self.energies_ball_ball_j)
        self.energies_ball_wall_j = array(self.energies_ball_wall_j)


@dataclasses.dataclass(eq=False)
class Simulation(Result):
    """A finished simulation.

    ``summary`` is the command's ``summary.json`` (rates, Austin fit, P80s, classes, power).
    ``retained[t, i]`` and ``passing_pct[t, i]`` are the product at ``times_min[t]`` (the feed
    first) in the classes below ``sieves_mm[i]`` (the sink last); ``k_per_min[j]`` is the rate
    of breakable class ``j`` (size ``rate_size_mm[j]``) and ``breakage_function[:, j]`` its
    progeny distribution. ``spectra`` holds the collision spectra per type, ``dem`` the DEM
    run's energies (``None`` for spectra from tables)."""

    summary: Dict[str, Any]
    config_text: str
    sieves_mm: np.ndarray
    times_min: np.ndarray
    retained: np.ndarray
    passing_pct: np.ndarray
    p80_um: List[Optional[float]]
    rate_size_mm: np.ndarray
    k_per_min: np.ndarray
    breakage_function: np.ndarray
    spectra: Dict[str, Spectrum]
    dem: Optional[DemSpectra]

    def __post_init__(self) -> None:
        for k in ("sieves_mm", "times_min", "rate_size_mm", "k_per_min"):
            setattr(self, k, array(getattr(self, k)))
        for k in ("retained", "passing_pct", "breakage_function"):
            setattr(self, k, np.atleast_2d(array(getattr(self, k))))
        self.p80_um = [None if v is None else float(v) for v in self.p80_um]
        self.spectra = {k: v if isinstance(v, Spectrum) else Spectrum._from_native(v) for k, v in self.spectra.items()}
        if isinstance(self.dem, dict):
            self.dem = DemSpectra._from_native(self.dem)

    @property
    def S1_per_min(self) -> Optional[float]:
        """The rate at 1 mm (1/min), log-linear between the class rates."""
        return self.summary.get("S1_per_min")

    @property
    def power_w(self) -> Optional[float]:
        """The shell power (W), when known."""
        return self.summary.get("power_w")


def simulate(
    config: ConfigArg = None,
    *,
    progress: ProgressArg = None,
    threads: int = 0,
    allow_large: bool = False,
    library: LibraryArg = None,
) -> Simulation:
    """Runs the main job on ``config`` (see the module's documentation): the DEM of its mill on
    ``threads`` threads (0: all cores; the results do not depend on it), or its spectra tables,
    then the mechanistic model. ``progress=True`` shows a tqdm bar of the DEM; a mill of more
    than 100,000 balls needs ``allow_large``."""
    with reporter(progress, desc="DEM") as report:
        d = _native.simulate(
            _config(config), threads=threads, allow_large=allow_large, progress=report, library=library_spec(library)
        )
    return Simulation._from_native(d)


@dataclasses.dataclass(eq=False)
class Sweep(Result):
    """A finished sweep: ``summary`` is the command's ``sweep.json`` (per point: S1, the k_i,
    P/M, the scale-up ratios); ``header`` and ``rows`` the table of ``sweep.csv`` (text, full
    precision; :meth:`columns` gives numbers, :meth:`to_dataframe` a pandas DataFrame)."""

    summary: Dict[str, Any]
    header: List[str]
    rows: List[List[str]]
    csv: str

    def columns(self) -> Dict[str, Union[np.ndarray, List[str]]]:
        """The table by column: numbers as ``float64`` arrays (empty cells as NaN), the text
        columns (material, liner, the flags) as lists."""
        out: Dict[str, Union[np.ndarray, List[str]]] = {}
        for k, name in enumerate(self.header):
            cells = [r[k] for r in self.rows]
            try:
                out[name] = np.array([float(c) if c != "" else np.nan for c in cells], dtype=np.float64)
            except ValueError:
                out[name] = cells
        return out

    def to_dataframe(self):
        """The table as a pandas DataFrame (pandas must be installed)."""
        import pandas as pd

        return pd.DataFrame(self.columns())


def sweep(
    config: ConfigArg,
    *,
    cache: Union[None, str, os.PathLike] = None,
    progress: ProgressArg = None,
    allow_large: bool = False,
    library: LibraryArg = None,
) -> Sweep:
    """Runs the ``[sweep]`` grid of ``config``: the DEM of each distinct mill (side by side,
    one thread each), cached in the folder ``cache`` by its mill configuration (``None``: a
    temporary folder, removed afterwards), and the mechanistic model of every point."""
    with reporter(progress, desc="DEM") as report:
        d = _native.sweep(
            _config(config),
            cache=None if cache is None else os.fspath(cache),
            allow_large=allow_large,
            progress=report,
            library=library_spec(library),
        )
    return Sweep._from_native(d)
