"""Sweeps: a scene with lists of values for some fields, run as one labelled Dataset.

A scene's ``sweep`` table gives lists of values for model or initial-state fields::

    [sweep]
    gamma = [0.8, 1.0, 1.5]
    D = [0.5, 1.0]

The grid is the outer product, in the order of the table; member (gamma, D) is the
base scene with those two fields replaced. The result has the swept fields as plain
leading dimensions with coordinates (no MultiIndex): here dims
(gamma, D, seed, time[, z]), and a ``status`` ("ok" | "failed") and ``reason``
variable over (gamma, D).

Validation and per-member failure
---------------------------------
- :func:`validate_sweep` (called by :class:`~granlog.Scene` when ``sweep`` is not
  empty) raises :class:`~granlog.SceneError` for anything that is an input error: a
  field that cannot be swept, a value that is not a non-empty list of distinct scalars,
  a value out of its field's range, a member that is not a valid scene for another
  reason (e.g. low > high, times not integers for the map).
- The one exception is the stability bound of the map (``check = true``): a member
  above it is a valid question with a known answer, so it is *recorded* as failed
  (``status = "failed"``, ``reason`` = the bound's message) without running, and the
  rest of the sweep runs. With ``check = false`` such a member runs and, when it blows
  up (:class:`~granlog.UnstableRunError`), is recorded failed with the step and site.
- A member fails as a whole: when one chunk of its seeds fails, every seed of the
  member is NaN (``interface`` = -1), so the data do not depend on the chunking.

Sweeping L
----------
``z`` runs over 1..max(L); ``rho`` and ``rho_last`` of a member with a smaller L are NaN
above its top site (z > L). Sweeping L needs ``initial = "uniform"``.

Execution and archives
----------------------
Each (member, chunk of seeds) is one Dask task (:mod:`granlog.tasks`); results are
bitwise identical whatever the scheduler, the number of workers and the chunking, since
each seed is independent and starts from ``numpy.random.default_rng(seed)``.
:func:`run_sweep` returns the Dataset in memory; :func:`sweep_to_archive` streams each
finished task to a task store next to the archive (:mod:`granlog.taskstore`), resumes
from it, and combines it into the archive at the end, one block at a time.
"""

from __future__ import annotations

import datetime as _dt
import itertools
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from ._validate import SceneError

__all__ = [
    "SWEEPABLE",
    "validate_sweep",
    "plan_sweep",
    "SweepPlan",
    "run_sweep",
    "sweep_to_archive",
    "run_sweep_to_archive",
    "SweepReport",
]

#: Fields a sweep may vary: the model and the initial state. Fields that would change
#: the time axis or the set of variables (times, t_max, n_times, solver, origin,
#: profiles) or the seeds (already a dimension) cannot be swept.
SWEEPABLE = ("gamma", "D", "L", "mobility", "low", "high", "gap_threshold",
             "interface_threshold", "meanfield_prefactor")
#: Largest number of members of one sweep.
MAX_MEMBERS = 100_000
#: Default target number of tasks when choosing the seed chunks (machine-independent,
#: so that a resumed sweep chunks like the first run).
TARGET_TASKS = 32
#: Largest default number of seeds per task.
MAX_SEEDS_PER_TASK = 256

#: long_name and units of the sweep coordinates.
SWEEP_META = {
    "gamma": ("tapping parameter gamma of the mobility", "1"),
    "D": ("rate constant D", "1"),
    "L": ("number of lattice sites L", "1"),
    "mobility": ("mobility law", ""),
    "low": ("lower bound of the uniform initial densities", "1"),
    "high": ("upper bound of the uniform initial densities", "1"),
    "gap_threshold": ("gap that starts the clock (origin = gap)", "1"),
    "interface_threshold": ("occupation threshold of the interface", "1"),
    "meanfield_prefactor": ("prefactor k of the mean-field equation", "1"),
}
_NOT_SWEEPABLE_HINT = {
    "seeds": "seeds are already a dimension: give seeds = N or a list",
    "initial": "give initial states per seed as an (n_seeds, L) array instead",
    "start_from": "continue each member from its own archive instead",
    "sweep": "sweeps do not nest",
}


def _fmt_member(values):
    return ", ".join(f"{k} = {v!r}" for k, v in values.items())


# ---------------------------------------------------------------------- plan
@dataclass
class Member:
    """One point of the grid."""

    index: int
    position: tuple
    values: dict
    scene: object | None  # the member scene (all seeds); None when it cannot run
    reason: str = ""  # why it cannot run (stability bound), else ""


@dataclass
class SweepPlan:
    """The expanded grid: members, seed chunks and tasks."""

    scene: object
    dims: tuple
    coords: dict
    members: list
    seed_chunks: list
    tasks: list = field(default_factory=list)

    @property
    def shape(self):
        return tuple(len(self.coords[d]) for d in self.dims)

    @property
    def seeds_per_task(self):
        return len(self.seed_chunks[0])

    @property
    def L_max(self):
        return max(self.coords["L"]) if "L" in self.coords else self.scene.L


def _raw_lists(scene):
    """Check the shape of the sweep table; return {field: list of raw values}."""
    out = {}
    for key, vals in scene.sweep.items():
        if key not in SWEEPABLE:
            hint = _NOT_SWEEPABLE_HINT.get(key, "")
            raise SceneError(
                f"sweep.{key}: {key!r} cannot be swept" + (f" ({hint})" if hint else "")
                + f"; sweepable fields: {', '.join(SWEEPABLE)}"
            )
        if isinstance(vals, np.ndarray):
            vals = vals.tolist()
        if isinstance(vals, str | bytes) or not isinstance(vals, list | tuple):
            raise SceneError(
                f"sweep.{key} = {vals!r} is not a list of values (write {key} = [...] in "
                f"[sweep], or {key} = value outside it)"
            )
        vals = list(vals)
        if not vals:
            raise SceneError(f"sweep.{key} = [] is empty: give at least one value")
        for v in vals:
            if isinstance(v, list | tuple | dict | np.ndarray):
                raise SceneError(f"sweep.{key} = {vals!r}: every value must be a scalar")
        out[key] = vals
    n = math.prod(len(v) for v in out.values())
    if n > MAX_MEMBERS:
        raise SceneError(f"sweep has {n} members: allowed at most {MAX_MEMBERS}")
    if scene.start_from is not None:
        raise SceneError(
            f"sweep with start_from = {scene.start_from!r}: a sweep starts from its initial "
            "states; continue single runs with start_from instead"
        )
    if "L" in out and not isinstance(scene.initial, str):
        raise SceneError("sweep.L with an explicit initial array: sweeping L needs "
                         "initial = 'uniform'")
    return out


def _members(scene, raw):
    """Build and validate every member; see the module docstring for the rules."""
    dims = tuple(raw)
    base = scene.to_dict()
    base["sweep"] = {}
    from .scene import Scene

    members = []
    shape = tuple(len(raw[d]) for d in dims)
    for index, pos in enumerate(itertools.product(*(range(n) for n in shape))):
        values = {d: raw[d][i] for d, i in zip(dims, pos, strict=True)}
        reason = ""
        try:
            member = Scene(**{**base, **values})
        except SceneError as exc:
            if not scene.check:
                raise SceneError(f"sweep member ({_fmt_member(values)}): {exc}") from None
            try:  # is it only the stability bound?
                member = Scene(**{**base, **values, "check": False})
            except SceneError as exc2:
                raise SceneError(f"sweep member ({_fmt_member(values)}): {exc2}") from None
            reason = f"not run: {exc}"
            member = None
        members.append(Member(index, pos, values, member, reason))
    return dims, members


def _normalised_coords(dims, raw, members, scene):
    """Coordinate values as the scene normalises them (e.g. floats for gamma)."""
    from .scene import Scene

    base = scene.to_dict()
    base["sweep"] = {}
    coords = {}
    for d in dims:
        vals = []
        for v in raw[d]:
            try:
                s = Scene(**{**base, d: v, "check": False})
                vals.append(getattr(s, d))
            except SceneError:  # valid only together with other swept values (low/high)
                m = next(m for m in members if m.values[d] == v)
                s = m.scene or Scene(**{**base, **m.values, "check": False})
                vals.append(getattr(s, d))
        if len(set(vals)) != len(vals):
            raise SceneError(f"sweep.{d} = {raw[d]!r} has repeated values")
        coords[d] = vals
    return coords


def validate_sweep(scene):
    """Check ``scene.sweep`` and normalise its values in place.

    Raises
    ------
    SceneError
        Naming the field and value: a field that cannot be swept, a value that is not a
        list of distinct scalars, or a member that is not a valid scene. A member above
        the stability bound is not an error: it is recorded failed when the sweep runs.
    """
    raw = _raw_lists(scene)
    dims, members = _members(scene, raw)
    scene.sweep = _normalised_coords(dims, raw, members, scene)


def default_seeds_per_task(n_seeds, n_members):
    """Seeds per task: enough tasks (about :data:`TARGET_TASKS`) to keep workers busy."""
    chunks_per_member = max(1, math.ceil(TARGET_TASKS / max(1, n_members)))
    return max(1, min(MAX_SEEDS_PER_TASK, math.ceil(n_seeds / chunks_per_member)))


def plan_sweep(scene, *, seeds_per_task=None):
    """Expand a scene (with or without a sweep) into members and tasks.

    Parameters
    ----------
    scene : Scene
    seeds_per_task : int, optional
        Seeds per task (default :func:`default_seeds_per_task`). Results do not depend
        on it.

    Returns
    -------
    SweepPlan
    """
    from .tasks import Task

    raw = _raw_lists(scene) if scene.sweep else {}
    dims, members = _members(scene, raw)
    coords = {d: list(scene.sweep[d]) for d in dims}
    seeds = scene.seed_list
    k = seeds_per_task or default_seeds_per_task(len(seeds), len(members))
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise SceneError(f"seeds_per_task = {seeds_per_task!r} is not an integer >= 1")
    k = int(k)
    rows = [list(range(i, min(i + k, len(seeds)))) for i in range(0, len(seeds), k)]
    plan = SweepPlan(scene, dims, coords, members, [[seeds[r] for r in c] for c in rows])
    for m in members:
        if m.scene is None:
            continue
        for c, chunk_rows in enumerate(rows):
            change = {"seeds": [seeds[r] for r in chunk_rows]}
            init = m.scene.initial
            if not isinstance(init, str) and np.ndim(init) == 2:
                change["initial"] = np.asarray(init)[chunk_rows]
            plan.tasks.append(Task(f"m{m.index:06d}-c{c:05d}", m.index, c,
                                   m.scene.replace(**change)))
    return plan


# ---------------------------------------------------------------------- combine
def _member_status(plan, records):
    """(status, reason) per member: failed when it could not run or any chunk failed."""
    by_member = {}
    for rec in sorted(records.values(), key=lambda r: (r.member, r.chunk)):
        by_member.setdefault(rec.member, []).append(rec)
    n_chunks = len(plan.seed_chunks)
    out = []
    for m in plan.members:
        if m.scene is None:
            out.append(("failed", m.reason))
            continue
        recs = by_member.get(m.index, [])
        bad = [r for r in recs if not r.ok]
        if bad:
            out.append(("failed", bad[0].reason))
        elif len(recs) < n_chunks:
            out.append(("failed", "not run (interrupted)"))
        else:
            out.append(("ok", ""))
    return out


def _fill_value(dtype):
    return np.nan if np.dtype(dtype).kind == "f" else -1


def _pad_z(arr, dims, L_max):
    if "z" not in dims:
        return arr
    ax = dims.index("z")
    n = arr.shape[ax]
    if n == L_max:
        return arr
    pad = [(0, 0)] * arr.ndim
    pad[ax] = (0, L_max - n)
    return np.pad(np.asarray(arr, dtype=np.float64), pad, constant_values=np.nan)


def _read_block(path, name, L_max, lead):
    """One part's variable, padded in z and with ``lead`` leading unit axes (lazy reads)."""
    from .taskstore import NETCDF_LOCK

    with NETCDF_LOCK, xr.open_dataset(path, engine="netcdf4") as ds:
        var = ds[name]
        arr = _pad_z(var.values, var.dims, L_max)
    return arr.reshape((1,) * lead + arr.shape)


@contextmanager
def _opened(part):
    """A part as a Dataset: opened from its file (and closed after) or as given."""
    from .taskstore import NETCDF_LOCK

    if isinstance(part, str | Path):
        with NETCDF_LOCK, xr.open_dataset(part, engine="netcdf4") as ds:
            yield ds
    else:
        yield part


def _meta(name):
    from .dataset import VARIABLE_META

    return dict(zip(("long_name", "units"), VARIABLE_META[name], strict=True))


def combine(plan, records, parts, *, lazy=(), history=None):
    """Assemble the sweep Dataset from per-task results.

    Parameters
    ----------
    plan : SweepPlan
    records : dict name -> TaskRecord
    parts : dict name -> xarray.Dataset or path of a part file (ok tasks only)
    lazy : collection of str
        Variables read block by block with Dask from part files (``rho``): the archive
        is then written one block at a time instead of holding the whole sweep.
    history : str, optional
        Appended to the ``history`` attribute.
    """
    from . import __version__
    from .dataset import _attr_value, scene_attrs

    scene, dims = plan.scene, plan.dims
    status = _member_status(plan, records)
    ok_members = [m for m, (s, _) in zip(plan.members, status, strict=True) if s == "ok"]
    seeds = np.asarray(scene.seed_list, dtype=np.int64)
    L_max = plan.L_max
    name_of = {(t.member, t.chunk): t.name for t in plan.tasks}
    starts = np.cumsum([0] + [len(c) for c in plan.seed_chunks])
    if not ok_members and not dims:
        raise RuntimeError("combine: the run failed and there is nothing to combine")

    data = {}
    time_values = scene.output_times()
    time_attrs = _meta("time")
    if ok_members:
        with _opened(parts[name_of[(ok_members[0].index, 0)]]) as tpl:
            meta = {n: (v.dims, v.dtype, dict(v.attrs)) for n, v in tpl.data_vars.items()}
            sizes = dict(tpl.sizes)
            time_values = tpl["time"].values.copy()
            time_attrs = dict(tpl["time"].attrs)
        sizes["seed"], sizes["z"] = len(seeds), L_max
        eager = [n for n in meta if n not in lazy]
        arrays = {n: np.full(plan.shape + tuple(sizes[d] for d in meta[n][0]),
                             _fill_value(meta[n][1]), dtype=meta[n][1]) for n in eager}
        for m in ok_members:
            for c in range(len(plan.seed_chunks)):
                with _opened(parts[name_of[(m.index, c)]]) as part:
                    if not np.array_equal(part["time"].values, time_values):
                        raise RuntimeError(f"sweep member ({_fmt_member(m.values)}): its "
                                           "output times differ from the first member's")
                    for n in eager:
                        arr = part[n].values
                        idx = tuple(slice(starts[c], starts[c + 1]) if d == "seed"
                                    else slice(0, k)
                                    for d, k in zip(meta[n][0], arr.shape, strict=True))
                        arrays[n][m.position + idx] = arr
        for n in meta:
            if n in eager:
                data[n] = xr.Variable(dims + meta[n][0], arrays[n], meta[n][2])
            else:
                data[n] = _lazy_variable(plan, status, n, meta[n], sizes, parts, name_of)

    coords = {}
    for d in dims:
        vals = plan.coords[d]
        arr = (np.asarray(vals, dtype=object) if d == "mobility"
               else np.asarray(vals, dtype=np.int64 if d == "L" else np.float64))
        long_name, units = SWEEP_META[d]
        coords[d] = xr.Variable((d,), arr, {"long_name": long_name, "units": units})
    coords["seed"] = xr.Variable(("seed",), seeds, _meta("seed"))
    coords["time"] = xr.Variable(("time",), time_values, time_attrs)
    coords["z"] = xr.Variable(("z",), np.arange(1, L_max + 1, dtype=np.int64), _meta("z"))
    if dims:
        st = np.array([s for s, _ in status], dtype=object).reshape(plan.shape)
        rs = np.array([r for _, r in status], dtype=object).reshape(plan.shape)
        data["status"] = xr.Variable(dims, st, {
            "long_name": "status of the sweep member: ok or failed"})
        data["reason"] = xr.Variable(dims, rs, {
            "long_name": "why the sweep member failed (empty when ok)"})

    attrs = scene_attrs(scene)
    for d in dims:
        vals = plan.coords[d]
        attrs[d] = ", ".join(vals) if d == "mobility" else _attr_value(list(vals))
    attrs["solver"] = scene.solver
    ups = [r.attrs.get("solver_site_updates") for r in records.values() if r.ok]
    if ups and all(v is not None for v in ups):
        attrs["solver_site_updates"] = int(sum(int(v) for v in ups))
    if dims:
        attrs["sweep_dims"] = " ".join(dims)
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs["history"] = (f"{stamp} granlog {__version__}: sweep of {len(plan.members)} "
                        f"member(s), {len(plan.tasks)} task(s) ({scene.solver})"
                        + (f"; {history}" if history else ""))
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _lazy_variable(plan, status, name, meta, sizes, parts, name_of):
    """A Dask-backed variable: one block per task, read from its part file when written."""
    import dask
    import dask.array as da

    vdims, dtype, vattrs = meta
    if vdims[0] != "seed":
        raise RuntimeError(f"lazy variable {name} does not start with the seed dimension")
    lead = len(plan.dims)
    rest = tuple(sizes[d] for d in vdims[1:])
    ok = {m.index: s == "ok" for m, (s, _) in zip(plan.members, status, strict=True)}
    by_pos = {m.position: m for m in plan.members}

    def block(m, c):
        shape = (1,) * lead + (len(plan.seed_chunks[c]),) + rest
        if not ok[m.index]:
            return da.full(shape, _fill_value(dtype), dtype=dtype)
        path = str(parts[name_of[(m.index, c)]])
        return da.from_delayed(dask.delayed(_read_block, pure=True)(path, name, sizes["z"],
                                                                    lead),
                               shape=shape, dtype=dtype)

    def wrap(x, depth):
        for _ in range(depth):
            x = [x]
        return x

    def nest(prefix):
        if len(prefix) == lead:
            m = by_pos[prefix]
            return [wrap(block(m, c), len(vdims) - 1) for c in range(len(plan.seed_chunks))]
        return [nest(prefix + (i,)) for i in range(plan.shape[len(prefix)])]

    return xr.Variable(plan.dims + vdims, da.block(nest(())), vattrs)


#: netCDF-C chunk cache while the archive is written (its default, 64 MiB per variable,
#: keeps up to that much of the profiles in memory before it reaches the disk).
WRITE_CACHE = 16 * 2**20


@contextmanager
def _netcdf_chunk_cache(size):
    """Set netCDF-C's chunk cache for files opened inside (a process-wide setting)."""
    import netCDF4

    old = netCDF4.get_chunk_cache()
    netCDF4.set_chunk_cache(size)
    try:
        yield
    finally:
        netCDF4.set_chunk_cache(*old)


# ---------------------------------------------------------------------- running
@dataclass
class SweepReport:
    """What a sweep did: tasks, where they came from, failures and time."""

    n_members: int
    n_tasks: int
    n_from_store: int = 0
    n_computed: int = 0
    failed_members: list = field(default_factory=list)  # (values dict, reason)
    unstored: list = field(default_factory=list)  # names of tasks that errored (retry)
    seconds: float = 0.0
    output: str | None = None
    complete_before: bool = False

    @property
    def ok(self):
        return not self.failed_members and not self.unstored

    def summary(self):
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
            lines.append(f"  failed: {_fmt_member(values) or 'run'}: {reason}")
        if self.unstored:
            lines.append(f"  {len(self.unstored)} task(s) errored and were not stored; "
                         "run again with --resume to retry them")
        return "\n".join(lines)


def _report_failures(plan, ds):
    if not plan.dims:
        return []
    out = []
    for m in plan.members:
        st = ds["status"].values[m.position]
        if st != "ok":
            out.append((m.values, str(ds["reason"].values[m.position])))
    return out


def _raise_plain_failure(plan, records):
    """A scene without a sweep fails like a serial run: raise the task's error."""
    from .solvers import SolverFailure, UnstableRunError

    bad = sorted((r for r in records.values() if not r.ok), key=lambda r: r.chunk)
    if not bad:
        if len(records) < len(plan.tasks):
            raise RuntimeError("the run was interrupted before all its tasks finished")
        return
    kind, _, msg = bad[0].reason.partition(": ")
    exc = {"UnstableRunError": UnstableRunError, "SolverFailure": SolverFailure,
           "SceneError": SceneError}.get(kind, RuntimeError)
    raise exc(msg if exc is not RuntimeError else bad[0].reason)


def run_sweep(scene, client=None, progress=None, *, scheduler=None, n_workers=None,
              seeds_per_task=None):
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
        Without ``client``: a scheduler address, "local" (default: the active client
        or a new LocalCluster), or a Dask local scheduler ("threads", "synchronous",
        "processes").
    n_workers : int, optional
        Workers of a new LocalCluster (default: one per core).
    seeds_per_task : int, optional
        Seeds per task (results do not depend on it).

    Returns
    -------
    xarray.Dataset
        dims (*swept fields, seed, time[, z]) with ``status`` and ``reason`` over the
        swept fields; without a sweep, the Dataset of :func:`granlog.run` (a failure
        raises as it does there).
    """
    from .tasks import dask_client, execute

    plan = plan_sweep(scene, seeds_per_task=seeds_per_task)
    records, parts = {}, {}
    t0 = time.perf_counter()
    with dask_client(client, scheduler, n_workers) as runner:
        for rec, ds in execute(plan.tasks, runner, progress=progress, n_workers=n_workers):
            records[rec.name] = rec
            if ds is not None:
                parts[rec.name] = ds
    if not plan.dims:
        _raise_plain_failure(plan, records)
        ds = combine(plan, records, parts, history=f"run_sweep {len(plan.tasks)} task(s)")
        return ds
    ds = combine(plan, records, parts)
    if progress or (progress is None and _stderr_tty()):
        import sys

        rep = SweepReport(len(plan.members), len(plan.tasks), 0, len(records),
                          _report_failures(plan, ds), seconds=time.perf_counter() - t0)
        print(rep.summary(), file=sys.stderr)
    return ds


def _stderr_tty():
    import sys

    return sys.stderr.isatty()


def _read_stored_record(plan, task, store):
    from .tasks import TaskRecord
    from .taskstore import REASON_ATTR, SECONDS_ATTR, STATUS_ATTR, read_part_attrs

    attrs = read_part_attrs(store.part(task.name))
    if attrs is None or STATUS_ATTR not in attrs:
        return None
    solver = {k: v for k, v in attrs.items() if k.startswith("solver_")}
    return TaskRecord(task.name, task.member, task.chunk, str(attrs[STATUS_ATTR]),
                      str(attrs.get(REASON_ATTR, "")), float(attrs.get(SECONDS_ATTR, 0.0)),
                      stored=True, attrs=solver)


def sweep_to_archive(scene, output, *, client=None, scheduler=None, resume=False,
                     progress=None, n_workers=None, seeds_per_task=None, keep_parts=False):
    """Run a sweep into the archive ``output``, streaming tasks to a task store.

    Each finished task is written to ``OUTPUT.parts/`` as it completes (by the task
    itself, atomically); at the end the store is combined into ``output`` with
    :func:`granlog.to_netcdf`, one block of profiles at a time, and removed (unless
    ``keep_parts`` or some task errored and should be retried).

    Parameters
    ----------
    scene : Scene
    output : str or Path
    client, scheduler, n_workers, progress, seeds_per_task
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
    SceneError
        The store belongs to another scene, is in use, or exists without ``resume``.
    """
    import dask

    from .archive import open_archive, to_netcdf
    from .tasks import dask_client, execute
    from .taskstore import TaskStore, store_path

    output = Path(output)
    if not output.parent.exists():
        raise SceneError(f"output {output}: folder {output.parent} does not exist")
    store = TaskStore(store_path(output))
    t0 = time.perf_counter()
    if resume and not store.exists() and output.exists():
        try:
            prev = open_archive(output, kind="run")
            from .scene import Scene

            same = Scene.from_toml(prev.attrs["scene_toml"]) == scene
        except Exception:  # not a readable archive of this scene: run it again
            same = False
        if same:
            plan = plan_sweep(scene, seeds_per_task=seeds_per_task)
            rep = SweepReport(len(plan.members), len(plan.tasks), len(plan.tasks), 0,
                              _report_failures(plan, prev) if plan.dims else [],
                              output=str(output), complete_before=True)
            return rep
    with store.locked():
        if store.exists() and not store.holds_tasks():
            store.remove_manifest()  # created by a run that stopped before any task ended
        if store.exists():
            man = store.manifest()
            if not resume:
                raise SceneError(
                    f"task store {store.path} holds tasks of an unfinished sweep: pass "
                    "--resume (resume=True) to keep them and compute the rest, or remove "
                    "the folder to start again"
                )
            from .scene import Scene

            try:
                same = Scene.from_toml(man["scene_toml"]) == scene
            except SceneError:
                same = False
            if not same:
                raise SceneError(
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
        records = {}
        for t in plan.tasks:
            if store.part(t.name).exists():
                rec = _read_stored_record(plan, t, store)
                if rec is None:  # unreadable: compute it again
                    store.part(t.name).unlink(missing_ok=True)
                else:
                    records[t.name] = rec
        n_stored_before = len(records)
        todo = [t for t in plan.tasks if t.name not in records]
        if todo:
            with dask_client(client, scheduler, n_workers) as runner:
                for rec, _ in execute(todo, runner, store=store.path, progress=progress,
                                      n_done=n_stored_before, n_workers=n_workers):
                    records[rec.name] = rec
        parts = {n: store.part(n) for n, r in records.items() if r.stored and r.ok}
        unstored = sorted(n for n, r in records.items() if not r.stored)
        if not plan.dims:
            _raise_plain_failure(plan, records)
        hist = (f"resumed, {n_stored_before} of {len(plan.tasks)} task(s) from the task store"
                if n_stored_before else None)
        ds = combine(plan, records, parts, lazy=("rho",), history=hist)
        with dask.config.set(scheduler="synchronous"), _netcdf_chunk_cache(WRITE_CACHE):
            to_netcdf(ds, output)
        ds.close()
        rep = SweepReport(len(plan.members), len(plan.tasks), n_stored_before,
                          len(records) - n_stored_before, _report_failures(plan, ds),
                          unstored, time.perf_counter() - t0, str(output))
        remove = not keep_parts and not unstored
    if remove:
        store.remove()
    return rep


def run_sweep_to_archive(scene, output, *, scheduler=None, resume=False, progress=None,
                         client=None, **kwargs):
    """The ``granlog run`` driver for sweeps and clusters: run, print a summary, exit code.

    Returns
    -------
    int
        0 when every member succeeded; 1 when some member failed (listed on stderr).
    """
    import sys

    from .solvers import SolverFailure, UnstableRunError

    try:
        rep = sweep_to_archive(scene, output, client=client, scheduler=scheduler,
                               resume=resume, progress=progress, **kwargs)
    except (UnstableRunError, SolverFailure) as exc:
        print(f"granlog run: failed: {exc}", file=sys.stderr)
        print(f"finished tasks are kept in {output}.parts; fix the scene or rerun with "
              "--resume", file=sys.stderr)
        return 1
    text = rep.summary()
    print(text.splitlines()[0])
    if not rep.ok:
        print(f"granlog run: {len(rep.failed_members)} sweep member(s) failed:",
              file=sys.stderr)
        for line in text.splitlines()[1:]:
            print(line, file=sys.stderr)
        return 1
    return 0
