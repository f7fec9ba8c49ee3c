"""Run a sweep (or a scene's seeds as tasks) in memory or into an archive.

:func:`run_sweep` returns the Dataset in memory; :func:`sweep_to_archive` streams each
finished task to a task store next to the archive (:mod:`granlog.sweep.store`),
resumes from it, and combines it into the archive at the end, one block at a time.
Neither prints: progress goes through :mod:`granlog.progress`, and the
:class:`SweepReport` says what was done.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import dask
import xarray as xr

from ..archive import open_archive, to_netcdf
from ..errors import ExecutionError, GranlogError, OutputError, SceneError
from ..grid import format_values
from ..outputs import check_output
from ..progress import status as progress_status
from ..scene import Scene
from .combine import WRITE_CACHE, combine, netcdf_chunk_cache
from .execute import TaskRecord, check_workers, dask_client, execute
from .plan import SweepPlan, Task, plan_sweep
from .store import (
    DETAILS_ATTR,
    ERROR_ATTR,
    REASON_ATTR,
    SECONDS_ATTR,
    STATUS_ATTR,
    TaskStore,
    read_part_attrs,
    store_path,
)

__all__ = ["run_sweep", "sweep_to_archive", "SweepReport", "resolve_workers"]


@dataclass
class SweepReport:
    """What a sweep did: tasks, where they came from, failures and time."""

    n_members: int
    n_tasks: int
    n_from_store: int = 0
    n_computed: int = 0
    failed_members: list[tuple[dict[str, Any], str]] = field(
        default_factory=list)  # (values dict, reason)
    unstored: list[str] = field(default_factory=list)  # names of tasks that errored (retry)
    seconds: float = 0.0
    output: str | None = None
    complete_before: bool = False
    damaged: list[str] = field(default_factory=list)  # parts set aside (recomputed)

    @property
    def ok(self) -> bool:
        return not self.failed_members and not self.unstored

    def summary(self) -> str:
        if self.complete_before:
            head = (f"{self.output} already holds this sweep ({self.n_members} member(s)); "
                    "nothing to do")
        else:
            head = (f"sweep: {self.n_members} member(s), {self.n_tasks} task(s) "
                    f"({self.n_from_store} from the task store, {self.n_computed} computed), "
                    f"{len(self.failed_members)} member(s) failed, {self.seconds:.1f} s")
            if self.output:
                head += f"; wrote {self.output}"
        lines = [head]
        for values, reason in self.failed_members:
            lines.append(f"  failed: {format_values(values) or 'run'}: {reason}")
        if self.unstored:
            lines.append(f"  {len(self.unstored)} task(s) errored and were not stored; "
                         "run again with --resume to retry them")
        if self.damaged:
            lines.append(f"  {len(self.damaged)} damaged part(s) of the task store were set "
                         f"aside and computed again: {', '.join(self.damaged)}")
        return "\n".join(lines)


def _report_failures(plan: SweepPlan, ds: xr.Dataset) -> list[tuple[dict[str, Any], str]]:
    if not plan.dims:
        return []
    out = []
    for m in plan.members:
        st = ds["status"].values[m.position]
        if st != "ok":
            out.append((m.values, str(ds["reason"].values[m.position])))
    return out


def _raise_plain_failure(plan: SweepPlan, records: Mapping[str, TaskRecord]) -> None:
    """A scene without a sweep fails like a serial run: raise the task's own error."""
    bad = sorted((r for r in records.values() if not r.ok), key=lambda r: r.chunk)
    if not bad:
        if len(records) < len(plan.tasks):
            raise ExecutionError("the run was interrupted before all its tasks finished")
        return
    raise bad[0].exception()


def resolve_workers(workers: int | None, n_workers: int | None) -> int | None:
    """``workers``, or the deprecated ``n_workers`` of 0.1 (with a DeprecationWarning).

    Raises
    ------
    ExecutionError
        When both are given, or the value is not an integer >= 1.
    """
    if n_workers is not None:
        if workers is not None:
            raise ExecutionError(f"workers = {workers!r} and n_workers = {n_workers!r}: give "
                                 "only workers (n_workers is its deprecated name)")
        warnings.warn("n_workers= is deprecated: use workers=", DeprecationWarning,
                      stacklevel=3)
        workers = n_workers
    check_workers(workers)
    return workers


def run_sweep(scene: Scene, client: Any = None, progress: bool | None = None, *,
              scheduler: str | None = None, workers: int | None = None,
              seeds_per_task: int | None = None, n_workers: int | None = None
              ) -> xr.Dataset:
    """Run every member of a sweep (or the seeds of one scene) as Dask tasks.

    Parameters
    ----------
    scene : Scene
        With or without a ``sweep`` table.
    client : distributed.Client, optional
        Run on this cluster.
    progress : bool, optional
        Progress bar over tasks (default: when stderr is a terminal).
    scheduler : str, optional
        Without ``client``: a scheduler address, "local" (the active client or a new
        LocalCluster), or a Dask local scheduler ("threads", "synchronous",
        "processes"). Default: Dask's threaded scheduler in this process (no cluster),
        or a LocalCluster when ``workers`` is given.
    workers : int, optional
        Worker processes of a new LocalCluster: giving it without ``scheduler`` starts
        one (``scheduler="local"`` without it: one per core). With a local scheduler,
        its number of threads or processes. Results do not depend on it.
    seeds_per_task : int, optional
        Seeds per task (results do not depend on it).
    n_workers : int, optional
        Deprecated name of ``workers`` (0.1).

    Returns
    -------
    xarray.Dataset
        dims (*swept fields, seed, time[, z]) with ``status`` and ``reason`` over the
        swept fields; without a sweep, the Dataset of :func:`granlog.run` (a failure
        raises as it does there).
    """
    workers = resolve_workers(workers, n_workers)
    plan = plan_sweep(scene, seeds_per_task=seeds_per_task)
    records: dict[str, TaskRecord] = {}
    parts: dict[str, xr.Dataset] = {}
    t0 = time.perf_counter()
    with dask_client(client, scheduler, workers) as runner:
        for rec, ds in execute(plan.tasks, runner, progress=progress, workers=workers):
            records[rec.name] = rec
            if ds is not None:
                parts[rec.name] = ds
    if not plan.dims:
        _raise_plain_failure(plan, records)
        ds = combine(plan, records, parts, history=f"run_sweep {len(plan.tasks)} task(s)")
        return ds
    ds = combine(plan, records, parts)
    rep = SweepReport(len(plan.members), len(plan.tasks), 0, len(records),
                      _report_failures(plan, ds), seconds=time.perf_counter() - t0)
    progress_status(rep.summary(), progress)
    return ds


def _read_stored_record(plan: SweepPlan, task: Task, store: TaskStore) -> TaskRecord | None:
    attrs = read_part_attrs(store.part(task.name))
    if attrs is None or STATUS_ATTR not in attrs:
        return None
    solver = {k: v for k, v in attrs.items() if k.startswith("solver_")}
    try:
        details = json.loads(str(attrs.get(DETAILS_ATTR, "{}")))
    except ValueError:
        details = {}
    return TaskRecord(task.name, task.member, task.chunk, str(attrs[STATUS_ATTR]),
                      str(attrs.get(REASON_ATTR, "")), float(attrs.get(SECONDS_ATTR, 0.0)),
                      stored=True, attrs=solver, error=str(attrs.get(ERROR_ATTR, "")),
                      details=details if isinstance(details, dict) else {})


def sweep_to_archive(scene: Scene, output: str | os.PathLike[str], *, client: Any = None,
                     scheduler: str | None = None, resume: bool = False,
                     progress: bool | None = None, workers: int | None = None,
                     seeds_per_task: int | None = None, keep_parts: bool = False,
                     n_workers: int | None = None) -> SweepReport:
    """Run a sweep into the archive ``output``, streaming tasks to a task store.

    Each finished task is written to ``OUTPUT.parts/`` as it completes (by the task
    itself, atomically); at the end the store is combined into ``output`` with
    :func:`granlog.to_netcdf`, one block of profiles at a time, and removed (unless
    ``keep_parts`` or some task errored and should be retried).

    Parameters
    ----------
    scene : Scene
    output : str or Path
    client, scheduler, workers, progress, seeds_per_task, n_workers
        As in :func:`run_sweep`.
    resume : bool
        Keep the tasks the store already holds and compute the rest. Without it an
        existing store is an error (it holds the work of an interrupted run).
    keep_parts : bool
        Keep the task store after writing the archive.

    Returns
    -------
    SweepReport

    Raises
    ------
    ExecutionError
        The store belongs to another scene, is in use, or exists without ``resume``.
    """
    workers = resolve_workers(workers, n_workers)
    output = Path(output)
    check_output(output, inputs=[scene.start_from], what="archive")
    store = TaskStore(store_path(output))
    if store.path.exists() and not store.path.is_dir():
        raise OutputError(f"task store {store.path}: exists and is not a folder; remove it "
                          "or write to another output")
    t0 = time.perf_counter()
    if resume and not store.exists() and output.exists():
        try:
            prev = open_archive(output, kind="run")
            same = Scene.from_toml(str(prev.attrs["scene_toml"])) == scene
        except (GranlogError, OSError, KeyError):
            prev, same = None, False
        if not same or prev is None:
            raise OutputError(
                f"--resume: {output} already holds a complete archive of a different scene "
                "(or no readable granlog archive), and there is no task store to resume; "
                "write to another output, or run without --resume to replace it"
            )
        plan = plan_sweep(scene, seeds_per_task=seeds_per_task)
        return SweepReport(len(plan.members), len(plan.tasks), len(plan.tasks), 0,
                           _report_failures(plan, prev) if plan.dims else [],
                           output=str(output), complete_before=True)
    created = not store.path.exists()
    try:
        return _sweep_with_store(scene, output, store, t0, client=client, scheduler=scheduler,
                                 resume=resume, progress=progress, workers=workers,
                                 seeds_per_task=seeds_per_task, keep_parts=keep_parts)
    except ExecutionError:
        # nothing was computed (e.g. the scheduler was unreachable): leave nothing behind
        if created and store.path.is_dir() and not store.holds_tasks():
            store.remove()
        raise


def _sweep_with_store(scene: Scene, output: Path, store: TaskStore, t0: float, *,
                      client: Any, scheduler: str | None, resume: bool,
                      progress: bool | None, workers: int | None,
                      seeds_per_task: int | None, keep_parts: bool) -> SweepReport:
    with store.locked():
        if store.exists() and not store.holds_tasks():
            store.remove_manifest()  # created by a run that stopped before any task ended
        if store.exists():
            man = store.manifest()
            if not resume:
                raise ExecutionError(
                    f"task store {store.path} holds tasks of an unfinished sweep: pass "
                    "--resume (resume=True) to keep them and compute the rest, or remove "
                    "the folder to start again"
                )
            try:
                same = Scene.from_toml(man["scene_toml"]) == scene
            except SceneError:
                same = False
            if not same:
                raise ExecutionError(
                    f"task store {store.path} was written for a different scene; remove it "
                    "or write to another output"
                )
            plan = plan_sweep(scene, seeds_per_task=int(man["seeds_per_task"]))
        else:
            plan = plan_sweep(scene, seeds_per_task=seeds_per_task)
            store.write_manifest({"scene_toml": scene.to_toml(),
                                  "seeds_per_task": plan.seeds_per_task,
                                  "tasks": [t.name for t in plan.tasks]})
        store.clean_temporaries()
        records: dict[str, TaskRecord] = {}
        damaged: list[str] = []
        for t in plan.tasks:
            if store.part(t.name).exists():
                rec = _read_stored_record(plan, t, store)
                if rec is None:  # unreadable: set it aside, name it, compute it again
                    damaged.append(str(store.set_aside(t.name)))
                else:
                    records[t.name] = rec
        if damaged:
            progress_status(f"task store {store.path}: {len(damaged)} damaged part(s) moved "
                            f"aside ({', '.join(damaged)}); computing them again", progress)
        n_stored_before = len(records)
        todo = [t for t in plan.tasks if t.name not in records]
        if todo:
            with dask_client(client, scheduler, workers) as runner:
                for rec, _ in execute(todo, runner, store=store.path, progress=progress,
                                      n_done=n_stored_before, workers=workers):
                    records[rec.name] = rec
        parts = {n: store.part(n) for n, r in records.items() if r.stored and r.ok}
        unstored = sorted(n for n, r in records.items() if not r.stored)
        if not plan.dims:
            _raise_plain_failure(plan, records)
        hist = (f"resumed, {n_stored_before} of {len(plan.tasks)} task(s) from the task store"
                if n_stored_before else None)
        ds = combine(plan, records, parts, lazy=("rho",), history=hist)
        with dask.config.set(scheduler="synchronous"), netcdf_chunk_cache(WRITE_CACHE):
            to_netcdf(ds, output)
        ds.close()
        rep = SweepReport(len(plan.members), len(plan.tasks), n_stored_before,
                          len(records) - n_stored_before, _report_failures(plan, ds),
                          unstored, time.perf_counter() - t0, str(output), damaged=damaged)
        remove = not keep_parts and not unstored and not damaged
    if remove:
        store.remove()
    return rep
