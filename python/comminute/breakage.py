"""Breakage distributions: t_n values of a t-family at one t10 and breakage matrices on any
sieve series, as ``comminute breakage tn`` and ``comminute breakage matrix``."""

from __future__ import annotations

import dataclasses
from typing import Any, Optional, Sequence, Union

import numpy as np

from . import _native
from ._data import optional_table
from ._results import Result, array, optional_array
from .materials import LibraryArg, MaterialArg, library_spec, material_arg


@dataclasses.dataclass(eq=False)
class TnResult(Result):
    """t_n (%) of a t-family at one t10: ``tn_pct[k]`` at ``n[k]``."""

    material: str
    family: str
    t10_pct: float
    n: np.ndarray
    tn_pct: np.ndarray

    def __post_init__(self) -> None:
        self.n = array(self.n)
        self.tn_pct = array(self.tn_pct)


@dataclasses.dataclass(eq=False)
class BreakageMatrixResult(Result):
    """A breakage matrix: ``matrix[i, j]`` is progeny class ``i`` of parent class ``j`` in the
    ``form`` asked (density ``b_ij``, cumulative ``B_ij`` or normalised ``b'_ij``), on the sieves
    ``sieves_mm`` (the upper sizes of the classes, the last class being the sink)."""

    model: str
    form: str
    sieves_mm: np.ndarray
    size_mm: np.ndarray
    t10_pct: Optional[np.ndarray]
    matrix: np.ndarray

    def __post_init__(self) -> None:
        self.sieves_mm = array(self.sieves_mm)
        self.size_mm = array(self.size_mm)
        self.t10_pct = optional_array(self.t10_pct)
        self.matrix = np.atleast_2d(array(self.matrix))


def tn(
    material: MaterialArg,
    t10_pct: float,
    family: str = "beta",
    *,
    alpha: Optional[float] = None,
    table: Any = None,
    n: Optional[Sequence[float]] = None,
    library: LibraryArg = None,
) -> TnResult:
    """t_n (%) of ``material``'s t-family at ``t10_pct``.

    ``family``: ``"beta"`` (the material's incomplete-beta family, M-4), ``"king"`` (M-3, with
    ``alpha`` or the material's) or ``"tabulated"`` (M-5, ``table``: a CSV file, DataFrame or
    mapping with columns ``t10_pct, n, tn_pct``). ``n``: default 1.2, 1.5, 2, 4, 10, 25, 50, 75.
    """
    d = _native.tn(material_arg(material), float(t10_pct), family, alpha, optional_table(table),
                   None if n is None else [float(x) for x in n], library_spec(library))
    return TnResult._from_native(d)


def breakage_matrix(
    model: str = "beta",
    material: Optional[MaterialArg] = None,
    *,
    sieves_mm: Optional[Sequence[float]] = None,
    top_mm: float = 4.75,
    ratio: Union[str, float] = "sqrt2",
    classes: int = 13,
    t10_pct: Optional[float] = None,
    energy_j_kg: Optional[float] = None,
    ecs_kwh_t: Optional[float] = None,
    alpha: Optional[float] = None,
    table: Any = None,
    phi: Optional[float] = None,
    gamma: Optional[float] = None,
    beta: Optional[float] = None,
    delta: float = 0.0,
    form: str = "density",
    library: LibraryArg = None,
) -> BreakageMatrixResult:
    """A breakage matrix (M-6, M-7 or M-8) on a sieve series.

    The sieves: ``sieves_mm`` (explicit, coarsest first) or the geometric series ``top_mm``,
    ``ratio`` (``"sqrt2"``, ``"root4-2"`` or a number > 1) and ``classes`` (sieves, which is
    also the number of classes, the last being the sink).

    ``model``: ``"beta"``, ``"king"`` or ``"tabulated"`` body breakage of ``material`` at one
    ``t10_pct`` for every parent class, or at an impact energy (``energy_j_kg`` or
    ``ecs_kwh_t``: t10 per class from M-10, M-13 and M-2); ``"austin"`` (Klimpel-Austin, M-7,
    ``phi``, ``gamma``, ``beta``, ``delta``); ``"abrasion"`` (M-8, the material's d_A and k).
    ``form``: ``"density"``, ``"cumulative"`` or ``"normalised"``.
    """
    d = _native.breakage_matrix(
        model,
        None if material is None else material_arg(material),
        sieves_mm=None if sieves_mm is None else [float(x) for x in sieves_mm],
        top_mm=float(top_mm),
        ratio=ratio,
        classes=int(classes),
        t10_pct=t10_pct,
        energy_j_kg=energy_j_kg,
        ecs_kwh_t=ecs_kwh_t,
        alpha=alpha,
        table=optional_table(table),
        phi=phi,
        gamma=gamma,
        beta=beta,
        delta=float(delta),
        form=form,
        library=library_spec(library),
    )
    return BreakageMatrixResult._from_native(d)
