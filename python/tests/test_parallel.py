"""A study spread over processes: results cross process boundaries (pickled by
``multiprocessing``) and equal those of the calling process."""

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import comminute as cm

from conftest import EXAMPLES


def _batch(path):
    return cm.pbm_batch(path)


def _simulate(path):
    return cm.simulate(path)


def test_results_come_back_from_worker_processes_unchanged():
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter per worker: everything is pickled
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        batches = list(pool.map(_batch, [str(EXAMPLES / "batch-austin.toml")] * 2))
        sims = list(pool.map(_simulate, [str(EXAMPLES / "simulate-from-spectra.toml")]))
    here = cm.pbm_batch(str(EXAMPLES / "batch-austin.toml"))
    for r in batches:
        assert np.array_equal(r.w, here.w)
    sim = cm.simulate(str(EXAMPLES / "simulate-from-spectra.toml"))
    assert np.array_equal(sims[0].retained, sim.retained)
    assert np.array_equal(sims[0].k_per_min, sim.k_per_min)
