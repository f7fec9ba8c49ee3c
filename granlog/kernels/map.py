"""Numba kernels of the exact lattice map, Eq. (10).

    rho(z, t+1) = rho(z, t) + D (F(z+1, t) - F(z, t)),   F(z) = rho(z) m(rho(z) / (1 - rho(z-1)))

with walls rho(0) = 1 and rho(L+1) = 0 (so F(1) = F(L+1) = 0) and the guard
F = 0 where 1 - rho(z-1) <= 0 or rho(z) <= 0. Arrays are 0-based: ``rho[i]`` is
site z = i + 1 and ``F[i]`` the flux through the bottom face of site i + 1.

The kernels work on a batch of seeds ``rho[n, L]`` in place, seeds spread over
threads with ``prange``; each seed is independent, so results do not depend on
the number of threads. The Python driver (:mod:`granlog.solvers.map`) calls
:func:`advance` once per output interval, never per step.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = [
    "EXPONENTIAL",
    "FERMI",
    "LAW_CODES",
    "advance",
    "find_gap_origin",
    "reduce_observables",
    "step_once",
]

EXPONENTIAL = 0
FERMI = 1
LAW_CODES = {"exponential": EXPONENTIAL, "fermi": FERMI}

#: A density further than this outside [0, 1] counts as unstable.
RANGE_TOL = 1e-9

_jit = nb.njit(cache=True, nogil=True, error_model="numpy")
_pjit = nb.njit(cache=True, nogil=True, parallel=True, error_model="numpy")


@_jit
def _fluxes(rho, F, inv_gamma, law):
    """Face fluxes F[0..L] of one profile (F[0] = F[L] = 0, the walls)."""
    L = rho.shape[0]
    F[0] = 0.0
    F[L] = 0.0
    if law == EXPONENTIAL:
        for i in range(1, L):
            r = rho[i]
            s = 1.0 - rho[i - 1]
            if r > 0.0 and s > 0.0:
                F[i] = r * math.exp(-(r / s) * inv_gamma)
            else:
                F[i] = 0.0
    else:
        for i in range(1, L):
            r = rho[i]
            s = 1.0 - rho[i - 1]
            if r > 0.0 and s > 0.0:
                x = (r / s - 1.0) * inv_gamma
                if x > 0.0:
                    e = math.exp(-x)
                    F[i] = r * (e / (1.0 + e))
                else:
                    F[i] = r / (1.0 + math.exp(x))
            else:
                F[i] = 0.0


@_jit
def step_once(rho, F, D, inv_gamma, law):
    """One step of Eq. (10) on one profile, in place."""
    _fluxes(rho, F, inv_gamma, law)
    for i in range(rho.shape[0]):
        rho[i] = rho[i] + D * (F[i + 1] - F[i])


@_jit
def _first_bad_site(rho):
    for i in range(rho.shape[0]):
        r = rho[i]
        if not (r >= -RANGE_TOL and r <= 1.0 + RANGE_TOL):
            return i
    return -1


@_jit
def _advance_one(rho, F, nsteps, D, inv_gamma, law, check_range):
    """Advance one profile by ``nsteps``; return (status, step, site) of a failure."""
    for k in range(nsteps):
        step_once(rho, F, D, inv_gamma, law)
        if check_range:
            bad = _first_bad_site(rho)
            if bad >= 0:
                return 1, k + 1, bad
    return 0, 0, -1


@_pjit
def advance(rho, nsteps, D, gamma, law, check_range, status, bad_step, bad_site):
    """Advance every seed of ``rho[n, L]`` by ``nsteps`` steps of Eq. (10), in place.

    Seeds whose ``status`` is already non-zero are skipped. With ``check_range`` every
    step is checked for densities outside [0, 1] or non-finite; the first failure of a
    seed sets ``status = 1``, ``bad_step`` (steps into this call) and ``bad_site`` (0-based)
    and stops that seed.
    """
    n, L = rho.shape
    inv_gamma = 1.0 / gamma
    for j in nb.prange(n):
        if status[j] != 0:
            continue
        F = np.empty(L + 1)
        st, k, site = _advance_one(rho[j], F, nsteps, D, inv_gamma, law, check_range)
        if st != 0:
            status[j] = st
            bad_step[j] = k
            bad_site[j] = site


@_jit
def _interface_gap(rho, threshold):
    L = rho.shape[0]
    b = 0
    for i in range(L - 1, -1, -1):
        if rho[i] > threshold:
            b = i + 1
            break
    if b == 0:
        return 0, 0.0
    above = rho[b] if b < L else 0.0
    return b, rho[b - 1] - above


@_pjit
def find_gap_origin(rho, D, gamma, law, gap_threshold, threshold, max_steps, check_range,
                    t_origin, status, bad_step, bad_site):
    """Step each seed until its interface gap first rises to ``gap_threshold`` from below.

    The gap is rho(b) - rho(b+1) at the interface b (top-most site above ``threshold``).
    The origin is the first step t >= 1 with gap(t - 1) < gap_threshold <= gap(t); the
    state is left at that step and ``t_origin`` set. A seed that does not reach it within
    ``max_steps`` gets ``status = 2``.
    """
    n, L = rho.shape
    inv_gamma = 1.0 / gamma
    for j in nb.prange(n):
        r = rho[j]
        F = np.empty(L + 1)
        prev = _interface_gap(r, threshold)[1]
        t = 0
        found = False
        while t < max_steps:
            step_once(r, F, D, inv_gamma, law)
            t += 1
            if check_range:
                bad = _first_bad_site(r)
                if bad >= 0:
                    status[j] = 1
                    bad_step[j] = t
                    bad_site[j] = bad
                    break
            g = _interface_gap(r, threshold)[1]
            if prev < gap_threshold <= g:
                found = True
                break
            prev = g
        t_origin[j] = t
        if not found and status[j] == 0:
            status[j] = 2


@_pjit
def reduce_observables(rho, threshold, H, interface, gap, bad_site):
    """H = sum z rho(z), interface b and gap of every seed; first invalid site per seed.

    ``bad_site[j]`` is the first 0-based site outside [0, 1] (beyond RANGE_TOL) or
    non-finite, or -1.
    """
    n, L = rho.shape
    for j in nb.prange(n):
        r = rho[j]
        h = 0.0
        for i in range(L):
            h += (i + 1) * r[i]
        H[j] = h
        b, g = _interface_gap(r, threshold)
        interface[j] = b
        gap[j] = g
        bad_site[j] = _first_bad_site(r)
