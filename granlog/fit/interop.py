"""lmfit interop: an archived fit as an :class:`lmfit.model.ModelResult`.

A fit dataset (:func:`granlog.fit_knight`, :func:`granlog.fit_profile`,
:func:`granlog.fit.fit_relaxation`, :func:`granlog.compare_laws`, or any of them reopened
with :func:`granlog.open_archive`) holds the numbers of every fit: values, standard
errors, correlations, statistics. :func:`model_result` turns one of its fits back into
the ``ModelResult`` lmfit would have returned, so that lmfit's own tools work on it:
``fit_report()``, ``plot()``, ``conf_interval()``, ``eval_uncertainty()``.

Where the data come from
------------------------
The fit datasets do not copy the fitted data; they record exactly which points of the
run were fitted, and the run supplies them:

* relaxation fits: the run's ``variable`` (attribute; ``density`` by default) at the
  times of the attribute ``fit_times`` (``fit_knight``, ``fit_relaxation``), or at the
  run's times from ``t_first`` to ``t_last`` of the fit (``compare_laws``, whose windows
  are ranges of the run's times);
* profile fits: ``rho`` at the fit's time, sites ``z_first`` .. ``z_last``.

The run is the ``run`` argument (a dataset or an archive path) or, by default, the
archive named by the fits' ``source_path`` attribute. The chi-square of the rebuilt fit
is checked against the archived one, so a run that is not the one fitted is refused.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..archive import open_archive
from ..errors import FitError, SceneError
from .compare import _model
from .core import FloatArray
from .registry import get_law

__all__ = ["model_result", "fitted_data", "restore_statistics"]

#: Relative difference between the rebuilt and the archived chi-square that is tolerated.
CHISQR_RTOL = 1e-6


def _one_fit(fits: xr.Dataset, selection: dict[str, Any]) -> xr.Dataset:
    """The slice of ``fits`` at ``selection`` (labels), checked to be a single fit."""
    dims = [str(d) for d in fits["success"].dims]
    unknown = sorted(k for k in selection if k not in dims)
    if unknown:
        raise SceneError(f"model_result: {', '.join(unknown)} is not a dimension of the fits; "
                         f"select one fit by {', '.join(dims) or '(nothing)'}")
    missing = [d for d in dims if d not in selection]
    if missing:
        give = ", ".join(f"{d}=..." for d in missing)
        raise SceneError(f"model_result: select one fit: give {give} (the fits have dims "
                         f"{', '.join(dims)})")
    try:
        one = fits.sel(selection)
    except (KeyError, IndexError, ValueError) as exc:
        raise SceneError(f"model_result: no fit at {selection}: {exc}") from None
    if one["success"].ndim:
        raise SceneError(f"model_result: {selection} selects {one['success'].size} fits; give "
                         "one label per dimension")
    return one


def _open_run(fits: xr.Dataset, run: xr.Dataset | str | os.PathLike[str] | None) -> xr.Dataset:
    if isinstance(run, xr.Dataset):
        return run
    if run is None:
        source = str(fits.attrs.get("source_path", "none"))
        if source == "none" or not Path(source).is_file():
            raise SceneError(f"model_result: the fits name no readable run (source_path = "
                             f"{source!r}): pass run= the run dataset or its archive")
        run = source
    return open_archive(run, kind="run")


def _model_of(fits: xr.Dataset, one: xr.Dataset, law_name: str) -> Any:
    """The lmfit Model the fit was made with (its function, hints and fixed parameters)."""
    if fits.attrs.get("granlog_kind") == "compare":
        names = [str(p) for p, used in zip(one["param"].values, one["has_param"].values,
                                           strict=True) if used]
        gamma = float(one["value"].sel(param="gamma")) if "gamma" in names else None
        free = str(fits.attrs.get("asymptotic_gamma", "")) == "free"
        return _model(law_name, gamma=gamma, free_gamma=free)
    return get_law(law_name).make_model()


def fitted_data(fits: xr.Dataset, run: xr.Dataset | str | os.PathLike[str] | None = None,
                **selection: Any) -> tuple[FloatArray, FloatArray]:
    """The points one fit of ``fits`` was made to: ``(x, y)`` from the run.

    Parameters
    ----------
    fits : xarray.Dataset
        A fit dataset (see :func:`model_result`).
    run : xarray.Dataset or path, optional
        The run that was fitted (default: the archive of the fits' ``source_path``).
    **selection
        One label per dimension of the fits (``seed=0``; ``time=10240.0`` for profile
        fits; ``law="knight", window=1`` for a comparison; sweep dimensions).

    Returns
    -------
    x, y : ndarray
        Times (or sites) and data, in the order fitted.
    """
    one = _one_fit(fits, selection)
    return _data(fits, one, _open_run(fits, run), selection)


def _data(fits: xr.Dataset, one: xr.Dataset, run: xr.Dataset,
          selection: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
    law = get_law(str(selection["law"]) if "law" in selection else fits.attrs["law"])
    variable = str(fits.attrs.get("variable", law.variable))
    if variable not in run:
        raise SceneError(f"model_result: the run has no variable {variable!r} (the fitted one)")
    dim = "time" if law.kind == "relaxation" else "z"
    y_all = run[variable]
    here = {k: v for k, v in selection.items() if k in y_all.dims and k != dim}
    try:
        y_all = y_all.sel(here)
    except (KeyError, IndexError, ValueError) as exc:
        raise FitError(f"model_result: the run has no data at {here}: {exc}") from None
    if y_all.dims != (dim,):
        raise FitError(f"model_result: the run's {variable} at {here} has dims {y_all.dims}, "
                       f"expected ({dim!r},): is it the run that was fitted?")
    x_all = y_all[dim].values.astype(np.float64)
    times = fits.attrs.get("fit_times") if law.kind == "relaxation" else None
    if times is not None and fits.attrs.get("granlog_kind") != "compare":
        want = np.array([float(t) for t in str(times).split()])
        keep = np.isin(x_all, want)
        if keep.sum() != want.size:
            raise FitError(f"model_result: the run lacks {want.size - int(keep.sum())} of the "
                           f"{want.size} fitted times: is it the run that was fitted?")
    else:
        first, last = (float(one[f"{dim[0]}_{end}"]) for end in ("first", "last"))
        keep = (x_all >= first) & (x_all <= last)
    return x_all[keep], np.asarray(y_all.values, dtype=np.float64)[keep]


def model_result(fits: xr.Dataset, run: xr.Dataset | str | os.PathLike[str] | None = None,
                 **selection: Any) -> Any:
    """One archived fit as an :class:`lmfit.model.ModelResult`.

    The result holds the fit's parameters (values, standard errors, correlations, the
    starting values of ``init_value``), its statistics (``chisqr``, ``redchi``, ``aic``,
    ``bic``, ``ndata``, ``nfev``) and covariance (from the standard errors and
    correlations), the fitted data and the law's lmfit Model, so that ``fit_report()``,
    ``plot()``, ``conf_interval()`` and ``eval_uncertainty()`` work as on the result of
    ``Model.fit``. A fit that converged without identifying its parameters
    (``identified = False``) can be rebuilt too; one without values (it did not run or
    did not converge) cannot.

    Parameters
    ----------
    fits : xarray.Dataset
        A fit dataset: ``granlog_kind`` ``fit_knight``, ``fit_profile``, ``fit_<law>``
        or ``compare``, made by granlog or reopened with :func:`granlog.open_archive`.
    run : xarray.Dataset or path, optional
        The run that was fitted, which supplies the data (the fit datasets record which
        points were fitted, not their values). Default: the archive of the fits'
        ``source_path`` attribute.
    **selection
        One label per dimension of the fits' ``success``: ``seed=0``; also ``time=``
        for profile fits, ``law=`` and ``window=`` (or ``time=``) for a comparison, and
        any sweep dimension (``gamma=1.0``).

    Returns
    -------
    lmfit.model.ModelResult
        With ``success = True`` (lmfit converged) and the fit's ``message``.

    Raises
    ------
    SceneError
        The selection does not name exactly one fit, or no run is given or named.
    FitError
        The fit has no values, or the run does not hold the data it was made to (the
        rebuilt chi-square differs from the archived one).

    Examples
    --------
    >>> fits = granlog.open_archive("FITS.nc")             # doctest: +SKIP
    >>> res = granlog.model_result(fits, seed=0)           # run from source_path
    >>> print(res.fit_report())
    >>> res.conf_interval(sigmas=[1, 2])
    """
    from lmfit.model import ModelResult

    one = _one_fit(fits, selection)
    law_name = str(selection["law"]) if "law" in selection else str(fits.attrs["law"])
    model = _model_of(fits, one, law_name)
    names = list(model.param_names)
    value = one["value"].sel(param=names).values.astype(np.float64)
    if not np.all(np.isfinite(value)):
        raise FitError(f"model_result: the fit at {selection} has no values (it did not run "
                       f"or did not converge): {one['message'].item()}")
    x, y = _data(fits, one, _open_run(fits, run), selection)
    ndata = int(one["ndata"])
    if x.size != ndata:
        raise FitError(f"model_result: the run gives {x.size} points for the fit at "
                       f"{selection}, the fit had {ndata}: is it the run that was fitted?")
    stderr = one["stderr"].sel(param=names).values.astype(np.float64)
    correl = one["correl"].sel(param=names, param2=names).values.astype(np.float64)
    init = one["init_value"].sel(param=names).values.astype(np.float64)
    xname = model.independent_vars[0]

    init_params = model.make_params()
    params = model.make_params()
    for k, p in enumerate(names):
        start = init[k] if np.isfinite(init[k]) else value[k]
        init_params[p].set(value=start)
        params[p].set(value=value[k])
        params[p].init_value = start
    var_names = [p for p in names if params[p].vary and params[p].expr is None]
    iv = [names.index(p) for p in var_names]
    for p in names:
        params[p].stderr = 0.0 if p not in var_names else None
        params[p].correl = None

    res = ModelResult(model, init_params, data=y, method="leastsq", fcn_kws={xname: x},
                      nan_policy=model.nan_policy)
    res.userargs = (y, None)
    res.params = params
    res.init_values = model._make_all_args(init_params)
    res.best_values = model._make_all_args(params)
    res.init_fit = model.eval(init_params, **{xname: x})
    res.best_fit = model.eval(params, **{xname: x})
    res.residual = model._residual(params, y, None, **{xname: x})
    restore_statistics(res, one, var_names, stderr[iv], correl[np.ix_(iv, iv)])

    rebuilt = float(np.sum(res.residual**2))
    if not np.isclose(rebuilt, res.chisqr, rtol=CHISQR_RTOL, atol=0.0):
        raise FitError(f"model_result: the run does not hold the data of the fit at "
                       f"{selection}: chi-square {rebuilt:.6g} from the run, {res.chisqr:.6g} "
                       "in the fits (pass run= the run that was fitted)")
    return res


def restore_statistics(res: Any, one: xr.Dataset, var_names: list[str],
                       stderr: np.ndarray, correl: np.ndarray) -> Any:
    """Put an archived fit's statistics back on a rebuilt lmfit ``ModelResult``.

    ``res`` must already hold its parameters (``res.params``), data (``res.data``),
    weights (``res.weights``) and weighted residual (``res.residual``); this sets the
    standard errors, correlations and covariance of ``var_names``, the fit statistics
    of ``one`` (``chisqr``, ``redchi``, ``aic``, ``bic``, ``ndata``, ``nfev``,
    ``message``), R-squared and the uncertainties lmfit's ``eval_uncertainty`` needs.

    Parameters
    ----------
    res : lmfit.model.ModelResult
        The rebuilt result (changed in place).
    one : xarray.Dataset
        The archived fit (one slice of a fit archive, or a calibration).
    var_names : list of str
        The varied parameters, in the order of ``stderr`` and ``correl``.
    stderr, correl : numpy.ndarray
        Their standard errors (n,) and correlations (n, n); NaN when not estimated.

    Returns
    -------
    lmfit.model.ModelResult
        ``res``.
    """
    from lmfit.minimizer import MinimizerResult

    params = res.params
    errorbars = bool(np.all(np.isfinite(stderr)))
    covar = None
    if errorbars:
        c = np.array(correl, dtype=np.float64)
        np.fill_diagonal(c, 1.0)
        covar = c * np.outer(stderr, stderr)
        for i, a in enumerate(var_names):
            params[a].stderr = float(stderr[i])
            params[a].correl = {b: float(correl[i, j]) for j, b in enumerate(var_names)
                                if j != i and np.isfinite(correl[i, j])}
    y = np.asarray(res.data, dtype=np.float64)
    w = 1.0 if res.weights is None else res.weights
    res.chisqr = float(one["chisqr"])
    res.redchi = float(one["redchi"])
    res.aic = float(one["aic"])
    res.bic = float(one["bic"])
    res.ndata = int(one["ndata"])
    res.nvarys = len(var_names)
    res.nfree = res.ndata - len(var_names)
    res.nfev = int(one["nfev"])
    res.var_names = list(var_names)
    res.covar = covar
    res.errorbars = errorbars
    res.success = True
    res.aborted = False
    res.message = str(one["message"].item())
    res.method = "leastsq"
    sstot = float((((y - y.mean()) * w) ** 2).sum())
    res.rsquared = 1.0 - float((res.residual**2).sum()) / max(np.finfo(float).tiny, sstot)
    res.init_vals = list(res.init_values.items())
    res.result = MinimizerResult()
    res.result.params = params
    if errorbars:
        res.uvars = params.create_uvars(covar=covar)
    return res
