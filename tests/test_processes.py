"""granlog.processes: local worker processes that leave Ctrl-C to the driver."""

from __future__ import annotations

import os
import signal

import dask
import numpy as np

from granlog.processes import compute_on_processes, sigint_ignored, start_method


def _where(k):
    """(k squared, this process's id, its SIGINT disposition is 'ignore')."""
    return k * k, os.getpid(), signal.getsignal(signal.SIGINT) == signal.SIG_IGN


def test_compute_on_processes_runs_on_workers_that_ignore_ctrl_c():
    before = signal.getsignal(signal.SIGINT)
    tasks = [dask.delayed(_where)(k) for k in range(6)]
    out = compute_on_processes(tasks, 2, chunksize=1)
    assert [v for v, _, _ in out] == [k * k for k in range(6)]  # in the order given
    pids = {pid for _, pid, _ in out}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
    assert all(ignored for _, _, ignored in out)
    assert signal.getsignal(signal.SIGINT) is before  # the driver's own is back
    assert signal.getsignal(signal.SIGINT) != signal.SIG_IGN


def test_compute_on_processes_gives_what_the_synchronous_scheduler_gives():
    rng = np.random.default_rng(3)
    parts = [dask.delayed(np.linalg.svd)(rng.normal(size=(20, 5)), compute_uv=False)
             for _ in range(4)]
    here = dask.compute(*parts, scheduler="synchronous")
    there = compute_on_processes(parts, 2)
    for a, b in zip(here, there, strict=True):
        np.testing.assert_array_equal(a, b)


def test_sigint_ignored_restores_the_handler_also_after_an_error():
    before = signal.getsignal(signal.SIGINT)
    try:
        with sigint_ignored():
            assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
            raise RuntimeError("inside")
    except RuntimeError:
        pass
    assert signal.getsignal(signal.SIGINT) is before
    assert start_method() in ("fork", "spawn")
