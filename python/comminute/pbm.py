"""Population balances, as ``comminute pbm batch | continuous | circuit``: from a TOML file or
a dict in the same schema (e.g. ``examples/batch-austin.toml``, ``continuous-ball-mill.toml``,
``circuit-ball-mill.toml``). A bad key or value raises ``ValueError`` naming the key (and the
file and line for a file); a dict is labelled ``<dict>`` in messages."""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Dict, List, Mapping, Optional, Union

import numpy as np

from . import _native
from ._results import Result, array, optional_array
from .materials import LibraryArg, library_spec

ConfigArg = Union[str, os.PathLike, Mapping[str, Any]]
"""A configuration: a TOML file or a dict in its schema."""


def _config(config: ConfigArg) -> Any:
    if isinstance(config, os.PathLike):
        return os.fspath(config)
    if isinstance(config, (str, Mapping)):
        return config
    raise TypeError(f"config must be a TOML file or a dict, not {type(config).__name__}")


def _optional_floats(values: Any) -> List[Optional[float]]:
    return [None if v is None else float(v) for v in values]


@dataclasses.dataclass(eq=False)
class BatchResult(Result):
    """Batch grinding (M-17): ``w[t, i]``, the mass fraction retained in class ``i`` at
    ``times_min[t]`` (classes bounded above by ``sieves_mm``, the sink last), with the rates
    (1/min), the feed and the P80 (mm, ``None`` where undefined) at each time."""

    config: str
    method: str
    breakage: str
    sieves_mm: np.ndarray
    rate_per_min: np.ndarray
    feed_retained: np.ndarray
    times_min: np.ndarray
    w: np.ndarray
    P80_mm: List[Optional[float]]
    mass_balance_error: float

    def __post_init__(self) -> None:
        for k in ("sieves_mm", "rate_per_min", "feed_retained", "times_min"):
            setattr(self, k, array(getattr(self, k)))
        self.w = np.atleast_2d(array(self.w))
        self.P80_mm = _optional_floats(self.P80_mm)
        self.method = str(self.method)


@dataclasses.dataclass(eq=False)
class DynamicResult(Result):
    """A continuous mill in time from empty (M-25): hold-up (t), product rate (t/h) and P80."""

    times_min: np.ndarray
    hold_up_t: np.ndarray
    product_t_per_h: np.ndarray
    product_P80_mm: List[Optional[float]]

    def __post_init__(self) -> None:
        for k in ("times_min", "hold_up_t", "product_t_per_h"):
            setattr(self, k, array(getattr(self, k)))
        self.product_P80_mm = _optional_floats(self.product_P80_mm)


@dataclasses.dataclass(eq=False)
class ContinuousResult(Result):
    """A continuous mill at steady state (M-20, M-21, M-24, M-26): the feed, product (and
    mill contents, where the model has them) as retained fractions per class, rates (t/h),
    P80s (mm), hold-up (t), residence time (min), and the dynamic run of ``[dynamic]``."""

    config: str
    mill: str
    breakage: str
    feed_t_per_h: float
    sieves_mm: np.ndarray
    feed_retained: np.ndarray
    product_retained: np.ndarray
    contents_retained: Optional[np.ndarray]
    product_t_per_h: float
    feed_P80_mm: Optional[float]
    product_P80_mm: Optional[float]
    hold_up_t: Optional[float]
    residence_time_min: Optional[float]
    q_max_per_min: Optional[float]
    recycle_ratio: Optional[float]
    iterations: Optional[int]
    mass_balance_error: float
    dynamic: Optional[DynamicResult]

    def __post_init__(self) -> None:
        for k in ("sieves_mm", "feed_retained", "product_retained"):
            setattr(self, k, array(getattr(self, k)))
        self.contents_retained = optional_array(self.contents_retained)
        if isinstance(self.dynamic, dict):
            self.dynamic = DynamicResult._from_native(self.dynamic)


@dataclasses.dataclass(eq=False)
class Stream(Result):
    """A stream of a circuit: its rate (t/h), retained fractions per class and P80 (mm)."""

    t_per_h: float
    retained: np.ndarray
    P80_mm: Optional[float]

    def __post_init__(self) -> None:
        self.retained = array(self.retained)


@dataclasses.dataclass(eq=False)
class CircuitResult(Result):
    """A closed circuit at steady state (M-25b): the streams ``fresh_feed``, ``mill_feed``,
    ``mill_product``, ``classifier_feed``, ``recycle`` and ``product``, the circulating load (%)
    and the convergence of the solution."""

    config: str
    mill: str
    breakage: str
    configuration: str
    sieves_mm: np.ndarray
    streams: Dict[str, Stream]
    circulating_load_pct: float
    mass_balance_error: float
    convergence: Dict[str, Any]

    def __post_init__(self) -> None:
        self.sieves_mm = array(self.sieves_mm)
        self.streams = {k: v if isinstance(v, Stream) else Stream._from_native(v) for k, v in self.streams.items()}


def pbm_batch(config: ConfigArg, *, library: LibraryArg = None) -> BatchResult:
    """Batch grinding (M-17), solved exactly, at the configuration's ``[output] times_min``."""
    return BatchResult._from_native(_native.pbm_batch(_config(config), library_spec(library)))


def pbm_continuous(config: ConfigArg, *, library: LibraryArg = None) -> ContinuousResult:
    """A continuous mill at steady state, and in time with a ``[dynamic]`` table."""
    return ContinuousResult._from_native(_native.pbm_continuous(_config(config), library_spec(library)))


def pbm_circuit(config: ConfigArg, *, library: LibraryArg = None) -> CircuitResult:
    """A closed grinding circuit: the mill of the configuration and its ``[classifier]``."""
    return CircuitResult._from_native(_native.pbm_circuit(_config(config), library_spec(library)))
