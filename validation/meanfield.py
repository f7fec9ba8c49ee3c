"""The suite's own mean-field Eq. (23) and asymptotic Eqs. (28)/(30), independent of granlog.

Mean field (Section IV): a uniform block of density a(t) and height b = B / a obeys

.. math:: B \\dot a = k D a^2 m\\!\\left(\\frac{a}{1 - a}\\right),

with k = 1 from the paper's interface argument (Eq. (23)) and k = 2 from a dH/dt
balance of the block. With alpha = a / (1 - a) this is
d alpha / dt = (k D / B) alpha^2 m(alpha), whose solution is written here through
its integral: t(alpha) = B / (k D) [P(alpha) - P(alpha_0)], with P an antiderivative
of 1 / (alpha^2 m(alpha)):

- exponential: P(alpha) = Ei(alpha / gamma) / gamma - exp(alpha / gamma) / alpha,
- Fermi: P(alpha) = -1 / alpha + exp(-1 / gamma) P_exp(alpha).

The density is obtained by bracketing and ``scipy.optimize.brentq``. (The tests check
this against a direct ``solve_ivp`` integration of the ODE.)

Asymptotics (exponential law, k = 1 in the paper): with c = k D e^{1/gamma} / B
(Eq. (24)) and d = gamma (1 - rho_0)^2 e^{1/(gamma (1 - rho_0))},
Eq. (28): gamma (1 - rho)^2 e^{1/(gamma (1 - rho))} = c t + d, inverted exactly here
with the Lambert W function, and Eq. (30): rho = 1 - 1 / (gamma ln(c t + d)), which is
Eq. (1) with rho_inf = 1, delta rho_inf = 1 / (gamma ln d), G = 1 / ln d, tau = d / c.

Observables: the block has ``density`` = a in the continuum normalisation
(H = B^2 / (2 a)); a lattice measures H + B / 2 for it (sites of unit height), i.e.
rho_lattice = B a / (B + a). :func:`block_density_lattice` and its inverse do that
conversion so that the mean field can be laid over the lattice's ``density``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq
from scipy.special import expi, lambertw

__all__ = [
    "antiderivative",
    "meanfield_density",
    "eq28_density",
    "eq30_density",
    "eq30_knight",
    "block_density_lattice",
    "bulk_from_lattice",
]


def antiderivative(alpha, gamma, law="exponential"):
    """P(alpha) with dP/dalpha = 1 / (alpha^2 m(alpha)) (the integral of Eq. (27))."""
    alpha = float(alpha)
    x = alpha / gamma
    p_exp = expi(x) / gamma - np.exp(x) / alpha
    if law == "exponential":
        return p_exp
    if law == "fermi":
        return -1.0 / alpha + np.exp(-1.0 / gamma) * p_exp
    raise ValueError(f"mobility law {law!r} is not 'exponential' or 'fermi'")


def meanfield_density(t, a0, *, B, gamma=1.0, D=1.0, k=1.0, law="exponential"):
    """Bulk density a(t) of the mean-field block, Eq. (23) with prefactor k.

    Parameters
    ----------
    t : array_like
        Times since the start (>= 0).
    a0 : float
        Bulk density at t = 0, in (0, 1).
    B : float
        Mass of the column.
    gamma, D, k : float
        Model parameters and the mean-field prefactor.
    law : {"exponential", "fermi"}
        Mobility law.

    Returns
    -------
    ndarray
        a(t), continuum normalisation.
    """
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    alpha0 = a0 / (1.0 - a0)
    p0 = antiderivative(alpha0, gamma, law)
    scale = B / (k * D)
    out = np.empty_like(t)
    hi = alpha0
    for i, ti in enumerate(t):
        if ti <= 0:
            out[i] = a0
            continue
        target = ti / scale

        def f(al, target=target):
            return antiderivative(al, gamma, law) - p0 - target

        lo = alpha0
        while f(hi) < 0:
            lo, hi = hi, 2.0 * hi
        al = brentq(f, lo, hi, xtol=1e-300, rtol=1e-15, maxiter=500)
        out[i] = al / (1.0 + al)
    return out


def _c_d(rho0, B, gamma, D, k):
    c = k * D * np.exp(1.0 / gamma) / B
    eps0 = 1.0 - rho0
    d = gamma * eps0 * eps0 * np.exp(1.0 / (gamma * eps0))
    return c, d


def eq28_density(t, rho0, *, B, gamma=1.0, D=1.0, k=1.0):
    """Eq. (28) solved exactly for rho: gamma (1-rho)^2 e^{1/(gamma(1-rho))} = c t + d.

    With y = 1 / (gamma (1 - rho)): e^y / y^2 = gamma (c t + d), i.e.
    y = -2 W_{-1}(-1 / (2 sqrt(gamma (c t + d)))) (the branch with y > 2).
    """
    t = np.asarray(t, dtype=np.float64)
    c, d = _c_d(rho0, B, gamma, D, k)
    K = gamma * (c * t + d)
    arg = -0.5 / np.sqrt(K)
    y = np.where(arg >= -1.0 / np.e, -2.0 * np.real(lambertw(np.maximum(arg, -1 / np.e), -1)),
                 np.nan)
    return 1.0 - 1.0 / (gamma * y)


def eq30_density(t, rho0, *, B, gamma=1.0, D=1.0, k=1.0):
    """Eq. (30): rho(t) = 1 - (1/(gamma ln d)) / (1 + ln(1 + c t / d) / ln d)."""
    t = np.asarray(t, dtype=np.float64)
    c, d = _c_d(rho0, B, gamma, D, k)
    lnd = np.log(d)
    return 1.0 - (1.0 / (gamma * lnd)) / (1.0 + np.log1p(c * t / d) / lnd)


def eq30_knight(rho0, *, B, gamma=1.0, D=1.0, k=1.0):
    """Knight parameters of Eq. (30): rho_inf, delta_rho_inf, G, tau (Eq. (1))."""
    c, d = _c_d(rho0, B, gamma, D, k)
    lnd = np.log(d)
    return {"rho_inf": 1.0, "delta_rho_inf": 1.0 / (gamma * lnd), "G": 1.0 / lnd,
            "tau": d / c}


def block_density_lattice(a, B):
    """Lattice ``density`` B^2 / (2 (H + B/2)) of a block of bulk density a: B a / (B + a)."""
    a = np.asarray(a, dtype=np.float64)
    return B * a / (B + a)


def bulk_from_lattice(rho_lattice, B):
    """Inverse of :func:`block_density_lattice`: a = B rho / (B - rho)."""
    r = np.asarray(rho_lattice, dtype=np.float64)
    return B * r / (B - r)
