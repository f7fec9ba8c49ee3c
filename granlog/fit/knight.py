"""Fits of relaxation laws to ``density(time)``: the Knight law Eq. (1) and its rivals.

:func:`fit_knight` fits Eq. (1) per seed (and per index of any other dimension, such
as a sweep's ``gamma`` or ``D``) over a time window. :func:`fit_relaxation` is the
same routine for any relaxation law of the registry (:mod:`granlog.fit.registry`).
With ``origin = "gap"`` the run's ``time`` already counts from each seed's origin
(the instant the interface gap first reaches 0.8), which is the paper's t = 0.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from ..errors import SceneError
from ..provenance import check_consistent
from .attrs import fit_attrs
from .core import Errors, fit_along
from .registry import Law, get_law

__all__ = ["fit_knight", "fit_relaxation", "time_window"]


def time_window(time: npt.ArrayLike, t_min: float | None = None,
                t_max: float | None = None) -> npt.NDArray[np.bool_]:
    """Boolean mask of the times in [t_min, t_max] (``None``: no bound on that side)."""
    t = np.asarray(time, dtype=np.float64)
    keep = np.ones(t.shape, dtype=bool)
    if t_min is not None:
        keep &= t >= t_min
    if t_max is not None:
        keep &= t <= t_max
    return keep


def fit_relaxation(ds: xr.Dataset, law: str | Law = "knight", t_min: float | None = None,
                   t_max: float | None = None, *, errors: Errors = "coerce",
                   variable: str | None = None, min_points: int | None = None,
                   bound_tol: float = 1e-8, fit_kws: Mapping[str, Any] | None = None,
                   guess_kws: Mapping[str, Any] | None = None) -> xr.Dataset:
    """Fit a relaxation law to a run's ``density(time)``, one fit per seed.

    Parameters
    ----------
    ds : xarray.Dataset
        A run dataset (eager or dask-chunked) with a ``time`` dimension; every other
        dimension of the fitted variable (``seed``, sweep dimensions) is kept.
    law : str or Law
        A registered relaxation law (``"knight"``: Eq. (1)).
    t_min, t_max : float, optional
        Fit window on the run's ``time`` (inclusive; default: every output time).
    errors : {"coerce", "raise"}
        Failed fits are data (``success = False``, ``message``), or raise.
    variable : str, optional
        Variable to fit (default: the law's, ``"density"``).
    min_points, bound_tol, fit_kws, guess_kws
        See :func:`granlog.fit.core.fit_slice`.

    Returns
    -------
    xarray.Dataset
        The fit dataset of the data contract (see :func:`fit_knight`).
    """
    check_consistent(ds, "the run")  # e.g. runs concatenated with xr.open_mfdataset
    law = get_law(law, kind="relaxation")
    variable = variable or law.variable
    if variable not in ds:
        raise SceneError(f"the dataset has no variable {variable!r} to fit")
    y = ds[variable]
    if "time" not in y.dims:
        raise SceneError(f"variable {variable!r} has no 'time' dimension (dims {y.dims})")
    keep = time_window(ds["time"].values, t_min, t_max)
    mask = ds["time"].copy(data=keep)
    model = law.make_model()
    out = fit_along(y, model, dim="time", mask=mask, min_points=min_points,
                    bound_tol=bound_tol, fit_kws=fit_kws, guess_kws=guess_kws, errors=errors)
    out = out.rename({"x_first": "t_first", "x_last": "t_last"})
    out["t_first"].attrs.update(long_name="first time fitted", units="1")
    out["t_last"].attrs.update(long_name="last time fitted", units="1")
    sel = ds["time"].values[keep]
    window: dict[str, Any] = {
        "t_min": float(sel.min()) if sel.size else np.nan,
        "t_max": float(sel.max()) if sel.size else np.nan,
        "t_min_requested": "none" if t_min is None else float(t_min),
        "t_max_requested": "none" if t_max is None else float(t_max),
        "n_times": int(keep.sum()),
        # as text: a NetCDF attribute of length 1 would come back as a scalar
        "fit_times": " ".join(repr(float(t)) for t in sel),
        "variable": variable,
    }
    out.attrs = fit_attrs(law, ds, model, window)
    return out


def fit_knight(ds: xr.Dataset, t_min: float | None = None, t_max: float | None = None, *,
               errors: Errors = "coerce", variable: str = "density",
               min_points: int | None = None, bound_tol: float = 1e-8,
               fit_kws: Mapping[str, Any] | None = None,
               guess_kws: Mapping[str, Any] | None = None) -> xr.Dataset:
    """Fit the Knight law, Eq. (1), to ``density(time)`` of a run, one fit per seed.

    .. math:: \\rho(t) = \\rho_\\infty - \\frac{\\delta\\rho_\\infty}{1 + G \\ln(1 + t/\\tau)}

    Unweighted least squares (lmfit ``leastsq``) from the data-driven start of
    :meth:`KnightModel.guess`, mapped over ``seed`` (and any other dimension) with
    Dask when ``ds`` is chunked; eager and chunked inputs give identical numbers.

    Parameters
    ----------
    ds : xarray.Dataset
        A run dataset. With ``origin = "gap"`` its ``time`` counts from each seed's
        origin, as in the paper's Fig. 2.
    t_min, t_max : float, optional
        Fit window on ``time``, inclusive (default: all output times). Fitted G and
        tau drift with the window (large late-time corrections): the window is
        recorded in the attributes ``t_min``, ``t_max`` and per seed in
        ``t_first``, ``t_last``.
    errors : {"coerce", "raise"}
        ``"coerce"`` (default): a failed fit gives ``success = False`` and the reason
        in ``message``, and the other seeds go on: NaN values when it did not run or
        did not converge (too few points, NaN or constant data, no convergence);
        lmfit's values kept, with ``identified = False``, when it converged but the
        data do not identify its parameters (a standard error above the value, a
        correlation above 0.9999 in magnitude, a parameter on its bound: see
        :mod:`granlog.fit.identify`). ``"raise"``: raise :class:`~granlog.fit.FitError`.
    variable : str
        Variable fitted (default ``"density"``).
    min_points, bound_tol, fit_kws, guess_kws
        See :func:`granlog.fit.core.fit_slice`.

    Returns
    -------
    xarray.Dataset
        ``granlog_kind = "fit_knight"``, coordinates ``param`` = (rho_inf,
        delta_rho_inf, G, tau) and ``param2``; ``value``, ``stderr``, ``init_value``
        (seed, param); ``correl`` (seed, param, param2); ``chisqr``, ``redchi``,
        ``aic``, ``bic``, ``ndata``, ``nfev``, ``success``, ``identified``, ``message``,
        ``report``, ``t_first``, ``t_last`` (seed). Only ``success`` fits are to be used
        (``ensemble_summary`` does). Lazy when ``ds`` is dask-backed.
    """
    return fit_relaxation(ds, "knight", t_min, t_max, errors=errors, variable=variable,
                          min_points=min_points, bound_tol=bound_tol, fit_kws=fit_kws,
                          guess_kws=guess_kws)
