"""Mobility laws and the lattice flux of Eq. (7), in plain NumPy.

This module is the readable reference of the model. The compiled kernels in
:mod:`granlog.kernels` implement the same formulas and are tested against it.

The flux through the bottom face of site ``z`` is (Eq. (7) with xi = 1)

.. math:: F(z) = \\rho(z)\\, m(\\alpha), \\qquad \\alpha = \\frac{\\rho(z)}{1 - \\rho(z-1)}

with the two walls of Section III, rho(0) = 1 and rho(L+1) = 0, so that
F(1) = 0 and F(L+1) = 0 and the mass is conserved exactly.

Guard: where ``1 - rho(z-1) <= 0`` or ``rho(z) <= 0`` the flux is
defined as 0, its smooth limit, instead of letting inf/nan through.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from .errors import SceneError

__all__ = [
    "MOBILITIES",
    "mobility",
    "flux",
    "stability_bound",
]

#: Names of the mobility laws granlog knows.
MOBILITIES = ("exponential", "fermi")


def mobility(alpha: npt.ArrayLike, gamma: float,
             law: str = "exponential") -> npt.NDArray[np.float64]:
    """Mobility m(alpha) = |v| / D.

    Parameters
    ----------
    alpha : array_like
        Ratio rho(z) / (1 - rho(z-1)), >= 0.
    gamma : float
        Tapping parameter gamma > 0.
    law : {"exponential", "fermi"}
        ``"exponential"``: m = exp(-alpha / gamma), Eq. (5).
        ``"fermi"``: m = 1 / (1 + exp((alpha - 1) / gamma)), the Discussion's law.
    """
    alpha = np.asarray(alpha, dtype=np.float64)
    if law == "exponential":
        return np.exp(-alpha / gamma)
    if law == "fermi":
        # 1/(1+e^x) from e = exp(-|x|) <= 1, which never overflows
        x = (alpha - 1.0) / gamma
        with np.errstate(under="ignore"):
            e = np.exp(-np.abs(x))
        return np.where(x > 0, e / (1.0 + e), 1.0 / (1.0 + e))
    raise SceneError(f"mobility = {law!r} is not one of {', '.join(map(repr, MOBILITIES))}")


def flux(rho: npt.ArrayLike, gamma: float, law: str = "exponential") -> npt.NDArray[np.float64]:
    """Face fluxes F(z), z = 1..L+1, of the lattice model with its two walls.

    Parameters
    ----------
    rho : ndarray, shape (..., L)
        Densities of sites 1..L.
    gamma : float
        Tapping parameter.
    law : str
        Mobility law, see :func:`mobility`.

    Returns
    -------
    ndarray, shape (..., L + 1)
        ``F[..., k]`` is the flux F(z = k + 1) through the bottom face of site k + 1;
        ``F[..., 0] = 0`` (bottom wall, rho(0) = 1) and ``F[..., L] = 0`` (top wall).
        Eq. (9) reads ``drho/dt = D * (F[..., 1:] - F[..., :-1])``.
    """
    rho = np.asarray(rho, dtype=np.float64)
    below = np.concatenate([np.ones(rho.shape[:-1] + (1,)), rho[..., :-1]], axis=-1)
    void = 1.0 - below
    ok = (void > 0.0) & (rho > 0.0)
    alpha = np.where(ok, rho / np.where(ok, void, 1.0), 0.0)
    with np.errstate(under="ignore"):
        f = np.where(ok, rho * mobility(alpha, gamma, law), 0.0)
    zero = np.zeros(rho.shape[:-1] + (1,))
    return np.concatenate([f, zero], axis=-1)


@lru_cache(maxsize=256)
def _sup_k_m(gamma: float, law: str) -> float:
    # M(gamma) = sup_{k >= 0} k m(k): the largest inflow into a site, in units of its void.
    if law == "exponential":
        return gamma / math.e
    from scipy.optimize import minimize_scalar  # heavy; only the Fermi law needs it

    res = minimize_scalar(
        lambda k: -k * float(mobility(k, gamma, law)),
        bounds=(0.0, 1.0 + 60.0 * gamma),
        method="bounded",
        options={"xatol": 1e-12},
    )
    return -res.fun


def _sup_m(gamma: float, law: str) -> float:
    # sup_k m(k): both laws decrease in alpha, so the maximum is m(0)
    return 1.0 if law == "exponential" else 1.0 / (1.0 + math.exp(-1.0 / gamma))


def stability_bound(gamma: float, law: str = "exponential") -> float:

    """Largest D for which the map Eq. (10) provably keeps 0 <= rho <= 1.

    The outflow of a site is at most D rho(z) m(0) (m decreases in alpha), and the
    inflow from above is at most D (1 - rho(z)) M(gamma) with M = sup_k k m(k). Both are
    non-negative, so the map keeps 0 <= rho <= 1 whenever
    ``D <= min(1 / m(0), 1 / M(gamma))``. For the exponential law m(0) = 1 and
    M = gamma / e: the bound is ``min(1, e / gamma)``. For the Fermi law
    m(0) = 1 / (1 + e^{-1/gamma}), so the bound can exceed 1 (1.368 at gamma = 1); there
    the 1/m(0) side is lowered by a relative 1e-10 so that rounding cannot make a density
    negative (at exactly 1/m(0), rho(z) - D F(z) can round to -1 ulp).
    The bound is sharp for the exponential law and matches the measured edge of the
    Fermi law to ~1e-3 (``docs/stability.md``).
    """
    if not gamma > 0:
        raise SceneError(f"gamma = {gamma!r} is out of range: allowed > 0")
    gamma = float(gamma)
    low_side = 1.0 / _sup_m(gamma, law)
    if low_side > 1.0:
        # Fermi: D > 1, so D F(z) can exceed rho(z) by an ulp when D m(alpha) rounds to 1;
        # a relative margin of 1e-10 keeps rho >= 0 exactly in float64.
        low_side *= 1.0 - _LOW_SIDE_MARGIN
    return min(low_side, 1.0 / _sup_k_m(gamma, law))


#: Relative margin below 1/m(0) when that side binds (Fermi law): see stability_bound.
_LOW_SIDE_MARGIN = 1e-10
