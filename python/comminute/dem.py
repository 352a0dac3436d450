"""DEM of the grinding media, as ``comminute dem mill`` and ``comminute dem run`` run it: mills
from keyword arguments (the keys of a ``[mill]`` table: ``diameter_m``, ``speed_fraction``,
``ball_filling``, ``ball_mm``, ``liner``, ``lifters``, ...) or a configuration file, free-form
scenes, and checkpoints to continue a run exactly where it stopped.

Results hold the command's ``--json`` summary (power, collision frequencies, median energies),
the collision energies of each type above the cut-off (J) as arrays, the particles at the end
(in the order of their ids) and the checkpoint (text; :meth:`MillRun.save_checkpoint` writes
it, ``resume=`` takes the text or its file).

>>> import comminute as cm
>>> run = cm.dem_mill(diameter_m=0.15, length_m=0.1, ball_filling=0.2, ball_mm=20,
...                   measure_revolutions=0.5)                  # doctest: +SKIP
>>> run.power_w, run.frequency_per_s                            # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Dict, Mapping, Optional, Union

import numpy as np

from . import _native
from ._results import Result, array
from .materials import LibraryArg, library_spec
from .progress import ProgressArg, reporter
from .simulate import _config

PathArg = Union[str, os.PathLike]


def _resume(resume: Union[None, str, os.PathLike]) -> Optional[str]:
    return None if resume is None else os.fspath(resume) if isinstance(resume, os.PathLike) else resume


@dataclasses.dataclass(eq=False)
class DemRun(Result):
    """A finished DEM run (a mill or a scene): ``summary`` (the command's ``--json``), the
    collision energies (J) above the cut-off per type, the particles at the end (positions and
    velocities ``[n, 3]`` in m and m/s in the lab frame, radii in m) and the checkpoint."""

    summary: Dict[str, Any]
    energies_ball_ball_j: np.ndarray
    energies_ball_wall_j: np.ndarray
    positions_m: np.ndarray
    velocities_m_s: np.ndarray
    radii_m: np.ndarray
    checkpoint: str

    def __post_init__(self) -> None:
        for k in ("energies_ball_ball_j", "energies_ball_wall_j", "radii_m"):
            setattr(self, k, array(getattr(self, k)))
        for k in ("positions_m", "velocities_m_s"):
            setattr(self, k, array(getattr(self, k)).reshape(-1, 3))

    @property
    def frequency_per_s(self) -> float:
        """Collisions per second above the cut-off, both types."""
        return self.summary["collision_frequency_per_s"]

    def save_checkpoint(self, path: PathArg) -> None:
        """Writes the checkpoint (with its checksum) to ``path``, for ``resume=path``."""
        tmp = f"{os.fspath(path)}.part"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(self.checkpoint)
        os.replace(tmp, path)


@dataclasses.dataclass(eq=False)
class MillRun(DemRun):
    """A finished DEM mill: :class:`DemRun` with the powers."""

    @property
    def power_w(self) -> float:
        """The power from the shell torque (W)."""
        return self.summary["power_torque_w"]

    @property
    def power_dissipation_w(self) -> float:
        """The power from the dissipation rate (W)."""
        return self.summary["power_dissipation_w"]


def dem_mill(
    config: Union[None, PathArg, Mapping[str, Any]] = None,
    *,
    progress: ProgressArg = None,
    threads: int = 0,
    allow_large: bool = False,
    resume: Union[None, str, os.PathLike] = None,
    **mill: Any,
) -> MillRun:
    """Runs a DEM mill: a ``dem run`` configuration with a ``[mill]`` table, a dict of
    ``[mill]`` keys, or neither, with the keywords ``mill`` over it (the same keys and checks as
    the TOML table; a bad key raises ``ValueError`` naming it). ``threads``: 0 for all cores
    (the results do not depend on it). ``resume``: a checkpoint of the same mill (its text or
    file) to continue from, for a further measuring window."""
    with reporter(progress, desc="DEM") as report:
        d = _native.dem_mill(
            _config(config), threads=threads, allow_large=allow_large, progress=report, resume=_resume(resume), **mill
        )
    return MillRun._from_native(d)


def dem_scene(
    config: Union[PathArg, Mapping[str, Any]],
    *,
    progress: ProgressArg = None,
    threads: Optional[int] = None,
    resume: Union[None, str, os.PathLike] = None,
    library: LibraryArg = None,
) -> DemRun:
    """Runs a DEM scene: a ``dem run`` configuration with ``[run]`` and ``[[particle]]``
    tables (planes, meshes, a ``[breakage]``), or a dict in that schema, or continues it from a
    checkpoint (``resume``)."""
    with reporter(progress, desc="DEM") as report:
        d = _native.dem_scene(
            _config(config), threads=threads, progress=report, resume=_resume(resume), library=library_spec(library)
        )
    return DemRun._from_native(d)
