"""Fits of the Knight law, Eq. (1), to any compared curve (independent of granlog.fit).

.. math:: \\rho(t) = \\rho_\\infty - \\frac{\\delta\\rho_\\infty}{1 + G \\ln(1 + t/\\tau)}

Unweighted least squares with ``scipy.optimize.least_squares`` (trust-region
reflective, bounds rho_inf in (0, 1.5), delta_rho_inf > 0, G > 0, tau > 0 fitted as
ln tau), started from several values of tau; standard errors from the Jacobian at
the optimum. The fitted G and tau drift with the window (docs/fitting.md), so every fit
carries its window.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

__all__ = ["knight", "fit_knight_curve", "PARAMS"]

#: Parameter names, in the order of Eq. (1).
PARAMS = ("rho_inf", "delta_rho_inf", "G", "tau")


def knight(t, rho_inf, delta_rho_inf, G, tau):
    """Eq. (1) evaluated at times ``t``."""
    t = np.asarray(t, dtype=np.float64)
    return rho_inf - delta_rho_inf / (1.0 + G * np.log1p(t / tau))


def fit_knight_curve(t, rho, *, t_min=None, t_max=None):
    """Fit Eq. (1) to ``rho(t)`` on the window [t_min, t_max].

    Parameters
    ----------
    t, rho : array_like
        Times (counted from the origin of the fit) and densities.
    t_min, t_max : float, optional
        Inclusive window (default: every point).

    Returns
    -------
    dict
        ``value`` and ``stderr`` (dicts over :data:`PARAMS`), ``rms`` residual,
        ``success``, ``message``, ``n`` points, ``window`` (t_first, t_last).
    """
    t = np.asarray(t, dtype=np.float64)
    rho = np.asarray(rho, dtype=np.float64)
    keep = np.isfinite(rho) & np.isfinite(t)
    if t_min is not None:
        keep &= t >= t_min
    if t_max is not None:
        keep &= t <= t_max
    t, rho = t[keep], rho[keep]
    nan = dict.fromkeys(PARAMS, float("nan"))
    if t.size < 6 or np.ptp(rho) == 0:
        return {"value": nan, "stderr": dict(nan), "rms": float("nan"), "success": False,
                "message": f"too few points ({t.size}) or constant data", "n": int(t.size),
                "window": (float(t.min()) if t.size else np.nan,
                           float(t.max()) if t.size else np.nan)}

    def resid(p):
        return knight(t, p[0], p[1], p[2], np.exp(p[3])) - rho

    best = None
    span = rho[-1] - rho[0]
    for ln_tau in np.log(np.geomspace(max(t[0], 1e-3), t[-1], 7)):
        x0 = [min(rho[-1] + 0.5 * abs(span) + 1e-3, 1.49), abs(span) + 1e-3, 0.3, ln_tau]
        try:
            res = least_squares(resid, x0, bounds=([0.0, 0.0, 0.0, -30.0], [1.5, 5.0, 1e3, 60.0]),
                                x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14,
                                max_nfev=4000)
        except (ValueError, FloatingPointError):  # pragma: no cover (defensive)
            continue
        if best is None or res.cost < best.cost:
            best = res
    if best is None:
        return {"value": nan, "stderr": dict(nan), "rms": float("nan"), "success": False,
                "message": "least_squares failed", "n": int(t.size),
                "window": (float(t[0]), float(t[-1]))}
    p = best.x
    value = dict(zip(PARAMS, [p[0], p[1], p[2], float(np.exp(p[3]))], strict=True))
    dof = max(t.size - 4, 1)
    s2 = 2.0 * best.cost / dof
    J = best.jac
    try:
        cov = np.linalg.inv(J.T @ J) * s2
        err = np.sqrt(np.abs(np.diag(cov)))
        err[3] = err[3] * value["tau"]  # d tau = tau d ln tau
    except np.linalg.LinAlgError:
        err = np.full(4, np.nan)
    stderr = dict(zip(PARAMS, err.tolist(), strict=True))
    return {"value": value, "stderr": stderr, "rms": float(np.sqrt(2.0 * best.cost / t.size)),
            "success": bool(best.success), "message": str(best.message), "n": int(t.size),
            "window": (float(t[0]), float(t[-1]))}
