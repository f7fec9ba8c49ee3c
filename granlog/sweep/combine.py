"""Assemble the Dataset of a sweep (or of a chunked run) from its per-task results.

The result has the swept fields as plain leading dimensions with coordinates (no
MultiIndex), e.g. dims (gamma, D, seed, time[, z]), and a ``status`` ("ok" | "failed")
and ``reason`` variable over the swept dims. A member fails as a whole: when one chunk
of its seeds fails, every seed of the member is NaN (``interface`` = -1), so the data do
not depend on the chunking. Sweeping ``L``: ``z`` runs over 1..max(L) and ``rho`` and
``rho_last`` of a member with a smaller L are NaN above its top site.

Profiles can be read block by block from the part files of the task store (``lazy``),
so that the archive is written one block at a time instead of holding the whole sweep.
"""

from __future__ import annotations

from collections.abc import Collection, Hashable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import dask
import dask.array as da
import netCDF4
import numpy as np
import numpy.typing as npt
import xarray as xr

from ..archive import NETCDF_LOCK
from ..cf import history_line
from ..dataset import VARIABLE_META, attr_value, scene_attrs
from ..errors import ExecutionError
from ..grid import format_values

if TYPE_CHECKING:
    from ..scene import Member
    from .execute import TaskRecord
    from .plan import SweepPlan

#: (status, reason) of a sweep member: "ok" or "failed", and why.
MemberStatus = tuple[str, str]
#: What :func:`combine` reads of a finished task: its Dataset, or the path of its part file.
Part = xr.Dataset | str | Path

__all__ = ["combine", "member_status", "SWEEP_META", "WRITE_CACHE", "netcdf_chunk_cache"]

#: long_name and units of the sweep coordinates.
SWEEP_META: dict[str, tuple[str, str]] = {
    "gamma": ("tapping parameter gamma of the mobility", "1"),
    "D": ("rate constant D", "1"),
    "L": ("number of lattice sites L", "1"),
    "mobility": ("mobility law", ""),  # a string coordinate: no units
    "low": ("lower bound of the uniform initial densities", "1"),
    "high": ("upper bound of the uniform initial densities", "1"),
    "gap_threshold": ("gap that starts the clock (origin = gap)", "1"),
    "interface_threshold": ("occupation threshold of the interface", "1"),
    "meanfield_prefactor": ("prefactor k of the mean-field equation", "1"),
}
# ---------------------------------------------------------------------- combine
def member_status(plan: SweepPlan, records: Mapping[str, TaskRecord]) -> list[MemberStatus]:
    """(status, reason) per member: failed when it could not run or any chunk failed."""
    by_member: dict[int, list[TaskRecord]] = {}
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


def _fill_value(dtype: npt.DTypeLike) -> float:
    return np.nan if np.dtype(dtype).kind == "f" else -1


def _pad_z(arr: np.ndarray, dims: tuple[Hashable, ...], L_max: int) -> np.ndarray:
    if "z" not in dims:
        return arr
    ax = dims.index("z")
    n = arr.shape[ax]
    if n == L_max:
        return arr
    pad = [(0, 0)] * arr.ndim
    pad[ax] = (0, L_max - n)
    return np.pad(np.asarray(arr, dtype=np.float64), pad, constant_values=np.nan)


def _read_block(path: str, name: str, L_max: int, lead: int) -> np.ndarray:
    """One part's variable, padded in z and with ``lead`` leading unit axes (lazy reads)."""
    with NETCDF_LOCK, xr.open_dataset(path, engine="netcdf4") as ds:
        var = ds[name]
        arr = _pad_z(var.values, var.dims, L_max)
    return arr.reshape((1,) * lead + arr.shape)


@contextmanager
def _opened(part: Part) -> Iterator[xr.Dataset]:
    """A part as a Dataset: opened from its file (and closed after) or as given."""
    if isinstance(part, str | Path):
        with NETCDF_LOCK, xr.open_dataset(part, engine="netcdf4") as ds:
            yield ds
    else:
        yield part


def _meta(name: str) -> dict[str, str]:
    return dict(zip(("long_name", "units"), VARIABLE_META[name], strict=True))


def combine(plan: SweepPlan, records: Mapping[str, TaskRecord], parts: Mapping[str, Part], *,
            lazy: Collection[str] = (), history: str | None = None) -> xr.Dataset:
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
    scene, dims = plan.scene, plan.dims
    status = member_status(plan, records)
    ok_members = [m for m, (s, _) in zip(plan.members, status, strict=True) if s == "ok"]
    seeds = np.asarray(scene.seed_list, dtype=np.int64)
    L_max = plan.L_max
    name_of = {(t.member, t.chunk): t.name for t in plan.tasks}
    starts = np.cumsum([0] + [len(c) for c in plan.seed_chunks])
    if not ok_members and not dims:
        raise ExecutionError("combine: the run failed and there is nothing to combine")

    data: dict[Hashable, xr.Variable] = {}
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
                        raise ExecutionError(f"sweep member ({format_values(m.values)}): its "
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

    coords: dict[str, xr.Variable] = {}
    for d in dims:
        vals = plan.coords[d]
        arr = (np.asarray(vals, dtype=object) if d == "mobility"
               else np.asarray(vals, dtype=np.int64 if d == "L" else np.float64))
        long_name, units = SWEEP_META[d]
        coords[d] = xr.Variable((d,), arr, {"long_name": long_name, **(
            {"units": units} if units else {})})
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
    for d in dims:  # the swept lists under names that do not clash with the coordinates
        vals = plan.coords[d]
        attrs.pop(d, None)
        attrs[f"sweep_{d}"] = ", ".join(vals) if d == "mobility" else attr_value(list(vals))
    attrs["solver"] = scene.solver
    ups: list[Any] = [r.attrs.get("solver_site_updates") for r in records.values() if r.ok]

    if ups and all(v is not None for v in ups):
        attrs["solver_site_updates"] = int(sum(int(v) for v in ups))
    if dims:
        attrs["sweep_dims"] = " ".join(dims)
    attrs["history"] = history_line(f"sweep of {len(plan.members)} member(s), "
                                    f"{len(plan.tasks)} task(s) ({scene.solver})"
                                    + (f"; {history}" if history else ""))
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _lazy_variable(plan: SweepPlan, status: list[MemberStatus], name: Hashable,
                   meta: tuple[tuple[Hashable, ...], np.dtype, dict[Hashable, Any]],
                   sizes: Mapping[Hashable, int], parts: Mapping[str, Part],
                   name_of: Mapping[tuple[int, int], str]) -> xr.Variable:
    """A Dask-backed variable: one block per task, read from its part file when written."""
    vdims, dtype, vattrs = meta
    if vdims[0] != "seed":
        raise ExecutionError(f"lazy variable {name} does not start with the seed dimension")
    lead = len(plan.dims)
    rest = tuple(sizes[d] for d in vdims[1:])
    ok = {m.index: s == "ok" for m, (s, _) in zip(plan.members, status, strict=True)}
    by_pos = {m.position: m for m in plan.members}

    def block(m: Member, c: int) -> Any:
        shape = (1,) * lead + (len(plan.seed_chunks[c]),) + rest
        if not ok[m.index]:
            return da.full(shape, _fill_value(dtype), dtype=dtype)
        path = str(parts[name_of[(m.index, c)]])
        return da.from_delayed(dask.delayed(_read_block, pure=True)(path, name, sizes["z"],
                                                                    lead),
                               shape=shape, dtype=dtype)

    def wrap(x: Any, depth: int) -> Any:
        for _ in range(depth):
            x = [x]
        return x

    def nest(prefix: tuple[int, ...]) -> list[Any]:
        if len(prefix) == lead:
            m = by_pos[prefix]
            return [wrap(block(m, c), len(vdims) - 1) for c in range(len(plan.seed_chunks))]
        return [nest(prefix + (i,)) for i in range(plan.shape[len(prefix)])]

    return xr.Variable(plan.dims + vdims, da.block(nest(())), vattrs)


#: netCDF-C chunk cache while the archive is written (its default, 64 MiB per variable,
#: keeps up to that much of the profiles in memory before it reaches the disk).
WRITE_CACHE = 16 * 2**20


@contextmanager
def netcdf_chunk_cache(size: int) -> Iterator[None]:

    """Set netCDF-C's chunk cache for files opened inside (a process-wide setting)."""
    old = netCDF4.get_chunk_cache()
    netCDF4.set_chunk_cache(size)
    try:
        yield
    finally:
        netCDF4.set_chunk_cache(*old)
