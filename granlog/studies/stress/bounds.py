"""The one-step stability bound of the map Eq. (10), and the packings of the scan.

One step of the map reads ``rho'(z) = rho(z) (1 - D m_z) + D F(z+1)`` with
``m_z <= m(0)`` and ``F(z+1) <= (1 - rho(z)) M``, ``M = sup_k k m(k)``. So
``D m(0) <= 1`` keeps rho' >= 0 and ``D M <= 1`` keeps rho' <= 1. Both sides are
attained (a small density over an empty site; a nearly full site over a full one with
``alpha* = argmax_k k m(k)`` above it), which the ``"worst"`` packing of
:func:`packing` sets up at the bottom of the column.

:func:`sharp_bound` computes this bound here, from :func:`worst_alpha`, independently of
:func:`granlog.mobility.stability_bound` (the bound granlog enforces).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

from ...mobility import mobility

__all__ = ["PACKINGS", "worst_alpha", "sharp_bound", "packing"]

#: Initial packings of the stability scan: name -> description (see :func:`packing`).
PACKINGS: dict[str, str] = {
    "uniform": "default_rng(seed).uniform(0, 1, L): granlog's default start (the paper's)",
    "loose": "default_rng(seed).uniform(0, 0.5, L)",
    "dense": "default_rng(seed).uniform(0.5, 1, L)",
    "close": "default_rng(seed).uniform(0.9, 1, L)",
    "worst": "the two one-step worst cases of the bound at the bottom (sites 1-2: "
    "1 - eps, alpha* eps; site 5: 1e-4 over an empty site), uniform(0, 1) above",
}


def worst_alpha(gamma: float, law: str = "exponential") -> float:
    """alpha* = argmax_k k m(k): the ratio at which the inflow into a site is largest.

    Parameters
    ----------
    gamma : float
        Tapping parameter.
    law : {"exponential", "fermi"}
        Mobility law.

    Returns
    -------
    float
        alpha*; for the exponential law exactly gamma (and M = alpha* m(alpha*) =
        gamma / e), for the Fermi law by bounded minimisation (to 1e-12).
    """
    if law == "exponential":
        return float(gamma)
    with np.errstate(all="ignore"):
        res = minimize_scalar(
            lambda k: -k * float(mobility(k, gamma, law)),
            bounds=(0.0, 1.0 + 60.0 * gamma), method="bounded", options={"xatol": 1e-12},
        )
    return float(res.x)


def sharp_bound(gamma: float, law: str = "exponential") -> float:
    """The exact one-step bound of the map: ``min(1 / m(0), 1 / M(gamma))``.

    No larger D is safe for every state (see the module notes). For the exponential law
    m(0) = 1 and M = gamma / e, so the bound is ``min(1, e / gamma)``; for the Fermi law
    m(0) = 1 / (1 + exp(-1/gamma)) < 1 and M comes from :func:`worst_alpha`.

    Parameters
    ----------
    gamma : float
        Tapping parameter.
    law : {"exponential", "fermi"}
        Mobility law.

    Returns
    -------
    float
    """
    if law == "exponential":
        return min(1.0, math.e / gamma)
    m0 = float(mobility(0.0, gamma, law))
    a = worst_alpha(gamma, law)
    M = a * float(mobility(a, gamma, law))
    return min(1.0 / m0, 1.0 / M)


def packing(name: str, seed: int, L: int, gamma: float = 1.0,
            law: str = "exponential") -> np.ndarray:
    """Initial profile of packing ``name`` (:data:`PACKINGS`) for one seed.

    Parameters
    ----------
    name : str
        A key of :data:`PACKINGS`.
    seed : int
        Seed of ``numpy.random.default_rng``.
    L : int
        Sites.
    gamma : float
        Tapping parameter (the ``"worst"`` packing depends on it).
    law : {"exponential", "fermi"}
        Mobility law (likewise).

    Returns
    -------
    numpy.ndarray
        Shape (L,), float64.
    """
    rng = np.random.default_rng(seed)
    if name == "uniform":
        return rng.uniform(0.0, 1.0, L)
    if name == "loose":
        return rng.uniform(0.0, 0.5, L)
    if name == "dense":
        return rng.uniform(0.5, 1.0, L)
    if name == "close":
        return rng.uniform(0.9, 1.0, L)
    if name == "worst":
        rho = rng.uniform(0.0, 1.0, L)
        a = worst_alpha(gamma, law)
        eps = min(0.05, 0.5 / a)
        motif = [1.0 - eps, a * eps, 0.0, 0.0, 1e-4, 0.0]
        k = min(L, len(motif))
        rho[:k] = motif[:k]
        return rho
    raise ValueError(f"packing = {name!r} is not one of {', '.join(PACKINGS)}")
