"""Observables of a density profile, in plain NumPy (Section III of the paper).

The compiled map kernel reduces the same quantities inside its loop; these
functions are the reference and serve the other solvers at their output times.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["mass", "center_of_mass", "mean_density", "interface", "gap"]


def mass(rho: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """B = sum_z rho(z), the conserved mass (last axis is z)."""
    return np.sum(rho, axis=-1)


def center_of_mass(rho: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """H = sum_{z=1}^{L} z rho(z) (Section III)."""
    rho = np.asarray(rho, dtype=np.float64)
    z = np.arange(1, rho.shape[-1] + 1, dtype=np.float64)
    return rho @ z


def mean_density(B: npt.ArrayLike, H: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Average density rho_bar = B^2 / (2 H), the paper's normalisation (Eq. (12)).

    A step profile of height B has H = B^2/2 in the continuum (B(B+1)/2 on the lattice),
    so rho_bar -> B / (B + 1) for a lattice step; granlog keeps the paper's form.
    """
    B = np.asarray(B, dtype=np.float64)
    # B * (B / 2H) rather than B**2 / 2H: no underflow of B**2 for a tiny mass
    return B * (B / (2.0 * np.asarray(H, dtype=np.float64)))


def interface(rho: npt.ArrayLike, threshold: float = 1e-6) -> npt.NDArray[np.int64]:
    """Interface b: the top-most site z with rho(z) > threshold (0 if there is none)."""
    rho = np.asarray(rho)
    occ = rho > threshold
    L = rho.shape[-1]
    last = L - np.argmax(occ[..., ::-1], axis=-1)
    return np.where(occ.any(axis=-1), last, 0).astype(np.int64)


def gap(rho: npt.ArrayLike, b: npt.ArrayLike) -> npt.NDArray[np.float64]:

    """Density jump at the interface: rho(b) - rho(b + 1), with rho(L+1) = 0 (0 if b = 0)."""
    rho = np.asarray(rho, dtype=np.float64)
    L = rho.shape[-1]
    padded = np.concatenate([np.zeros(rho.shape[:-1] + (1,)), rho, np.zeros(rho.shape[:-1] + (1,))],
                            axis=-1)
    b = np.asarray(b)
    at = np.take_along_axis(padded, b[..., None], axis=-1)[..., 0]
    above = np.take_along_axis(padded, np.minimum(b + 1, L + 1)[..., None], axis=-1)[..., 0]
    return np.where(b > 0, at - above, 0.0)
