"""Progress of long runs: one helper for every run that reports progress.

A run that reports progress takes a ``progress`` argument:

* ``None`` or ``False``: no report (Ctrl-C still stops the run);
* ``True``: a tqdm bar when tqdm is installed (no report otherwise);
* a callable: called with the fraction done, a float from 0 to 1, as the run goes.

:func:`reporter` turns that argument into the callable handed to the native run (or ``None``)
and closes a bar it opened when the run ends, however it ends. The native run calls it with
the interpreter attached and checks for signals at each report: Ctrl-C raises
``KeyboardInterrupt``, which stops the run, as does any exception the callable raises.

Example::

    from comminute.progress import reporter

    def run_something(spec, progress=None):
        with reporter(progress, desc="DEM") as report:
            return _native.run_something(spec, progress=report)
"""

from __future__ import annotations

import contextlib
from typing import Any, Callable, Iterator, Optional, Union

ProgressArg = Union[None, bool, Callable[[float], Any]]
"""What a run's ``progress`` argument may be (see the module's documentation)."""

_STEPS = 1000


def have_tqdm() -> bool:
    """Whether tqdm is installed."""
    try:
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return True


class _Bar:
    """A tqdm bar over the fraction done, in steps of a thousandth."""

    def __init__(self, desc: Optional[str]) -> None:
        from tqdm.auto import tqdm

        self._bar = tqdm(total=_STEPS, desc=desc, unit="", bar_format="{l_bar}{bar}| [{elapsed}<{remaining}]")
        self._at = 0

    def __call__(self, fraction: float) -> None:
        at = min(_STEPS, max(0, int(round(fraction * _STEPS))))
        if at > self._at:
            self._bar.update(at - self._at)
            self._at = at

    def close(self) -> None:
        self._bar.close()


class _Clamped:
    """A user's callable, called with fractions clamped to 0..1 and never decreasing."""

    def __init__(self, callback: Callable[[float], Any]) -> None:
        self._callback = callback
        self._last = 0.0

    def __call__(self, fraction: float) -> None:
        f = min(1.0, max(self._last, float(fraction)))
        self._last = f
        self._callback(f)


@contextlib.contextmanager
def reporter(progress: ProgressArg = None, desc: Optional[str] = None) -> Iterator[Optional[Callable[[float], None]]]:
    """The progress callable of a run for its ``progress`` argument (see the module's
    documentation), or ``None`` for no report; ``desc`` labels a tqdm bar."""
    if progress is None or progress is False:
        yield None
        return
    if progress is True:
        if not have_tqdm():
            yield None
            return
        bar = _Bar(desc)
        try:
            yield bar
        finally:
            bar.close()
        return
    if not callable(progress):
        raise TypeError(f"progress must be None, a bool or a callable taking a fraction, not {type(progress).__name__}")
    yield _Clamped(progress)
