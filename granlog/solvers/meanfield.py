"""The mean-field equation Eq. (23) for the bulk density a(t) (``solver = "meanfield"``).

Section IV of the paper postulates a uniform block rho(z, t) = a(t) Theta(b(t) - z)
(Eqs. (14), (21)) holding the mass B = a b (Eq. (22)); the interface condition
Eq. (20) then gives Eq. (23),

.. math:: B \\dot a = k D a^2 m\\!\\left(\\frac{a}{1-a}\\right),

with the mobility m of the scene (Eq. (5): m(alpha) = exp(-alpha / gamma); or the
Fermi law of the Discussion) and the prefactor k = ``scene.meanfield_prefactor``
(the paper's interface argument gives k = 1, a balance of dH/dt for the block gives
k = 2; the validation suite decides).

This module holds the mathematics; the solver (``solver = "meanfield"``) is
:class:`granlog.solvers.closed_form.MeanFieldSolver`.

Exact solution. With u = a / (1 - a) (so that a = u / (1 + u), da = du / (1 + u)^2),
Eq. (23) separates into dt = B / (k D) du / (u^2 m(u)), hence

.. math:: t(a) = \\frac{B}{k D} \\left[\\Phi(u) - \\Phi(u_0)\\right]

with an antiderivative Phi of 1 / (u^2 m(u)) (the integral Eq. (27) before its
asymptotic expansion):

- exponential: Phi(u) = Ei(u / gamma) / gamma - exp(u / gamma) / u,
- Fermi (1/m = 1 + exp((u - 1) / gamma)): Phi(u) = -1/u + exp(-1/gamma) Phi_exp(u),

where Ei is the exponential integral (:func:`scipy.special.expi`). Phi is increasing
for u > 0, and a(t) is obtained by bisection of Phi(u) = Phi(u_0) + k D t / B to
machine precision.

Mapping onto the lattice observables (the block of density a and height b = B / a):
``density`` = a (since H = a b^2 / 2 = B^2 / (2 a) in the continuum, the paper's
normalisation B^2 / (2 H) of Eq. (12) gives exactly a), ``H`` = B^2 / (2 a),
``interface`` = ceil(B / a) (the top-most lattice site the block reaches), ``gap`` = a
(the jump from the block to the empty sites above). There is no profile:
``rho_last`` is None and ``profiles = true`` is rejected by the scene.

Initial value: a(0) = B / b(0), the mean density of the occupied part of the initial
profile, with b(0) its interface (top-most site with rho > ``interface_threshold``).
With origin = "gap" the clock starts when the mean-field gap a(t) reaches
``gap_threshold`` (t_origin = t(a = gap_threshold), exact).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from scipy.special import expi

from ..errors import SceneError, SolverFailure
from ..observables import interface

if TYPE_CHECKING:
    from .base import Problem

__all__ = [
    "meanfield_density",
    "piecewise_density",
    "meanfield_time",
    "phi",
    "initial_bulk_density",
    "block_observables",
    "gap_origin_shift",
]


def phi(u: npt.ArrayLike, gamma: float, law: str = "exponential") -> npt.NDArray[np.float64]:
    """Antiderivative Phi(u) of 1 / (u^2 m(u)) used by Eq. (23) / Eq. (27).

    Parameters
    ----------
    u : array_like
        u = a / (1 - a) > 0.
    gamma : float
        Tapping parameter.
    law : {"exponential", "fermi"}
        Mobility law.
    """
    u = np.asarray(u, dtype=np.float64)
    x = u / gamma
    with np.errstate(over="ignore"):
        p_exp = expi(x) / gamma - np.exp(x) / u
    if law == "exponential":
        return p_exp
    if law == "fermi":
        return -1.0 / u + math.exp(-1.0 / gamma) * p_exp
    raise SceneError(f"mobility = {law!r} is not 'exponential' or 'fermi'")


def meanfield_time(a: npt.ArrayLike, a0: float, B: float, D: float, gamma: float,
                   law: str = "exponential", k: float = 1.0) -> npt.NDArray[np.float64]:
    """Time at which the solution of Eq. (23) from a(0) = a0 reaches ``a`` (closed form).

    ``t = B / (k D) [Phi(a / (1 - a)) - Phi(a0 / (1 - a0))]``, see :func:`phi`.
    """
    a = np.asarray(a, dtype=np.float64)
    u = a / (1.0 - a)
    u0 = a0 / (1.0 - a0)
    return B / (k * D) * (phi(u, gamma, law) - phi(u0, gamma, law))


def meanfield_density(t: npt.ArrayLike, a0: float, B: float, D: float, gamma: float,
                      law: str = "exponential", k: float = 1.0) -> npt.NDArray[np.float64]:
    """Bulk density a(t) solving Eq. (23), B da/dt = k D a^2 m(a / (1 - a)), a(0) = a0.

    Parameters
    ----------
    t : array_like
        Times >= 0 since a(0) = a0.
    a0 : float
        Initial bulk density, 0 < a0 <= 1 (a0 = 1 is the packed, stationary block).
    B : float
        Mass of the block (> 0).
    D, gamma : float
        Model parameters.
    law : {"exponential", "fermi"}
        Mobility law.
    k : float
        Prefactor of Eq. (23) (the paper has k = 1).

    Returns
    -------
    ndarray
        a(t), from inverting the closed-form t(a) of :func:`meanfield_time` by bisection
        in u = a / (1 - a) to a relative width of 4 ulp.
    """
    t = np.asarray(t, dtype=np.float64)
    if not 0.0 < a0 <= 1.0:
        raise SceneError(f"a0 = {a0!r} is out of range: allowed (0, 1]")
    if np.any(t < 0) or not np.all(np.isfinite(t)):
        raise SceneError("meanfield times must be finite and >= 0")
    if a0 == 1.0:
        return np.ones_like(t)
    scalar = t.ndim == 0
    t = np.atleast_1d(t)
    u0 = a0 / (1.0 - a0)
    target = phi(u0, gamma, law) + (k * D / B) * t
    lo = np.full(t.shape, u0)
    hi = np.full(t.shape, u0 + 1.0)
    grow = phi(hi, gamma, law) < target
    for _ in range(2000):
        if not grow.any():
            break
        hi = np.where(grow, u0 + 2.0 * (hi - u0), hi)
        grow = phi(hi, gamma, law) < target
    if grow.any():
        raise SolverFailure(f"meanfield: could not bracket a(t) for t = {t[grow][0]!r}")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        below = phi(mid, gamma, law) < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
        if np.all(hi - lo <= 4 * np.finfo(np.float64).eps * hi):
            break
    u = 0.5 * (lo + hi)
    a = np.where(t == 0.0, a0, u / (1.0 + u))
    return a[0] if scalar else a


def piecewise_density(t: npt.ArrayLike, a0: float, B: float, breaks: npt.ArrayLike,
                      gammas: npt.ArrayLike, Ds: npt.ArrayLike, law: str = "exponential",
                      k: float = 1.0) -> npt.NDArray[np.float64]:
    """a(t) of Eq. (23) from a(0) = a0 with gamma and D piecewise constant in time.

    The closed form (:func:`meanfield_density`) is restarted at each breakpoint from the
    density reached there, with the values of the next segment: a(t) is continuous and
    solves Eq. (23) with the values in force on each segment, exactly.

    Parameters
    ----------
    t : array_like
        Times >= 0 since a(0) = a0.
    a0, B : float
        Start density and mass, as in :func:`meanfield_density`.
    breaks : array_like, shape (K,)
        Breakpoints on the same clock as ``t`` (strictly increasing; they may be <= 0:
        those in force from before the start).
    gammas, Ds : array_like, shape (K + 1,)
        The values on each segment (segment k: from ``breaks[k - 1]`` to ``breaks[k]``).
    law, k
        Mobility law and prefactor of Eq. (23).

    Returns
    -------
    ndarray
        a(t), same shape as ``t``.
    """
    t = np.asarray(t, dtype=np.float64)
    bt = np.asarray(breaks, dtype=np.float64)
    gs = np.asarray(gammas, dtype=np.float64)
    ds = np.asarray(Ds, dtype=np.float64)
    flat = np.atleast_1d(t).ravel()
    out = np.empty(flat.shape)
    seg = int(np.searchsorted(bt, 0.0, side="right"))
    t_s, a_s = 0.0, float(a0)
    todo = np.ones(flat.shape, dtype=bool)
    while True:
        end = float(bt[seg]) if seg < bt.size else math.inf
        here = todo & (flat < end)
        if here.any():
            out[here] = meanfield_density(flat[here] - t_s, a_s, B, float(ds[seg]),
                                          float(gs[seg]), law, k)
            todo &= ~here
        if not todo.any() or not math.isfinite(end):
            break
        a_s = float(meanfield_density(end - t_s, a_s, B, float(ds[seg]), float(gs[seg]),
                                      law, k))
        t_s = end
        seg += 1
    return out.reshape(t.shape) if t.ndim else out[0]


def initial_bulk_density(rho0: npt.ArrayLike, threshold: float) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """a(0) = B / b(0) per profile: mean density of the occupied sites 1..b(0).

    Parameters
    ----------
    rho0 : ndarray, shape (n, L)
    threshold : float
        Interface threshold (``scene.interface_threshold``).

    Returns
    -------
    a0, B, b0 : ndarrays, shape (n,)
    """
    rho0 = np.asarray(rho0, dtype=np.float64)
    B = rho0.sum(axis=-1)
    b0 = interface(rho0, threshold)
    if np.any(b0 == 0) or np.any(B <= 0):
        j = int(np.flatnonzero((b0 == 0) | (B <= 0))[0])
        raise SceneError(
            f"initial profile {j} is empty (mass B = {B[j]!r}): the mean-field block needs "
            "B > 0"
        )
    a0 = np.minimum(B / b0, 1.0)
    return a0, B, b0


def block_observables(a: npt.ArrayLike, B: npt.ArrayLike) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.int64],
        npt.NDArray[np.float64]]:
    """Lattice observables of the uniform block of density ``a`` and mass ``B``.

    Returns ``density = a``, ``H = B^2 / (2 a)``, ``interface = ceil(B / a)`` (int64,
    0 where a is not finite) and ``gap = a``; see the module docstring.
    """
    a = np.asarray(a, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    ok = np.isfinite(a) & (a > 0)
    safe = np.where(ok, a, 1.0)
    H = np.where(ok, B**2 / (2.0 * safe), np.nan)
    ratio = B / safe
    # guard against B / a = 17.000000000000004 for an exact block of 17 sites
    b = np.ceil(ratio - 1e-9 * np.maximum(ratio, 1.0))
    b = np.where(ok, b, 0).astype(np.int64)
    return np.where(ok, a, np.nan), H, b, np.where(ok, a, np.nan)


def gap_origin_shift(problem: Problem, name: str, seed: int, a0: float, B: float, base: float,
                     k: float) -> float:

    """Time for the mean-field gap a(t) to rise from ``a0`` to ``problem.gap_threshold``.

    Under a schedule, a(t) is followed segment by segment (:func:`piecewise_density`)
    from the absolute time ``base`` of ``a0``.

    Raises SolverFailure when a0 is already at or above the threshold (a(t) only
    increases, so it never rises through it) or when the time exceeds ``origin_max``.
    """
    thr = problem.gap_threshold
    if a0 >= thr:
        raise SolverFailure(
            f"{name}, seed {seed}: the bulk density a(0) = {a0:.6g} is already >= "
            f"gap_threshold = {thr}; the mean-field gap a(t) only increases, so it never "
            "rises through the threshold",
            seed=seed, time=float(base),
        )
    law = problem.mobility
    bt, gs, ds = problem.segments()
    if bt.size == 0:
        shift = float(meanfield_time(thr, a0, B, problem.D, problem.gamma, law, k))
    else:  # walk the segments from the start until a(t) reaches the threshold
        rel = bt - float(base)
        seg = int(np.searchsorted(rel, 0.0, side="right"))
        t_s, a_s = 0.0, float(a0)
        while True:
            cross = t_s + float(meanfield_time(thr, a_s, B, float(ds[seg]), float(gs[seg]),
                                               law, k))
            end = float(rel[seg]) if seg < rel.size else math.inf
            if cross <= end or t_s > problem.origin_max:
                shift = cross
                break
            a_s = float(meanfield_density(end - t_s, a_s, B, float(ds[seg]), float(gs[seg]),
                                          law, k))
            t_s = end
            seg += 1
    if shift > problem.origin_max:
        raise SolverFailure(
            f"{name}, seed {seed}: a(t) reaches gap_threshold = {thr} at t = {shift:.6g}, "
            f"beyond origin_max = {problem.origin_max:g}",
            seed=seed, time=float(base),
        )
    return shift
