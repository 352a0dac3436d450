"""The base of the result classes: plain dataclasses of numbers, strings and NumPy arrays,
picklable, with ``to_dict()`` giving JSON-ready values (the keys of the command line's
``--json`` output)."""

from __future__ import annotations

import dataclasses
from typing import Any, Optional, Sequence

import numpy as np


def plain(value: Any) -> Any:
    """``value`` with NumPy arrays and scalars as lists and numbers, and results as dicts."""
    if isinstance(value, Result):
        return value.to_dict()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def array(values: Any) -> np.ndarray:
    """``values`` as a NumPy ``float64`` array (``None`` entries as NaN)."""
    if isinstance(values, (list, tuple)):
        values = [np.nan if v is None else v for v in values]
    return np.asarray(values, dtype=np.float64)


def optional_array(values: Any) -> Optional[np.ndarray]:
    """``values`` as a ``float64`` array, or ``None``."""
    return None if values is None else array(values)


class Result:
    """Mixin of the result dataclasses: ``to_dict()`` and a readable ``repr``."""

    def to_dict(self) -> dict:
        """The result as a dict of plain Python values (lists for arrays), ready for ``json``."""
        return {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    @classmethod
    def _from_native(cls, d: dict):
        """The result of a native call's dict (whose keys are this class's fields)."""
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = set(d) - names
        if unknown:
            raise TypeError(f"{cls.__name__}: unexpected fields {sorted(unknown)}")
        return cls(**d)


def results(cls, items: Sequence[dict]) -> list:
    """A list of results of class ``cls`` from native dicts."""
    return [cls._from_native(x) if isinstance(x, dict) else x for x in items]
