"""Worker processes on this machine with Ctrl-C left to the driver.

Two places run granlog's work on local processes: Dask's processes scheduler (the
comparison's fits, ``compare_laws(workers=N)``, and the paper job's graph) and a
``LocalCluster`` (sweeps). Their workers share the terminal's process group, so a
Ctrl-C reaches every one of them, and each would print its own traceback next to the
driver's one line. Here they are started with SIGINT ignored, which they inherit and
keep; the driver alone turns Ctrl-C into "interrupted" and stops them.

* :func:`sigint_ignored`: a context in which child processes are started;
* :func:`start_method`: ``"fork"`` on Linux (workers start in milliseconds with
  granlog already imported), else ``"spawn"``;
* :func:`compute_on_processes`: :func:`dask.compute` on such a pool of workers.
"""

from __future__ import annotations

import multiprocessing
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

__all__ = ["sigint_ignored", "start_method", "compute_on_processes"]


@contextmanager
def sigint_ignored() -> Iterator[None]:
    """Start child processes with Ctrl-C ignored (only the driver handles it).

    The children inherit the ignored SIGINT, and the driver stops them cleanly instead.
    The disposition is the process's, so a Ctrl-C pressed while the children start (a
    few milliseconds for forked ones, a second or so for a LocalCluster) is dropped
    (blocking it in this thread would not keep it: NumPy's and SciPy's BLAS threads
    take it and drop it); press it again. Outside the main thread this does nothing
    (signals are the main thread's).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def start_method() -> str:
    """``"fork"`` where it exists and is safe enough (Linux), else ``"spawn"``."""
    if sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods():
        return "fork"
    return "spawn"


def _started() -> None:
    """A task that does nothing: submitted once per worker, it starts them."""


def _ignore_sigint() -> None:
    """Each worker's initializer: Ctrl-C ignored, also in a worker the pool starts later
    (with ``spawn`` it may make them on demand)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def compute_on_processes(tasks: Sequence[Any], workers: int, **kwargs: Any) -> list[Any]:
    """``dask.compute(*tasks)`` on ``workers`` local processes that ignore Ctrl-C.

    The pool is started inside :func:`sigint_ignored` (its workers are made at the first
    submissions), then given to Dask's processes scheduler; it is shut down at the end,
    also when the driver is interrupted (the tasks running then finish, the queued ones
    are cancelled).

    Parameters
    ----------
    tasks : sequence
        Dask collections or delayed objects.
    workers : int
        Processes (at least 1).
    **kwargs
        Passed to :func:`dask.compute` (e.g. ``chunksize=1``).

    Returns
    -------
    list
        The computed values, in the order of ``tasks``.
    """
    import dask  # keeps the modules that import this one light until it is used

    pool = None
    try:
        with sigint_ignored():
            pool = ProcessPoolExecutor(int(workers),
                                       mp_context=multiprocessing.get_context(start_method()),
                                       initializer=_ignore_sigint)
            for started in [pool.submit(_started) for _ in range(int(workers))]:
                started.result()
        return list(dask.compute(*tasks, scheduler="processes", pool=pool, **kwargs))
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
