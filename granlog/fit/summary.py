"""Ensemble summaries of fits across seeds.

Two views of the same ensemble, side by side:

* the statistics of the per-seed fits: mean, standard deviation (ddof = 1) and
  standard error of the mean (std / sqrt(n)) of every parameter over the seeds whose
  fit succeeded (``success``: converged and identified; the values that a fit which
  did not identify its parameters keeps are left out);
* a fit of the seed-averaged data (the average ``density(time)`` at each time since
  the origin, or the average profile ``rho(z)`` below the lowest interface of the
  seeds) with the same law, window and sites.

For a nonlinear law the two need not agree: the fit of the mean is not the mean of
the fits. The spread across seeds is the honest uncertainty of a parameter for a
random initial state; the lmfit standard error of one seed measures misfit only.
"""

from __future__ import annotations

import warnings

import numpy as np
import xarray as xr

from ..errors import SceneError
from .registry import get_law

__all__ = ["ensemble_summary", "mean_curve_fit"]


def _stats(fits: xr.Dataset, dim: str) -> dict[str, xr.DataArray]:
    ok = fits["success"]
    v = fits["value"].where(ok)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        n = ok.sum(dim)
        mean = v.mean(dim)
        std = v.std(dim, ddof=1)
        sem = std / np.sqrt(n.where(n > 0))
    mean.attrs.update(long_name=f"mean over {dim} of the successful fits")
    std.attrs.update(long_name=f"standard deviation over {dim} (ddof = 1)")
    sem.attrs.update(long_name=f"standard error of the mean over {dim}, std / sqrt(n_success)")
    n.attrs.update(long_name=f"number of successful fits over {dim}", units="1")
    return {"mean_value": mean, "std_value": std, "sem_value": sem,
            "n_success": n.astype(np.int64)}


def mean_curve_fit(fits: xr.Dataset, run: xr.Dataset, *, dim: str = "seed") -> xr.Dataset:
    """Fit the ``dim``-averaged data of ``run`` with the law, window and sites of ``fits``.

    Relaxation laws: the average of the fitted variable over ``dim`` at each time,
    fitted over the same times. Profile laws: the average profile over ``dim`` with
    the lowest interface of the members, so that every fitted site lies in the
    particle phase of every member.
    """
    from .knight import fit_relaxation
    from .profile import fit_profile

    law = get_law(fits.attrs["law"])
    if law.kind == "relaxation":
        var = fits.attrs.get("variable", law.variable)
        avg = run[[var]].mean(dim, keep_attrs=True)
        times = fits.attrs.get("fit_times")
        if times is not None:  # exactly the times the members were fitted at
            avg = avg.sel(time=np.array([float(t) for t in str(times).split()]))
            t_min = t_max = None
        else:
            t_min, t_max = (None if v is None or not np.isfinite(v) else float(v)
                            for v in (fits.attrs.get("t_min"), fits.attrs.get("t_max")))
        return fit_relaxation(avg, law, t_min, t_max, variable=var)
    sub = run[[law.variable, "interface"]] if "interface" in run else run[[law.variable]]
    avg = sub[[law.variable]].mean(dim, keep_attrs=True)
    if "interface" in sub:
        avg["interface"] = sub["interface"].min(dim)
    return fit_profile(avg, times=fits["time"].values, law=law,
                       z_min=int(fits.attrs["z_min"]), top_exclude=int(fits.attrs["top_exclude"]))


def ensemble_summary(fits: xr.Dataset, run: xr.Dataset | None = None, *,
                     dim: str = "seed") -> xr.Dataset:
    """Ensemble statistics of per-seed fits, and optionally a fit of the mean curve.

    Parameters
    ----------
    fits : xarray.Dataset
        A fit dataset (:func:`granlog.fit_knight`, :func:`granlog.fit_profile`, or any
        law of the registry) with a ``dim`` dimension.
    run : xarray.Dataset, optional
        The run that was fitted: with it, the ``dim``-averaged data are fitted too
        (variables ``mean_curve_*``).
    dim : str
        The ensemble dimension (default ``"seed"``); other dimensions (``time`` of
        profile fits, sweep dimensions) are kept.

    Returns
    -------
    xarray.Dataset
        ``mean_value``, ``std_value``, ``sem_value`` (..., param) over the fits with
        ``success`` only, ``n_success`` and ``n_fits``; with ``run``:
        ``mean_curve_value``, ``mean_curve_stderr`` (..., param),
        ``mean_curve_success``, ``mean_curve_identified``, ``mean_curve_redchi``,
        ``mean_curve_message``, ``mean_curve_report`` (the values of a mean-curve fit
        that converged without identifying its parameters are kept, with
        ``mean_curve_success = False``, as in the fit datasets). Attributes: those of ``fits``, with
        ``granlog_kind = "fit_summary"`` and ``summary_dim``.
    """
    if dim not in fits.dims:
        raise SceneError(f"the fits have no {dim!r} dimension (dims {tuple(fits.dims)})")
    out = xr.Dataset(_stats(fits, dim))
    out["n_fits"] = xr.DataArray(np.int64(fits.sizes[dim]),
                                 attrs={"long_name": f"number of fits over {dim}"})
    if run is not None:
        mc = mean_curve_fit(fits, run, dim=dim)
        for name in ("value", "stderr", "success", "identified", "redchi", "message",
                     "report"):
            out[f"mean_curve_{name}"] = mc[name]
            out[f"mean_curve_{name}"].attrs.update(mc[name].attrs)
            out[f"mean_curve_{name}"].attrs["long_name"] = (
                f"fit of the {dim}-averaged data: " + mc[name].attrs.get("long_name", name))
    out = out.drop_vars("param2", errors="ignore")
    out.attrs = dict(fits.attrs)
    out.attrs["granlog_kind"] = "fit_summary"
    out.attrs["summary_dim"] = dim
    return out
