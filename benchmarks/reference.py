"""Plain implementations of the map Eq. (10), the peers granlog's kernel is measured against.

    rho(z, t+1) = rho(z, t) + D (F(z+1, t) - F(z, t)),
    F(z) = rho(z) m(alpha),  alpha = rho(z) / (1 - rho(z-1)),
    m = exp(-alpha / gamma) (exponential) or 1 / (1 + exp((alpha - 1) / gamma)) (Fermi),

walls rho(0) = 1, rho(L+1) = 0, and F = 0 where 1 - rho(z-1) <= 0 or rho(z) <= 0.
None of these imports granlog: they are written from the paper, as a researcher would.

* :func:`numpy_run` -- plain NumPy, one seed: the formula above as array expressions,
  new arrays every step (the way one writes it first).
* :func:`numpy_batched_run` -- NumPy over a batch of seeds ``rho[n, L]`` with
  preallocated buffers and ``out=`` arguments (the best one can do in NumPy).
* :func:`scalar_libm_run` -- a scalar numba loop with libm ``math.exp`` and branches
  (what a first numba port looks like; libm exp keeps it from vectorising).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["numpy_flux", "numpy_run", "numpy_batched_run", "scalar_libm_run"]


def numpy_flux(rho, gamma, law="exponential"):
    """Face fluxes F[..., 0..L] of Eq. (10) (F[..., 0] and F[..., L] are the walls, 0)."""
    below = np.concatenate([np.ones(rho.shape[:-1] + (1,)), rho[..., :-1]], axis=-1)
    void = 1.0 - below
    ok = (void > 0.0) & (rho > 0.0)
    with np.errstate(all="ignore"):
        alpha = rho / void
        if law == "exponential":
            m = np.exp(-alpha / gamma)
        else:
            m = 1.0 / (1.0 + np.exp((alpha - 1.0) / gamma))
        f = np.where(ok, rho * m, 0.0)
    zero = np.zeros(rho.shape[:-1] + (1,))
    return np.concatenate([f, zero], axis=-1)


def numpy_run(rho, nsteps, D, gamma, law="exponential"):
    """``nsteps`` steps of Eq. (10) on one profile ``rho[L]`` (or a batch): a new array."""
    rho = np.array(rho, dtype=np.float64)
    for _ in range(nsteps):
        F = numpy_flux(rho, gamma, law)
        rho = rho + D * (F[..., 1:] - F[..., :-1])
    return rho


def numpy_batched_run(rho, nsteps, D, gamma, law="exponential"):
    """``nsteps`` steps of Eq. (10) on ``rho[n, L]`` in place, preallocated, ``out=`` ops.

    Same formula and the same order of operations as :func:`numpy_flux`.
    """
    n, L = rho.shape
    F = np.zeros((n, L + 1))
    void = np.empty((n, L))
    a = np.empty((n, L))
    ok = np.empty((n, L), dtype=bool)
    tmp = np.empty((n, L), dtype=bool)
    void[:, 0] = 0.0                     # 1 - rho(0) = 0: the bottom wall
    with np.errstate(all="ignore"):
        for _ in range(nsteps):
            np.subtract(1.0, rho[:, :-1], out=void[:, 1:])
            np.greater(void, 0.0, out=ok)
            np.greater(rho, 0.0, out=tmp)
            ok &= tmp
            np.divide(rho, void, out=a)                  # alpha
            if law == "exponential":
                np.divide(a, -gamma, out=a)              # -alpha / gamma
                np.exp(a, out=a)
            else:
                np.subtract(a, 1.0, out=a)
                np.divide(a, gamma, out=a)
                np.exp(a, out=a)
                np.add(a, 1.0, out=a)
                np.divide(1.0, a, out=a)
            np.multiply(rho, a, out=a)
            np.copyto(F[:, :L], 0.0)
            np.copyto(F[:, :L], a, where=ok)
            np.subtract(F[:, 1:], F[:, :L], out=a)
            a *= D
            rho += a
    return rho


@nb.njit(cache=True, nogil=True)
def scalar_libm_run(rho, nsteps, D, gamma, law):
    """``nsteps`` steps of Eq. (10) on ``rho[L]`` in place: scalar loop, libm exp, branches.

    ``law`` is 0 (exponential) or 1 (Fermi).
    """
    L = rho.shape[0]
    F = np.zeros(L + 1)
    for _ in range(nsteps):
        for i in range(1, L):
            r = rho[i]
            s = 1.0 - rho[i - 1]
            if r > 0.0 and s > 0.0:
                alpha = r / s
                if law == 0:
                    F[i] = r * math.exp(-alpha / gamma)
                else:
                    x = (alpha - 1.0) / gamma
                    F[i] = r / (1.0 + math.exp(x))
            else:
                F[i] = 0.0
        for i in range(L):
            rho[i] = rho[i] + D * (F[i + 1] - F[i])
    return rho
