"""Twins of granlog's map kernel: the map Eq. (10) written again, plainly.

* :func:`twin_fluxes`, :func:`twin_step`: plain NumPy, in the float dtype of the input
  (float64, ``numpy.longdouble``), for checks of single steps and for the extended
  precision reference of the rounding study;
* :func:`twin_stepper`: the same step in place with preallocated buffers, for long
  extended-precision runs;
* :func:`twin_advance`: a scalar numba loop in float64, optionally with a per-site
  compensated (TwoSum) update.

They use the operations of :mod:`granlog.kernels.map` in the same order:
``s = 1 - rho(z-1)``, ``q = rho(z) / s``, ``F = rho(z) exp(-q / gamma)`` (Fermi:
``x = (q - 1) / gamma``, ``e = exp(-|x|)``, ``F = rho(z) (e / (1 + e))`` for x > 0 and
``rho(z) / (1 + e)`` otherwise), F = 0 where ``rho(z) <= 0`` or ``s <= 0`` and at the
two walls, then ``rho + D (F(z+1) - F(z))``. The one difference is ``exp``: the
kernel's own (:func:`granlog.kernels.fastmath.exp_nonpositive`, within 1 ulp of libm)
against NumPy's or libm's here, so a float64 twin agrees with the kernel to a few ulps
per step, not bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba as nb
import numpy as np

__all__ = ["twin_fluxes", "twin_step", "twin_stepper", "twin_advance"]


def twin_fluxes(rho: np.ndarray, gamma: float, law: str = "exponential") -> np.ndarray:
    """Face fluxes F[..., 0..L] of Eq. (10) in the dtype of ``rho``.

    Parameters
    ----------
    rho : numpy.ndarray, shape (..., L)
        Densities of sites 1..L (float64 or longdouble).
    gamma : float
        Tapping parameter.
    law : {"exponential", "fermi"}
        Mobility law.

    Returns
    -------
    numpy.ndarray, shape (..., L + 1)
        ``F[..., k]`` is the flux through the bottom face of site k + 1; the two wall
        faces are 0.
    """
    rho = np.asarray(rho)
    dt = rho.dtype.type
    one = dt(1)
    inv_gamma = one / dt(gamma)
    r = rho[..., 1:]
    s = one - rho[..., :-1]
    ok = (r > 0) & (s > 0)
    with np.errstate(all="ignore"):
        q = r / np.where(ok, s, one)
        if law == "exponential":
            f = r * np.exp(-q * inv_gamma)
        else:
            x = (q - one) * inv_gamma
            e = np.exp(-np.abs(x))
            f = np.where(x > 0, r * (e / (one + e)), r / (one + e))
    f = np.where(ok, f, dt(0))
    zero = np.zeros(rho.shape[:-1] + (1,), rho.dtype)
    return np.concatenate([zero, f, zero], axis=-1)


def twin_step(rho: np.ndarray, D: float, gamma: float, law: str = "exponential") -> np.ndarray:
    """One step of Eq. (10) in plain NumPy, in the dtype of ``rho``.

    Parameters
    ----------
    rho : numpy.ndarray, shape (..., L)
        Densities (not modified).
    D, gamma : float
        Rate constant and tapping parameter.
    law : {"exponential", "fermi"}
        Mobility law.

    Returns
    -------
    numpy.ndarray
        The densities one step later (a new array).
    """
    rho = np.asarray(rho)
    F = twin_fluxes(rho, gamma, law)
    return rho + rho.dtype.type(D) * (F[..., 1:] - F[..., :-1])


def twin_stepper(shape: tuple[int, int], dtype: type | np.dtype, D: float, gamma: float,
                 law: str) -> Callable[[np.ndarray], None]:
    """An in-place step of Eq. (10) with preallocated buffers, for long runs.

    Parameters
    ----------
    shape : (int, int)
        (seeds, L) of the arrays it will step.
    dtype : numpy dtype
        Their float dtype (e.g. ``numpy.longdouble``).
    D, gamma : float
        Rate constant and tapping parameter.
    law : {"exponential", "fermi"}
        Mobility law.

    Returns
    -------
    callable
        ``step(rho)`` advances ``rho`` (of ``shape`` and ``dtype``) by one step in place.
    """
    dt = np.dtype(dtype).type
    one, Dd = dt(1), dt(D)
    inv_gamma = one / dt(gamma)
    n, L = shape
    F = np.zeros((n, L + 1), dtype)
    s = np.empty((n, L - 1), dtype)
    q = np.empty((n, L - 1), dtype)
    Fi = F[:, 1:L]

    def step(rho: np.ndarray) -> None:
        r = rho[:, 1:]
        np.subtract(one, rho[:, :-1], out=s)
        ok = (r > 0) & (s > 0)
        with np.errstate(all="ignore"):
            np.divide(r, s, out=q)
            if law == "exponential":
                np.multiply(q, -inv_gamma, out=q)
                np.exp(q, out=q)
                np.multiply(r, q, out=Fi)
            else:
                x = (q - one) * inv_gamma
                e = np.exp(-np.abs(x))
                Fi[...] = np.where(x > 0, r * (e / (one + e)), r / (one + e))
        Fi[~ok] = 0
        rho += Dd * (F[:, 1:] - F[:, :-1])

    return step


@nb.njit(cache=True, nogil=True)
def twin_advance(hi: np.ndarray, lo: np.ndarray, nsteps: int, D: float, gamma: float,
                 law: int, compensated: bool) -> None:
    """Advance ``hi`` (n, L) by ``nsteps`` steps in place: a float64 twin of the kernel.

    Parameters
    ----------
    hi : numpy.ndarray, shape (n, L), float64
        The state (modified in place); the fluxes are computed from it.
    lo : numpy.ndarray, shape (n, L), float64
        The per-site error terms of the compensated update (modified in place; the state
        is ``hi + lo``); unused without ``compensated``.
    nsteps : int
        Steps.
    D, gamma : float
        Rate constant and tapping parameter.
    law : int
        Law code of :data:`granlog.kernels.common.LAW_CODES` (0: exponential).
    compensated : bool
        Add each update with TwoSum, keeping its rounding error in ``lo``.
    """
    n, L = hi.shape
    inv_gamma = 1.0 / gamma
    F = np.empty(L + 1)
    for j in range(n):
        r_ = hi[j]
        c_ = lo[j]
        for _ in range(nsteps):
            F[0] = 0.0
            F[L] = 0.0
            for i in range(1, L):
                r = r_[i]
                s = 1.0 - r_[i - 1]
                if r > 0.0 and s > 0.0:
                    if law == 0:
                        F[i] = r * math.exp(-(r / s) * inv_gamma)
                    else:
                        x = (r / s - 1.0) * inv_gamma
                        if x > 0.0:
                            e = math.exp(-x)
                            F[i] = r * (e / (1.0 + e))
                        else:
                            F[i] = r / (1.0 + math.exp(x))
                else:
                    F[i] = 0.0
            if compensated:
                for i in range(L):
                    y = D * (F[i + 1] - F[i]) + c_[i]
                    t = r_[i] + y
                    bp = t - r_[i]
                    c_[i] = (r_[i] - (t - bp)) + (y - bp)
                    r_[i] = t
            else:
                for i in range(L):
                    r_[i] = r_[i] + D * (F[i + 1] - F[i])
