"""The fitted laws: plain functions first, thin lmfit Models around them.

Eq. (1), the Knight law of the average density,

    rho(t) = rho_inf - delta_rho_inf / (1 + G ln(1 + t / tau)),

and Eq. (13), the profile of the particle phase,

    rho_p(z) = rho_1 - s (ln z)^beta.

The functions (:func:`knight`, :func:`profile_law`) are plain NumPy, safe to call on
any array (and under Dask). The Models (:class:`KnightModel`, :class:`ProfileModel`)
add parameter hints whose bounds keep the law defined, and a ``guess()`` that starts
from the data alone: both laws are linear in two of their parameters once the others
are fixed, so ``guess`` scans the nonlinear ones on a grid and solves the linear ones
by least squares (variable projection), taking the best point of the grid.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from lmfit import Model
from lmfit.models import COMMON_INIT_DOC, update_param_vals

from ..errors import SceneError
from .core import FloatArray

__all__ = [
    "knight",
    "profile_law",
    "KnightModel",
    "ProfileModel",
    "TAU_MIN",
    "BETA_MAX",
]

#: Lower bound of tau in Eq. (1): tau > 0 keeps t / tau finite (documented in docs/fitting.md).
TAU_MIN = 1e-12
#: Upper bound of beta in Eq. (13): keeps (ln z)^beta finite in float64 for z up to 1e8.
BETA_MAX = 50.0


def knight(t: npt.ArrayLike, rho_inf: float = 1.0, delta_rho_inf: float = 0.1, G: float = 1.0,
           tau: float = 1.0) -> FloatArray:
    """The Knight law, Eq. (1) of the paper.

    .. math:: \\rho(t) = \\rho_\\infty - \\frac{\\delta\\rho_\\infty}{1 + G \\ln(1 + t/\\tau)}

    Parameters
    ----------
    t : array_like
        Time since the origin (t >= 0).
    rho_inf : float
        Asymptotic density.
    delta_rho_inf : float
        rho_inf - rho(0).
    G : float
        Dimensionless rate of the logarithm (G >= 0 keeps the denominator >= 1).
    tau : float
        Time scale (tau > 0).

    Returns
    -------
    ndarray
        rho(t), float64.
    """
    t = np.asarray(t, dtype=np.float64)
    out: FloatArray = rho_inf - delta_rho_inf / (1.0 + G * np.log1p(t / tau))
    return out


def profile_law(z: npt.ArrayLike, rho_1: float = 1.0, s: float = 1e-3,
                beta: float = 1.0) -> FloatArray:
    """The profile of the particle phase, Eq. (13) of the paper.

    .. math:: \\rho_p(z) = \\rho_1 - s\\,(\\ln z)^\\beta

    Parameters
    ----------
    z : array_like
        Lattice sites, z >= 1 (so that ln z >= 0; ln 1 = 0 gives rho_p(1) = rho_1).
    rho_1 : float
        Density at the bottom site z = 1.
    s : float
        Amplitude of the decrease, s >= 0.
    beta : float
        Exponent, 0 < beta <= BETA_MAX.

    Returns
    -------
    ndarray
        rho_p(z), float64.
    """
    z = np.asarray(z, dtype=np.float64)
    out: FloatArray = rho_1 - s * np.log(z) ** beta
    return out


def _linear_lsq(basis: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Least squares y ~ a + b * basis along the last axis; returns (a, b, sse).

    ``basis`` has shape (..., n); ``y`` shape (n,). Degenerate bases get sse = inf.
    """
    n = y.size
    fm = basis.mean(axis=-1, keepdims=True)
    ym = y.mean()
    df = basis - fm
    var = np.einsum("...i,...i->...", df, df) / n
    cov = df @ (y - ym) / n
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = cov / var
        sse = n * (np.var(y) - cov * slope)
    ok = np.isfinite(slope) & (var > 0)
    sse = np.where(ok, sse, np.inf)
    intercept = ym - slope * fm[..., 0]
    return intercept, slope, sse


class KnightModel(Model):
    """lmfit Model of the Knight law, Eq. (1), with parameters rho_inf, delta_rho_inf, G, tau.

    Hints: ``G >= 0`` and ``tau >= TAU_MIN > 0`` keep 1 + G ln(1 + t/tau) >= 1, so the
    law is finite for every t >= 0. ``rho_inf`` and ``delta_rho_inf`` are free.
    The independent variable is ``t``.
    """

    def __init__(self, independent_vars: Sequence[str] = ("t",), prefix: str = "",
                 nan_policy: str = "raise", **kwargs: Any) -> None:
        kwargs.update({"prefix": prefix, "nan_policy": nan_policy,
                       "independent_vars": list(independent_vars)})
        super().__init__(knight, **kwargs)
        self.set_param_hint("G", min=0.0)
        self.set_param_hint("tau", min=TAU_MIN)

    __init__.__doc__ = COMMON_INIT_DOC

    def guess(self, data: npt.ArrayLike, t: npt.ArrayLike | None = None, *, n_grid: int = 25,
              **kwargs: Any) -> Any:
        """Starting values from the data alone (variable projection on a grid).

        For fixed (G, tau), Eq. (1) is linear in (rho_inf, delta_rho_inf). ``tau`` is
        scanned log-uniformly over the positive times of the data and ``G`` so that
        G ln(1 + t_max/tau) runs from 1e-2 to 1e3; at each grid point the linear pair
        is solved by least squares and the point of least squared residual is returned.

        Parameters
        ----------
        data : array_like
            rho(t).
        t : array_like
            Times (t >= 0), same shape as ``data``.
        n_grid : int
            Grid points per nonlinear parameter.
        **kwargs
            Values that override the guess (e.g. ``tau=800.0``).

        Returns
        -------
        lmfit.Parameters
        """
        if t is None:
            raise SceneError("KnightModel.guess needs the times t")
        y = np.asarray(data, dtype=np.float64).ravel()
        t = np.asarray(t, dtype=np.float64).ravel()
        pars = self.make_params()
        tpos = t[t > 0]
        if y.size < 2 or tpos.size == 0 or not np.all(np.isfinite(y)):
            pars[f"{self.prefix}rho_inf"].set(value=float(np.nanmax(y)) if y.size else 1.0)
            pars[f"{self.prefix}delta_rho_inf"].set(value=float(np.ptp(y)) if y.size else 0.1)
            pars[f"{self.prefix}G"].set(value=1.0)
            pars[f"{self.prefix}tau"].set(value=float(tpos.min()) if tpos.size else 1.0)
            return update_param_vals(pars, self.prefix, **kwargs)
        taus = np.geomspace(max(tpos.min(), TAU_MIN), tpos.max(), n_grid)
        umax = np.log1p(tpos.max() / taus)                      # (ntau,)
        gu = np.geomspace(1e-2, 1e3, n_grid)                    # G * umax
        G = gu[None, :] / umax[:, None]                          # (ntau, nG)
        u = np.log1p(t[None, :] / taus[:, None])                 # (ntau, n)
        basis = 1.0 / (1.0 + G[:, :, None] * u[:, None, :])      # (ntau, nG, n)
        a, b, sse = _linear_lsq(basis, y)
        i, j = np.unravel_index(np.argmin(sse), sse.shape)
        pars[f"{self.prefix}rho_inf"].set(value=float(a[i, j]))
        pars[f"{self.prefix}delta_rho_inf"].set(value=float(-b[i, j]))
        pars[f"{self.prefix}G"].set(value=float(G[i, j]))
        pars[f"{self.prefix}tau"].set(value=float(taus[i]))
        return update_param_vals(pars, self.prefix, **kwargs)


class ProfileModel(Model):
    """lmfit Model of the particle-phase profile, Eq. (13), with parameters rho_1, s, beta.

    Hints: ``s >= 0`` (the density decreases upwards) and ``0 <= beta <= BETA_MAX``
    (``(ln z)^beta`` is defined for z >= 1 and stays finite); ``rho_1`` is free. A fit
    that ends on one of these bounds is flagged as failed by the fit routines.
    The independent variable is ``z``.
    """

    def __init__(self, independent_vars: Sequence[str] = ("z",), prefix: str = "",
                 nan_policy: str = "raise", **kwargs: Any) -> None:
        kwargs.update({"prefix": prefix, "nan_policy": nan_policy,
                       "independent_vars": list(independent_vars)})
        super().__init__(profile_law, **kwargs)
        self.set_param_hint("s", min=0.0)
        self.set_param_hint("beta", min=0.0, max=BETA_MAX)

    __init__.__doc__ = COMMON_INIT_DOC

    def guess(self, data: npt.ArrayLike, z: npt.ArrayLike | None = None, *, n_grid: int = 61,
              **kwargs: Any) -> Any:
        """Starting values from the data alone (variable projection on a grid of beta).

        For fixed beta, Eq. (13) is linear in (rho_1, s): ``beta`` is scanned
        log-uniformly over [0.05, 20], (rho_1, s) solved by least squares at each
        value, and the best value with s > 0 returned (beta = 1 and s from the
        end points when no grid value gives s > 0).

        Parameters
        ----------
        data : array_like
            rho(z) of the particle phase.
        z : array_like
            Sites (z >= 1), same shape as ``data``.
        n_grid : int
            Grid points in beta.
        **kwargs
            Values that override the guess.

        Returns
        -------
        lmfit.Parameters
        """
        if z is None:
            raise SceneError("ProfileModel.guess needs the sites z")
        y = np.asarray(data, dtype=np.float64).ravel()
        z = np.asarray(z, dtype=np.float64).ravel()
        pars = self.make_params()
        lnz = np.log(np.maximum(z, 1.0))
        betas = np.geomspace(0.05, 20.0, n_grid)
        if y.size >= 2 and np.all(np.isfinite(y)) and np.ptp(lnz) > 0:
            basis = lnz[None, :] ** betas[:, None]
            a, b, sse = _linear_lsq(basis, y)
            sse = np.where(b < 0, sse, np.inf)  # s = -b must be positive
        else:
            sse = np.full(betas.shape, np.inf)
        if np.all(np.isinf(sse)):
            beta = 1.0
            span = np.ptp(lnz) if y.size else 0.0
            s = float(max((y[0] - y[-1]) / span, 1e-12)) if span > 0 else 1e-12
            rho_1 = float(y[0]) if y.size else 1.0
        else:
            k = int(np.argmin(sse))
            beta, s, rho_1 = float(betas[k]), float(-b[k]), float(a[k])
        pars[f"{self.prefix}rho_1"].set(value=rho_1)
        pars[f"{self.prefix}s"].set(value=s)
        pars[f"{self.prefix}beta"].set(value=beta)
        return update_param_vals(pars, self.prefix, **kwargs)
