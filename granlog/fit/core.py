"""The generic fit: one lmfit fit per 1-D slice of a DataArray, mapped with Dask.

:func:`fit_along` fits any lmfit Model (with a ``guess()``) along one dimension of a
DataArray, independently for every index of all the other dimensions (``seed``,
``time`` for profiles, sweep dimensions such as ``gamma`` or ``D``...). It runs through
:func:`xarray.apply_ufunc` with ``dask="parallelized"``: an eager input is fitted at
once, a dask-chunked one block by block (the fitted dimension is merged into a single
chunk first), and both give bit-identical numbers because every slice goes through the
same function :func:`fit_slice`.

Failures are data: too few points, non-finite data, constant data, an exception in
lmfit, no convergence, no error bars, non-finite results or a parameter ending on a
bound give ``success = False``, NaN values and standard errors, and the reason in
``message``; the other slices are unaffected.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..errors import FitError

__all__ = ["fit_along", "fit_slice", "SliceFit", "FitError", "STATS", "check_errors"]

#: Scalar companions of each fit, in the order of the ``stat`` axis of the block output.
STATS = ("chisqr", "redchi", "aic", "bic", "ndata", "nfev", "x_first", "x_last", "success")
_TEXTS = ("message", "report")

_META = {
    "value": ("best-fit value", None),
    "stderr": ("standard error (covariance scaled by redchi)", None),
    "init_value": ("starting value from the model's guess()", None),
    "correl": ("correlation coefficient of the best-fit parameters", "1"),
    "chisqr": ("sum of squared residuals", "1"),
    "redchi": ("reduced chi-square, chisqr / (ndata - nvarys)", "1"),
    "aic": ("Akaike information criterion", "1"),
    "bic": ("Bayesian information criterion", "1"),
    "ndata": ("number of points fitted", "1"),
    "nfev": ("number of function evaluations", "1"),
    "success": ("fit converged, with error bars, no parameter on a bound", "1"),
    "message": ("outcome of the fit", None),
    "report": ("lmfit fit report", None),
}


@dataclass
class SliceFit:
    """Outcome of one fit (arrays over the model's parameters)."""

    value: np.ndarray
    stderr: np.ndarray
    init_value: np.ndarray
    correl: np.ndarray
    stats: np.ndarray
    message: str
    report: str

    @property
    def success(self):
        return bool(self.stats[STATS.index("success")])


def _failed(npar, message, *, init=None, stats=None, report=""):
    st = np.full(len(STATS), np.nan) if stats is None else stats
    st[STATS.index("success")] = 0.0
    return SliceFit(
        value=np.full(npar, np.nan),
        stderr=np.full(npar, np.nan),
        init_value=np.full(npar, np.nan) if init is None else init,
        correl=np.full((npar, npar), np.nan),
        stats=st,
        message=message,
        report=report,
    )


def _at_bound(par, tol):
    for bound in (par.min, par.max):
        if np.isfinite(bound) and abs(par.value - bound) <= tol * max(1.0, abs(bound)):
            return bound
    return None


def fit_slice(model, x, y, *, min_points=None, bound_tol=1e-8, fit_kws=None, guess_kws=None):
    """Fit ``model`` to one 1-D data set and judge the outcome.

    Parameters
    ----------
    model : lmfit.Model
        With one independent variable and a ``guess(data, <x name>=x)`` method.
    x, y : ndarray, shape (n,)
        Independent variable and data (already restricted to the points to fit).
    min_points : int, optional
        Fewest points accepted (default: number of parameters + 1, so that the
        reduced chi-square and the standard errors are defined).
    bound_tol : float
        A parameter within ``bound_tol * max(1, |bound|)`` of a finite bound counts as
        on the bound, which fails the fit.
    fit_kws : dict, optional
        Extra keywords for :meth:`lmfit.Model.fit` (``method``, ``max_nfev``, ...).
    guess_kws : dict, optional
        Extra keywords for ``model.guess`` (parameter values to impose).

    Returns
    -------
    SliceFit
        Values and standard errors are NaN unless the fit succeeded.
    """
    names = model.param_names
    npar = len(names)
    xname = model.independent_vars[0]
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    need = npar + 1 if min_points is None else int(min_points)
    n = y.size
    stats = np.full(len(STATS), np.nan)
    stats[STATS.index("ndata")] = n
    if n:
        stats[STATS.index("x_first")] = x.min()
        stats[STATS.index("x_last")] = x.max()
    if n < need:
        return _failed(npar, f"too few points: {n} < {need} (parameters: {npar})", stats=stats)
    bad = ~(np.isfinite(y) & np.isfinite(x))
    if bad.any():
        return _failed(npar, f"non-finite data at {int(bad.sum())} of {n} points", stats=stats)
    if np.ptp(y) == 0:
        return _failed(npar, f"constant data (all {n} points equal {y[0]!r}): the "
                       "parameters are not identifiable", stats=stats)
    try:
        params = model.guess(y, **{xname: x}, **(guess_kws or {}))
        init = np.array([params[p].value for p in names], dtype=np.float64)
        result = model.fit(y, params, **{xname: x}, **(fit_kws or {}))
    except Exception as exc:  # noqa: BLE001 (any failure of lmfit is data)
        return _failed(npar, f"lmfit raised {type(exc).__name__}: {exc}", stats=stats)
    stats[STATS.index("chisqr")] = result.chisqr
    stats[STATS.index("redchi")] = result.redchi
    stats[STATS.index("aic")] = result.aic
    stats[STATS.index("bic")] = result.bic
    stats[STATS.index("nfev")] = result.nfev
    try:
        report = result.fit_report()
    except Exception as exc:  # noqa: BLE001
        report = f"(no report: {type(exc).__name__}: {exc})"
    value = np.array([result.params[p].value for p in names], dtype=np.float64)
    stderr = np.array([np.nan if result.params[p].stderr is None else result.params[p].stderr
                       for p in names], dtype=np.float64)
    reasons = []
    if not result.success:
        reasons.append("did not converge")
    if not result.errorbars:
        reasons.append("no error bars (singular covariance)")
    if not (np.all(np.isfinite(value)) and np.all(np.isfinite(stderr))):
        reasons.append("non-finite values or standard errors")
    for p in names:
        bound = _at_bound(result.params[p], bound_tol)
        if bound is not None:
            reasons.append(f"{p} = {result.params[p].value!r} is on its bound {bound!r}")
    lm_message = str(result.message)
    if reasons:
        return _failed(npar, "; ".join(reasons) + f" (lmfit: {lm_message})", init=init,
                       stats=stats, report=report)
    correl = np.eye(npar)
    for i, p in enumerate(names):
        for j, q in enumerate(names):
            c = (result.params[p].correl or {}).get(q)
            if i != j:
                correl[i, j] = np.nan if c is None else c
    stats[STATS.index("success")] = 1.0
    return SliceFit(value=value, stderr=stderr, init_value=init, correl=correl, stats=stats,
                    message=lm_message, report=report)


def _fit_block(y, x, mask, *, model, min_points, bound_tol, fit_kws, guess_kws):
    """Fit every 1-D slice (last axis) of a block; returns the six stacked outputs."""
    model = copy.deepcopy(model)  # one private Model per block (threads)
    y, x, mask = np.broadcast_arrays(y, x, mask)
    lead = y.shape[:-1]
    npar = len(model.param_names)
    value = np.empty(lead + (npar,))
    stderr = np.empty(lead + (npar,))
    init = np.empty(lead + (npar,))
    correl = np.empty(lead + (npar, npar))
    stats = np.empty(lead + (len(STATS),))
    texts = np.empty(lead + (len(_TEXTS),), dtype=object)
    for idx in np.ndindex(*lead):
        sel = mask[idx].astype(bool)
        r = fit_slice(model, x[idx][sel], y[idx][sel], min_points=min_points,
                      bound_tol=bound_tol, fit_kws=fit_kws, guess_kws=guess_kws)
        value[idx], stderr[idx], init[idx] = r.value, r.stderr, r.init_value
        correl[idx], stats[idx] = r.correl, r.stats
        texts[idx + (0,)] = r.message
        texts[idx + (1,)] = r.report
    return value, stderr, init, correl, stats, texts


def fit_along(y, model, *, dim, x=None, mask=None, min_points=None, bound_tol=1e-8,
              fit_kws=None, guess_kws=None, errors="coerce"):
    """Fit ``model`` along ``dim`` of ``y``, once per index of every other dimension.

    Parameters
    ----------
    y : xarray.DataArray
        Data; may be dask-backed (then the result is lazy and ``dim`` is rechunked
        into a single chunk).
    model : lmfit.Model
        One independent variable and a data-driven ``guess()``; its parameter names
        become the ``param`` coordinate.
    dim : str
        The fitted dimension (e.g. ``"time"`` or ``"z"``).
    x : xarray.DataArray, optional
        Independent variable along ``dim`` (default: the ``dim`` coordinate); may vary
        along other dimensions.
    mask : xarray.DataArray of bool, optional
        Points to fit (default: all); may vary along other dimensions (e.g. the sites
        below each profile's interface).
    min_points, bound_tol, fit_kws, guess_kws
        See :func:`fit_slice`.
    errors : {"coerce", "raise"}
        ``"coerce"``: failed fits are recorded (``success = False``, NaN values,
        ``message``); ``"raise"``: raise :class:`FitError` naming every failed slice
        (this computes a lazy result).

    Returns
    -------
    xarray.Dataset
        ``value``, ``stderr``, ``init_value`` (..., param); ``correl`` (..., param,
        param2); ``chisqr``, ``redchi``, ``aic``, ``bic``, ``ndata``, ``nfev``,
        ``x_first``, ``x_last`` (first and last fitted x), ``success``, ``message``,
        ``report`` (...), where ... are the dimensions of ``y`` other than ``dim``.
    """
    if errors not in ("coerce", "raise"):
        raise ValueError(f"errors = {errors!r}: allowed 'coerce' or 'raise'")
    if dim not in y.dims:
        raise ValueError(f"dimension {dim!r} not in the data (dims {y.dims})")
    if x is None:
        x = y[dim]
    x = x.astype(np.float64)
    if mask is None:
        mask = xr.ones_like(y[dim], dtype=bool)
    names = list(model.param_names)
    npar = len(names)
    if y.chunks is not None:
        y = y.chunk({dim: -1})
    core = [[dim], [dim], [dim]]
    out = xr.apply_ufunc(
        _fit_block, y.astype(np.float64), x, mask,
        input_core_dims=core,
        output_core_dims=[["param"], ["param"], ["param"], ["param", "param2"], ["stat"],
                          ["text"]],
        kwargs={"model": model, "min_points": min_points, "bound_tol": bound_tol,
                "fit_kws": fit_kws, "guess_kws": guess_kws},
        dask="parallelized",
        output_dtypes=[np.float64] * 5 + [object],
        dask_gufunc_kwargs={"output_sizes": {"param": npar, "param2": npar,
                                             "stat": len(STATS), "text": len(_TEXTS)}},
    )
    value, stderr, init, correl, stats, texts = out
    data = {"value": value, "stderr": stderr, "init_value": init, "correl": correl}
    for k, name in enumerate(STATS):
        data[name] = stats.isel(stat=k, drop=True)
    data["ndata"] = data["ndata"].fillna(0).astype(np.int64)
    data["nfev"] = data["nfev"].fillna(0).astype(np.int64)
    data["success"] = data["success"] == 1.0
    data["message"] = texts.isel(text=0, drop=True)
    data["report"] = texts.isel(text=1, drop=True)
    ds = xr.Dataset(data).assign_coords(param=("param", names), param2=("param2", names))
    for name, (long_name, units) in _META.items():
        ds[name].attrs["long_name"] = long_name
        if units is not None:
            ds[name].attrs["units"] = units
    # drop coordinates of the fitted dimension that leaked through (none expected)
    ds = ds.drop_vars([c for c in ds.coords if dim in ds[c].dims], errors="ignore")
    if errors == "raise":
        check_errors(ds)
    return ds


def check_errors(ds, limit=5):
    """Raise :class:`FitError` when any fit of ``ds`` failed, naming them (computes)."""
    ok = ds["success"].values
    if ok.all():
        return
    failed = np.argwhere(~ok)
    dims = ds["success"].dims
    lines = []
    for pos in failed[:limit]:
        where = {d: ds[d].values[i].item() if d in ds.coords else int(i)
                 for d, i in zip(dims, pos, strict=True)}
        msg = ds["message"].values[tuple(pos)]
        lines.append(f"{where}: {msg}")
    more = f" (and {len(failed) - limit} more)" if len(failed) > limit else ""
    raise FitError(f"{len(failed)} of {ok.size} fit(s) failed{more}:\n  " + "\n  ".join(lines))
