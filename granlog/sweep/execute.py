"""Run the tasks of a sweep on Dask: one task per (member, chunk of seeds).

:func:`run_task` is what a worker executes: it runs one plain scene with
:func:`granlog.engine.run_scene`, catches the failures of the model, and either returns the Dataset
(in-memory sweeps) or writes it to the task store and returns a small
:class:`TaskRecord` (archived sweeps: the data never travels back to the client).

:func:`execute` submits the tasks to a ``dask.distributed`` client and yields the
records as tasks finish (``distributed.as_completed``), or, without distributed, runs
them on one of Dask's local schedulers ("threads", "synchronous", "processes").
:func:`dask_client` makes the default cluster: a ``LocalCluster`` with one worker
process (one thread) per core.
"""

from __future__ import annotations

import json
import logging
import os
import re
import time
import traceback
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import xarray as xr

from ..archive import to_netcdf
from ..engine import run_scene
from ..errors import (
    ExecutionError,
    GranlogError,
    SceneError,
    SolverError,
    error_from_record,
)
from ..processes import sigint_ignored
from ..progress import Bar, task_bar
from .plan import Task
from .store import DETAILS_ATTR, ERROR_ATTR, REASON_ATTR, SECONDS_ATTR, STATUS_ATTR

__all__ = ["Task", "TaskRecord", "run_task", "execute", "dask_client", "LOCAL_SCHEDULERS",
           "MODEL_FAILURES", "default_workers", "check_scheduler", "check_workers",
           "CONNECT_TIMEOUT"]

log = logging.getLogger("granlog.sweep")

#: Dask's local schedulers, usable without dask.distributed.
LOCAL_SCHEDULERS = ("threads", "synchronous", "sync", "processes")
#: Failures of the model itself: recorded (and stored) as the task's result.
MODEL_FAILURES = (SolverError, SceneError)


@dataclass
class TaskRecord:
    """What a task reports back: status, reason, compute time, whether it is stored.

    A failed task also names the class of its error (``error``) and its details
    (``details``: seed, step, site, time), so that :meth:`exception` rebuilds the
    same error, with the same attributes, on the caller's side.
    """

    name: str
    member: int
    chunk: int
    status: str  # "ok" | "failed"
    reason: str = ""
    seconds: float = 0.0
    stored: bool = False
    attrs: dict[str, Any] = field(default_factory=dict)
    error: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def exception(self) -> GranlogError:
        """The error of a failed task, as the class it was raised with."""
        if self.error:
            message = self.reason.partition(": ")[2] or self.reason
            return error_from_record(self.error, message, self.details)
        return ExecutionError(self.reason or f"task {self.name} failed")


#: What a task yields to the caller: its record, and its Dataset (None when it failed or
#: was written to the task store).
Outcome = tuple[TaskRecord, xr.Dataset | None]



@contextmanager
def _numba_threads(n: int | None) -> Iterator[None]:
    """Run the compiled kernel with ``n`` threads inside (None: leave Numba's setting)."""
    if n is None:
        yield
        return
    import numba

    old = numba.get_num_threads()
    # numba.config sets NUMBA_NUM_THREADS at import (from the environment): mypy cannot see it
    limit = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
    numba.set_num_threads(max(1, min(int(n), limit)))
    try:
        yield
    finally:
        numba.set_num_threads(old)


def run_task(task: Task, store: str | os.PathLike[str] | None = None,
             numba_threads: int | None = 1) -> TaskRecord | tuple[TaskRecord, xr.Dataset | None]:
    """Run one task (executed on a worker).

    Parameters
    ----------
    task : Task
    store : str, optional
        Task store folder: write the result there as ``<task.name>.nc`` and return only
        the record. Without it, return ``(record, dataset)``.
    numba_threads : int or None
        Threads of the compiled kernel inside the task (default 1: parallelism comes
        from the tasks, and a multi-threaded kernel launched once per output time is
        much slower on a busy machine; None leaves Numba's setting alone).

    Returns
    -------
    TaskRecord, or (TaskRecord, xarray.Dataset or None)
    """
    t0 = time.perf_counter()
    ds = None
    stored_ok = True
    error: str = ""
    details: dict[str, Any] = {}
    try:
        with _numba_threads(numba_threads):
            ds = run_scene(task.scene, progress=False)
        status, reason = "ok", ""
    except MODEL_FAILURES as exc:
        status, reason = "failed", f"{type(exc).__name__}: {exc}"
        error = type(exc).__name__
        if isinstance(exc, SolverError):
            details = {k: v for k, v in exc.detail_dict().items() if v is not None}
    except Exception as exc:  # a bug or a resource problem: reported, never stored
        status, reason = "failed", f"error in task {task.name} ({type(exc).__name__}: {exc})"
        stored_ok = False
        log.error("task %s failed:\n%s", task.name, traceback.format_exc())
    seconds = time.perf_counter() - t0
    attrs = {} if ds is None else {k: v for k, v in ds.attrs.items() if k.startswith("solver_")}
    rec = TaskRecord(task.name, task.member, task.chunk, status, reason, seconds, attrs=attrs,
                     error=error, details=details)
    if store is None:
        return rec, ds
    if stored_ok:
        part = ds if ds is not None else xr.Dataset()
        part.attrs.update({STATUS_ATTR: status, REASON_ATTR: reason, SECONDS_ATTR: seconds})
        if error:
            part.attrs.update({ERROR_ATTR: error, DETAILS_ATTR: json.dumps(details)})
        # the writer takes the NetCDF lock, and writes in-memory data without a client
        to_netcdf(part, Path(store) / f"{task.name}.nc", complevel=1)
        rec.stored = True
    return rec


# ---------------------------------------------------------------------- clients
def _distributed_available() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def default_workers() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


#: Seconds to wait for an existing scheduler before giving up (GRANLOG_CONNECT_TIMEOUT
#: overrides it).
CONNECT_TIMEOUT = 10.0
_ADDRESS = re.compile(r"^(tcp|tls|ucx|inproc|ws|wss)://\S+$|^[\w.\-]+:\d+$")


def _connect_timeout() -> float:
    try:
        return float(os.environ.get("GRANLOG_CONNECT_TIMEOUT", CONNECT_TIMEOUT))
    except ValueError:
        return CONNECT_TIMEOUT


def check_scheduler(scheduler: str | None) -> None:
    """Refuse, before any work, a scheduler value that cannot work.

    Allowed: None (in-process threads), the local Dask schedulers ("threads",
    "synchronous", "sync", "processes"), "local" (a new LocalCluster), an address
    ("tcp://host:port", "host:port") or the path of an existing scheduler file (.json).

    Raises
    ------
    ExecutionError
        Naming the value and the forms allowed.
    """
    if scheduler is None or scheduler in LOCAL_SCHEDULERS or scheduler == "local":
        return
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ExecutionError(f"scheduler = {scheduler!r} is not a scheduler: use 'local', "
                             "'threads', tcp://host:port or a scheduler file (.json)")
    if scheduler.endswith(".json"):
        path = Path(scheduler)
        if not path.is_file():
            raise ExecutionError(
                f"scheduler file {scheduler}: no such file (start the scheduler with "
                f"`dask scheduler --scheduler-file {scheduler}`, or give its address "
                "tcp://host:port)")
        return
    if not _ADDRESS.match(scheduler):
        raise ExecutionError(
            f"scheduler = {scheduler!r} is not a scheduler: use 'local' (a LocalCluster), "
            "'threads' (in-process), an address tcp://host:port, or a scheduler file (.json)")


def check_workers(workers: Any) -> None:
    """Refuse, before any work, a ``workers`` value that is not a count >= 1 (or None).

    Raises
    ------
    ExecutionError
        Naming the value and the allowed range.
    """
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ExecutionError(f"workers = {workers!r} is not a number of workers: allowed "
                             "an integer >= 1 (or None: in-process threads, no cluster)")


@contextmanager
def _quiet_distributed() -> Iterator[None]:
    """Silence distributed's logging (workers stopping while busy warn on close)."""
    dlog = logging.getLogger("distributed")
    level = dlog.level
    dlog.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        dlog.setLevel(level)


@contextmanager
def dask_client(client: Any = None, scheduler: str | None = None,
                workers: int | None = None) -> Iterator[Any]:
    """Yield a ``distributed.Client`` or the name of a Dask local scheduler.

    - ``client`` given: used as is (not closed).
    - ``scheduler`` one of :data:`LOCAL_SCHEDULERS`: that local scheduler (no cluster).
    - ``scheduler`` an address ("tcp://host:8786", or a scheduler file path ending in
      ``.json``): connect to that existing cluster (the cluster is not closed); give up
      after :data:`CONNECT_TIMEOUT` seconds with an :class:`ExecutionError`.
    - ``scheduler = "local"``, or ``workers`` given (without a scheduler): a new
      ``LocalCluster`` of ``workers`` processes (default: one per core) with one thread
      each, closed at the end (the client already active in this process, if any, is
      used instead). With a local scheduler, ``workers`` is its number of threads or
      processes.
    - otherwise (``None``): Dask's threaded scheduler in this process. The kernels release
      the GIL, so a small sweep pays for no cluster and needs no ``__main__`` guard.
    """
    if client is not None:
        yield client
        return
    check_scheduler(scheduler)
    check_workers(workers)
    if scheduler in LOCAL_SCHEDULERS or (scheduler is None and workers is None):
        yield "synchronous" if scheduler == "sync" else (scheduler or "threads")
        return
    if not _distributed_available():
        raise ExecutionError(f"scheduler = {scheduler!r}: dask.distributed is not "
                             "installed (pip install 'granlog[distributed]')")
    from distributed import Client, LocalCluster

    if scheduler not in (None, "local"):
        assert scheduler is not None
        kw = ({"scheduler_file": scheduler} if scheduler.endswith(".json")
              else {"address": scheduler})
        timeout = _connect_timeout()
        try:
            with _quiet_distributed():
                c = Client(**kw, timeout=f"{timeout}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ExecutionError(
                f"scheduler {scheduler!r}: cannot connect within {timeout:g} s "
                f"({type(exc).__name__}: {' '.join(str(exc).split())}); is it running?"
            ) from None
        try:
            yield c
        finally:
            with _quiet_distributed():
                c.close()
        return
    try:
        from distributed import default_client

        yield default_client()
        return
    except ValueError:
        pass
    n = workers or default_workers()
    cluster: Any = None
    local: Any = None
    try:
        with sigint_ignored():
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.CRITICAL)
            local = Client(cluster, set_as_default=False)
        yield local
    finally:
        # workers busy at the end (or interrupted) make the nanny warn while it stops
        # them; the sweep's results are safe by then (a cluster whose client failed to
        # connect is closed too)
        with _quiet_distributed():
            if local is not None:
                local.close()
            if cluster is not None:
                cluster.close()


# ---------------------------------------------------------------------- execution
def execute(tasks: Sequence[Task], runner: Any, *, store: str | os.PathLike[str] | None = None,
            progress: bool | None = None, n_done: int = 0,
            workers: int | None = None) -> Iterator[Outcome]:
    """Run ``tasks`` and yield ``(record, dataset or None)`` as each finishes.

    Parameters
    ----------
    tasks : list of Task
    runner : distributed.Client or str
        A client, or a local scheduler name ("threads", "synchronous", "processes").
    store : str or Path, optional
        Task store folder; tasks write their results there and return records only.
    progress : bool or None
        Progress bar over tasks (None: when stderr is a terminal).
    n_done : int
        Tasks already finished before (the bar starts there).
    workers : int, optional
        Threads/processes of a local scheduler.
    """
    store = None if store is None else str(store)
    bar = task_bar(n_done + len(tasks), progress, "granlog sweep", initial=n_done)
    failed = 0
    try:
        stream = (_execute_distributed(tasks, runner, store) if not isinstance(runner, str)
                  else _execute_local(tasks, runner, store, bar, workers))
        for rec, ds in stream:
            failed += not rec.ok
            if bar is not None:
                if isinstance(runner, str):
                    pass  # the local callback moved the bar already
                else:
                    bar.update(1)
                if failed:
                    bar.set_postfix(failed=failed, refresh=False)
            yield rec, ds
    finally:
        if bar is not None:
            bar.close()


def _unpack(result: TaskRecord | Outcome) -> Outcome:
    return result if isinstance(result, tuple) else (result, None)


def _execute_distributed(tasks: Sequence[Task], client: Any,
                         store: str | None) -> Iterator[Outcome]:
    from distributed import as_completed

    if not tasks:
        return
    token = uuid.uuid4().hex[:8]
    by_key: dict[Any, Task] = {}
    futures: list[Any] = []
    for t in tasks:
        key = f"granlog-sweep-{token}-{t.name}"
        fut = client.submit(run_task, t, store, 1, key=key, pure=False)
        by_key[fut.key] = t
        futures.append(fut)
    seq = as_completed(futures, loop=client.loop)
    del futures  # only as_completed holds the futures: results are released once read
    for fut in seq:
        task = by_key.pop(fut.key)
        try:
            result = fut.result()
        except Exception as exc:  # worker died, cancelled, unpicklable result...
            rec = TaskRecord(task.name, task.member, task.chunk, "failed",
                             f"error running task {task.name} ({type(exc).__name__}: {exc})")
            result = rec
        fut.release()
        yield _unpack(result)


def _execute_local(tasks: Sequence[Task], scheduler: str, store: str | None, bar: Bar | None,
                   workers: int | None) -> Iterator[Outcome]:
    import dask
    from dask.callbacks import Callback

    if not tasks:
        return
    keys: dict[str, Task] = {}
    lazy: list[Any] = []
    for t in tasks:
        key = f"granlog-sweep-{t.name}"
        keys[key] = t
        lazy.append(dask.delayed(run_task, pure=False)(t, store, 1, dask_key_name=key))

    def posttask(key: Any, result: Any, dsk: Any, state: Any, worker_id: Any) -> None:

        if bar is not None and key in keys:
            bar.update(1)

    kw = {} if scheduler == "synchronous" or workers is None else {"num_workers": workers}
    ctx = Callback(posttask=posttask) if bar is not None else nullcontext()
    with ctx:
        results = dask.compute(*lazy, scheduler=scheduler, **kw)
    for r in results:
        yield _unpack(r)
