import os
import signal
import threading
import time

import pytest

import comminute as cm
from comminute import _native
from comminute.progress import reporter


def test_callbacks_get_fractions_up_to_one():
    seen = []
    with reporter(seen.append) as report:
        assert _native._progress_probe(4, report) == 4
    assert seen == [0.25, 0.5, 0.75, 1.0]
    with reporter(None) as report:
        assert report is None and _native._progress_probe(3, report) == 3
    with reporter(False) as report:
        assert report is None


def test_a_tqdm_bar_when_asked():
    pytest.importorskip("tqdm")
    with reporter(True, desc="probe") as report:
        assert report is not None
        _native._progress_probe(10, report)
        assert report._bar.n == 1000
    with pytest.raises(TypeError):
        with reporter(3):
            pass


def test_an_exception_in_the_callback_stops_the_run():
    calls = []

    def stop_at_three(f):
        calls.append(f)
        if len(calls) == 3:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        _native._progress_probe(100, stop_at_three)
    assert len(calls) == 3


def test_ctrl_c_raises_keyboard_interrupt_and_stops_the_run():
    seen = []
    # Python's own SIGINT handler, also where the test runs with SIGINT ignored (a background job).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            _native._progress_probe(1000, seen.append, 0.01)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert time.monotonic() - t0 < 5 and 0 < len(seen) < 1000


def test_runs_release_the_interpreter():
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(1)
            time.sleep(0.005)

    t = threading.Thread(target=tick)
    t.start()
    try:
        before = len(ticks)
        _native._progress_probe(20, None, 0.01)
        during = len(ticks) - before
    finally:
        stop.set()
        t.join()
    assert during >= 5


def test_version():
    assert cm.__version__ == _native.__version__ and cm.__version__.count(".") == 2
