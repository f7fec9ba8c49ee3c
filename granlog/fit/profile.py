"""Fits of the particle-phase profile, Eq. (13), one per (seed, time).

Which sites are fitted
----------------------
Eq. (13), rho_p(z) = rho_1 - s (ln z)^beta, describes the particle phase, the sites
below the interface b(t) (Eq. (14): rho = rho_p for z <= b, 0 above). By default
:func:`fit_profile` fits the sites ``z = z_min .. b - top_exclude`` with
``z_min = 2`` and ``top_exclude = 3``:

* z = 1 is left out: its outflow is blocked by the wall (F(1) = 0 because
  1 - rho(0) = 0), so it is a one-site boundary layer, not the bulk law. Measured at
  gamma = 1.8, t = 10240 (seed 0), it sits 0.0037 above the fit of z >= 2, 18 times
  the bulk residual (2e-4); and since ln 1 = 0 it carries no information on s or
  beta, it would only pull rho_1. (Fitting from z = 2 also lands closest to the
  paper's published Fig. 3 values; ``z_min=1`` is available.)
* the interface site b is left out: it holds the partly filled top layer (its
  density is the ``gap``, anywhere in (0, 1]), not the bulk profile;
* the two sites below it, b - 1 and b - 2, are left out too: they carry the
  disturbance of the moving interface (at gamma = 1.8, t = 10240 the site b - 1 is
  0.045 above the fit and b - 2 is 0.003 below it, 200 and 15 times the bulk
  residual), which would dominate an unweighted fit.

The interface is the run's ``interface`` variable (top-most site with rho above the
scene's ``interface_threshold``). Both choices are attributes of the fit dataset.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from .._checks import check_int
from ..errors import SceneError
from ..provenance import check_consistent
from .attrs import fit_attrs
from .core import Errors, fit_along
from .registry import Law, get_law

__all__ = ["fit_profile", "profile_sites", "select_times", "Z_MIN", "TOP_EXCLUDE"]

#: Default lowest fitted site (z = 1 is the wall's boundary layer).
Z_MIN = 2
#: Default number of sites left out at the top of the particle phase (b, b-1, b-2).
TOP_EXCLUDE = 3


def select_times(ds: xr.Dataset, times: npt.ArrayLike | None) -> xr.Dataset:
    """``ds`` at the output times ``times`` (exact match; None: every time)."""
    if times is None:
        return ds
    want = np.atleast_1d(np.asarray(times, dtype=np.float64))
    have = ds["time"].values
    missing = [float(t) for t in want if not np.any(have == t)]
    if missing:
        raise SceneError(
            f"times {', '.join(f'{t:g}' for t in missing)} are not output times of the run; "
            "available: "
            f"{', '.join(f'{t:g}' for t in have)}"
        )
    return ds.sel(time=want)


def profile_sites(ds: xr.Dataset, *, sites: str = "particle", z_min: int = Z_MIN,
                  top_exclude: int = TOP_EXCLUDE) -> xr.DataArray:
    """Boolean mask over (..., time, z) of the sites fitted (see the module docstring).

    ``sites = "particle"``: z_min <= z <= interface - top_exclude; ``"column"``: every
    site z >= z_min.
    """
    z = ds["z"]
    mask = z >= z_min
    if sites == "particle":
        mask = mask & (z <= ds["interface"] - top_exclude)
    return mask


def fit_profile(ds: xr.Dataset, times: npt.ArrayLike | None = None, *,
                law: str | Law = "profile", z_min: int = Z_MIN, top_exclude: int = TOP_EXCLUDE,
                errors: Errors = "coerce", min_points: int | None = None,
                bound_tol: float = 1e-8, fit_kws: Mapping[str, Any] | None = None,
                guess_kws: Mapping[str, Any] | None = None) -> xr.Dataset:
    """Fit Eq. (13) to the particle-phase profile rho(z), one fit per (seed, time).

    .. math:: \\rho_p(z) = \\rho_1 - s\\,(\\ln z)^\\beta, \\qquad z_{min} \\le z \\le b - k

    Parameters
    ----------
    ds : xarray.Dataset
        A run with profiles (``rho(seed, time, z)``, from ``profiles = true``) and
        ``interface``; eager or dask-chunked.
    times : sequence of float, optional
        Output times to fit (exact values of the run's ``time``; default: all).
    law : str or Law
        A registered profile law (default ``"profile"``, Eq. (13)).
    z_min : int
        Lowest site fitted (default 2: z = 1 is the wall's boundary layer).
    top_exclude : int
        Sites left out at the top of the particle phase: ``k = top_exclude``, the
        fit ends at z = b - k (default 3: the interface site and two below it).
    errors : {"coerce", "raise"}
        Failed fits are data (``success = False``, ``message``; see
        :func:`granlog.fit_knight`), or raise.
    min_points, bound_tol, fit_kws, guess_kws
        See :func:`granlog.fit.core.fit_slice`.

    Returns
    -------
    xarray.Dataset
        ``granlog_kind = "fit_profile"``, dims (seed, time, param) (plus any sweep
        dimension); ``value``, ``stderr``, ``init_value``, ``correl``, ``chisqr``,
        ``redchi``, ``aic``, ``bic``, ``ndata``, ``nfev``, ``success``, ``identified``,
        ``message``, ``report``, the sites fitted ``z_first``, ``z_last`` and the run's
        ``interface``. Lazy when ``ds`` is dask-backed.
    """
    check_consistent(ds, "the run")  # e.g. runs concatenated with xr.open_mfdataset
    law = get_law(law, kind="profile")
    if law.variable not in ds:
        raise SceneError(
            f"the dataset has no {law.variable!r} profiles to fit: run the scene with "
            "profiles = true"
        )
    if law.sites == "particle" and "interface" not in ds:
        raise SceneError("the dataset has no 'interface' variable to bound the particle phase")
    z_min = check_int("z_min", z_min)
    top_exclude = check_int("top_exclude", top_exclude)
    if z_min < 1:
        raise SceneError(f"z_min = {z_min}: sites start at z = 1 (ln z must be >= 0)")
    if top_exclude < 0:
        raise SceneError(f"top_exclude = {top_exclude}: must be >= 0")
    sub = select_times(ds, times)
    mask = profile_sites(sub, sites=law.sites, z_min=z_min, top_exclude=top_exclude)
    model = law.make_model()
    out = fit_along(sub[law.variable], model, dim="z", mask=mask, min_points=min_points,
                    bound_tol=bound_tol, fit_kws=fit_kws, guess_kws=guess_kws, errors=errors)
    out = out.rename({"x_first": "z_first", "x_last": "z_last"})
    out["z_first"].attrs.update(long_name="lowest site fitted", units="1")
    out["z_last"].attrs.update(long_name="highest site fitted", units="1")
    if "interface" in sub:
        out["interface"] = sub["interface"].astype(np.int64)
    if "time" in out.coords:
        out["time"].attrs.update(sub["time"].attrs)
    window: dict[str, Any] = {
        "sites": law.sites,
        "z_min": z_min,
        "top_exclude": top_exclude,
        "site_rule": (f"z = {z_min} .. interface - {top_exclude}" if law.sites == "particle"
                      else f"z = {z_min} .. L"),
    }
    out.attrs = fit_attrs(law, ds, model, window)
    return out
