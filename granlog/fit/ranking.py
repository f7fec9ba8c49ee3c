"""The ranking step of :func:`granlog.compare_laws` on plain arrays.

The per-law fits of :func:`granlog.fit.core.fit_along` are stacked along ``law`` (on
the union of the laws' parameters, NaN where a parameter is not the law's) and along
``window``, ranked (AIC, BIC, the verdict) and turned into one Dataset at the end:
:class:`Table` holds the variables as :class:`xarray.Variable` (dims, numpy data,
attributes) in the order of the result, so that no step pays xarray's alignment of a
whole Dataset (reindex, concat, ``Dataset.__setitem__``). The numbers are those of the
same operations in xarray (the same numpy functions on the same arrays); the
definitions are in :mod:`granlog.fit.compare`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from ..errors import FitError

__all__ = ["Table", "stack_laws", "stack_windows", "criteria", "verdict", "endpoints",
           "computed"]

#: The text variables of a fit (stacked as object arrays).
TEXTS = ("message", "report")
#: The dims of the fitted parameters (the union of the laws').
PARAMS = ("param", "param2")


@dataclass
class Table:
    """The variables of a comparison, in order; ``coords`` names the coordinates."""

    variables: dict[Hashable, xr.Variable]
    coords: list[Hashable] = field(default_factory=list)

    def put(self, name: Hashable, var: xr.Variable, *, coord: bool = False) -> None:
        """Set ``name`` (in place when it exists, else at the end)."""
        self.variables[name] = var
        if coord and name not in self.coords:
            self.coords.append(name)

    def data(self, name: str, dims: Sequence[Hashable]) -> npt.NDArray[Any]:
        """The data of ``name`` on ``dims`` (transposed; size-1 axes for missing dims)."""
        return _on(self.variables[name], tuple(dims))

    def put_array(self, name: str, other: xr.DataArray) -> None:
        """``Dataset.__setitem__(name, other)`` for an array on the table's coordinates.

        Coordinates of ``other`` the table has are checked to be equal (index
        coordinates) or skipped (the table's are kept, as ``Dataset.update`` does);
        the others are added before the variable.
        """
        for c, v in other.coords.items():
            if c in self.variables:
                if c in other.indexes and not _equal(self.variables[c], v.variable):
                    raise FitError(f"compare: coordinate {c!r} of {name!r} differs from "
                                   "the fits' (one run per comparison)")
                continue
            self.put(c, v.variable.copy(deep=False), coord=True)
        self.put(name, other.variable.copy(deep=False))

    def dataset(self) -> xr.Dataset:
        """One Dataset of the variables, in order."""
        ds = xr.Dataset(self.variables)
        extra = [c for c in self.coords if c not in ds.coords]
        return ds.set_coords(extra) if extra else ds


def _equal(a: xr.Variable, b: xr.Variable) -> bool:
    return a.dims == b.dims and bool(np.array_equal(np.asarray(a.values), np.asarray(b.values)))


def _on(v: xr.Variable, dims: tuple[Hashable, ...]) -> npt.NDArray[Any]:
    """The data of ``v`` transposed to ``dims`` with size-1 axes for the dims it lacks."""
    missing = [d for d in v.dims if d not in dims]
    if missing:
        raise FitError(f"compare: dims {missing} of a variable not in {dims}")
    data = np.asarray(v.data)
    order = [v.dims.index(d) for d in dims if d in v.dims]
    if order != sorted(order):
        data = np.transpose(data, order)
    return data.reshape([v.sizes[d] if d in v.dims else 1 for d in dims])


def _union(dims: Iterator[tuple[Hashable, ...]] | Sequence[tuple[Hashable, ...]]
           ) -> tuple[Hashable, ...]:
    out: list[Hashable] = []
    for ds in dims:
        out += [d for d in ds if d not in out]
    return tuple(out)


def _fill_dtype(dtype: np.dtype[Any]) -> np.dtype[Any]:
    """The dtype that holds NaN for a missing parameter (xarray's promotion in reindex)."""
    if dtype.kind in "fc":
        return dtype
    if dtype.kind in "iu":
        return np.dtype(np.float32 if dtype.itemsize <= 2 else np.float64)
    return np.dtype(object)


def computed(objs: Sequence[Any]) -> list[Any]:
    """The xarray objects ``objs`` computed in one Dask graph (as they are when eager)."""
    lazy = [o is not None and any(hasattr(v.data, "__dask_graph__") for v in _variables(o))
            for o in objs]
    if not any(lazy):
        return list(objs)
    import dask

    done = iter(dask.compute(*[o for o, z in zip(objs, lazy, strict=True) if z]))
    return [next(done) if z else o for o, z in zip(objs, lazy, strict=True)]


def _variables(o: Any) -> list[xr.Variable]:
    if isinstance(o, xr.Dataset):
        return list(o.variables.values())
    return [o.variable] + [c.variable for c in o.coords.values()]


# ------------------------------------------------------------------------------ stacking
def stack_laws(fits: Sequence[xr.Dataset], laws: Sequence[str], nparams: npt.NDArray[np.int64],
               rename: Mapping[str, str]) -> Table:
    """The fits of every law (their own params) stacked along ``law`` on the params' union.

    The variables of ``xr.concat`` of the fits reindexed on the union (``coords =
    "minimal"``, ``compat = "override"``): data variables first (``rename`` applied),
    then the first fit's index coordinates and its other coordinates, ``law``; then
    ``has_param(law, param)`` and ``nparams(law)``.
    """
    first = fits[0]
    names = [list(map(str, f.variables["param"].values)) for f in fits]
    params = _union(tuple(n) for n in names)
    for f in fits[1:]:
        if list(f.data_vars) != list(first.data_vars):
            raise FitError("compare: the fits of the laws have different variables")
        for k, idx in first.indexes.items():
            if k not in PARAMS and (k not in f.indexes or not idx.equals(f.indexes[k])):
                raise FitError(f"compare: the fits of the laws differ in coordinate {k!r}")
    pos = [np.array([params.index(p) for p in n]) for n in names]
    out: dict[Hashable, xr.Variable] = {}
    for name in first.data_vars:
        vs = [f.variables[name] for f in fits]
        dims = _union(v.dims for v in vs)
        arrays = []
        for v, p, n in zip(vs, pos, names, strict=True):
            a = _on(v, dims)
            if a.ndim != len(v.dims):  # a dim of another law's fit: broadcast (xr.concat)
                a = np.broadcast_to(a, [v.sizes[d] if d in v.dims else _size(vs, d)
                                        for d in dims])
            if n != list(params) and any(d in PARAMS for d in dims):  # reindex
                shape = [len(params) if d in PARAMS else s
                         for d, s in zip(dims, a.shape, strict=True)]
                dtype = a.dtype if len(n) == len(params) else _fill_dtype(a.dtype)
                full = np.full(shape, np.nan, dtype=dtype)
                full[np.ix_(*[p if d in PARAMS else np.arange(s)
                              for d, s in zip(dims, a.shape, strict=True)])] = a
                a = full
            if name in TEXTS and a.dtype != object:
                a = a.astype(object)
            arrays.append(a)
        data = np.stack(arrays)
        out[rename.get(str(name), name)] = xr.Variable(("law", *dims), data,
                                                 dict(vs[0].attrs), dict(vs[0].encoding))
    coords = [c for c in first.coords if c in first.indexes] + \
        [c for c in first.coords if c not in first.indexes]
    for c in coords:
        if c in PARAMS:
            out[c] = xr.IndexVariable((c,), np.array(params), dict(first.variables[c].attrs))
        else:
            out[c] = first.variables[c].copy(deep=False)
    out["law"] = xr.IndexVariable(("law",), np.array(list(laws)))
    uses = np.array([[p in n for p in params] for n in names])
    out["has_param"] = xr.Variable(("law", "param"), uses,
                                   {"long_name": "the parameter belongs to the law"})
    out["nparams"] = xr.Variable(("law",), np.asarray(nparams, dtype=np.int64),
                                 {"long_name": "estimated parameters k in AIC/BIC",
                                  "units": "1"})
    return Table(out, [*coords, "law"])


def _size(vs: Sequence[xr.Variable], dim: Hashable) -> int:
    return next(v.sizes[dim] for v in vs if dim in v.dims)


def stack_windows(tables: Sequence[Table], coords: Mapping[str, npt.ArrayLike]) -> Table:
    """The per-window tables stacked along ``window`` (``xr.concat``, ``coords = "minimal"``).

    Data variables get the ``window`` dim first, except ``has_param`` and ``nparams``
    (the same in every window); then the coordinates, then ``coords`` (on ``window``).
    """
    first = tables[0]
    out: dict[Hashable, xr.Variable] = {}
    for name, v in first.variables.items():
        if name in first.coords or name in ("has_param", "nparams"):
            continue
        vs = [t.variables[name] for t in tables]
        if any(u.dims != v.dims for u in vs):
            raise FitError(f"compare: variable {name!r} has different dims per window")
        data = np.stack([np.asarray(u.data) for u in vs])
        if name in TEXTS and data.dtype != object:
            data = data.astype(object)
        out[name] = xr.Variable(("window", *v.dims), data, dict(v.attrs), dict(v.encoding))
    out["has_param"] = first.variables["has_param"]
    out["nparams"] = first.variables["nparams"]
    for c in first.coords:
        out[c] = first.variables[c]
    names = list(coords)
    for c in names:
        data = np.asarray(coords[c])
        out[c] = (xr.IndexVariable if c == "window" else xr.Variable)(("window",), data)
    return Table(out, [*first.coords, *names])


# ------------------------------------------------------------------------------ ranking
def _where(cond: npt.NDArray[np.bool_], a: npt.NDArray[Any]) -> npt.NDArray[Any]:
    return np.where(cond, a, np.nan)


def criteria(t: Table) -> None:
    """AIC, BIC, RMS and ``ranked`` from ``chisqr``, ``ndata``, ``nparams`` (in place)."""
    v = t.variables
    dims = _union([v["ndata"].dims, v["chisqr"].dims])
    n = t.data("ndata", dims).astype(float)
    chisqr = t.data("chisqr", dims)
    k = t.data("nparams", dims)
    with np.errstate(divide="ignore", invalid="ignore"):
        ll = n * np.log(chisqr / n)
        ok = np.isfinite(ll) & (n > 0)
        aic = _where(ok, ll + 2 * k)
        bic = _where(ok, ll + np.log(n) * k)
        rms = _where(ok, np.sqrt(chisqr / n))
    t.put("aic", xr.Variable(dims, aic, {
        "units": "1", "long_name": "Akaike information criterion n ln(RSS/n) + 2k"}))
    t.put("bic", xr.Variable(dims, bic, {
        "long_name": "Bayesian information criterion n ln(RSS/n) + k ln n", "units": "1"}))
    t.put("rms", xr.Variable(dims, rms, {
        "units": "1", "long_name": "residual root mean square sqrt(RSS/n)"}))
    t.put("ranked", xr.Variable(dims, ok, {
        "long_name": "finite chi-square: the fit takes part in the ranking", "units": "1"}))


def _quiet(func: Callable[..., Any], a: npt.NDArray[Any], axis: int) -> npt.NDArray[Any]:
    """``func(a, axis)`` without the all-NaN warnings (xarray's reductions are quiet too)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.asarray(func(a, axis=axis))


def verdict(t: Table, ens_dim: str) -> None:
    """Per-fit ranking and the ensemble verdict over ``ens_dim`` (in place)."""
    laws = [str(n) for n in t.variables["law"].values]
    for crit in ("aic", "bic"):
        cv = t.variables[crit]
        dims = cv.dims
        ax = dims.index("law")
        rest = dims[:ax] + dims[ax + 1:]
        c = np.asarray(cv.data)
        best = _quiet(np.nanmin, c, ax)
        delta = c - np.expand_dims(best, ax)
        d_attrs = {**cv.attrs, "long_name": f"{crit.upper()} minus the smallest "
                                            f"{crit.upper()} of the laws", "units": "1"}
        t.put(f"delta_{crit}", xr.Variable(dims, delta, d_attrs))
        idx = np.argmin(np.where(np.isnan(c), np.inf, c), axis=ax)
        anyfinite = np.isfinite(c).any(axis=ax)
        lawnames = np.array([*laws, "none"], dtype=object)
        best_name = lawnames[np.where(anyfinite, idx, len(laws))]
        t.put(f"best_{crit}", xr.Variable(rest, best_name,
                                          {"long_name": f"law of smallest {crit.upper()}"}))
        second = _quiet(np.nanmin, np.where(delta > 0, delta, np.nan), ax)
        t.put(f"margin_{crit}", xr.Variable(rest, second, {
            **d_attrs, "long_name": f"{crit.upper()} of the runner-up minus that of the "
                                    "winner", "units": "1"}))
        win = np.stack([best_name == n for n in laws])
        w_attrs = {"long_name": f"fits won by the law ({crit.upper()})", "units": "1"}
        if ens_dim in rest:
            e = rest.index(ens_dim)
            t.put(f"wins_{crit}", xr.Variable(
                ("law", *rest[:e], *rest[e + 1:]), win.sum(axis=e + 1).astype(np.int64),
                w_attrs))
            de = dims.index(ens_dim)
            kept = dims[:de] + dims[de + 1:]
            for s, func in (("median", np.nanmedian), ("min", np.nanmin),
                            ("max", np.nanmax)):
                t.put(f"delta_{crit}_{s}", xr.Variable(kept, _quiet(func, delta, de), {
                    **d_attrs, "long_name": f"{s} over {ens_dim} of delta_{crit}",
                    "units": "1"}))
        else:
            t.put(f"wins_{crit}", xr.Variable(("law", *rest), win.astype(np.int64), w_attrs))
    sv = t.variables["success"]
    bad = ~np.asarray(sv.data)
    attrs = {**sv.attrs}
    if ens_dim in sv.dims:
        e = sv.dims.index(ens_dim)
        kept = sv.dims[:e] + sv.dims[e + 1:]
        flagged = bad.sum(axis=e).astype(np.int64)
        n_fits = np.ones(bad.shape, dtype=np.int64).sum(axis=e)
    else:
        kept, flagged = sv.dims, bad.astype(np.int64)
        n_fits = np.ones(bad.shape, dtype=np.int64)
    t.put("n_flagged", xr.Variable(kept, flagged, {
        **attrs, "long_name": "fits flagged success = False", "units": "1"}))
    t.put("n_fits", xr.Variable(kept, n_fits, {
        **attrs, "long_name": "fits per law", "units": "1"}))


def endpoints(t: Table) -> None:
    """``endpoint`` = where the optimiser stopped when chi-square is finite, else ``value``."""
    ev = t.variables["endpoint"]
    ran = np.isfinite(t.data("chisqr", ev.dims))
    data = np.where(ran, np.asarray(ev.data), t.data("value", ev.dims))
    t.put("endpoint", xr.Variable(ev.dims, data, {
        "long_name": "parameters where the optimiser stopped (= value when success; also "
                     "for flagged fits)"}))
