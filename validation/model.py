"""The Peng-Ohta model on a grid of spacing dz, written independently of granlog.

This module is the validation suite's own statement of the model; it shares no code
with :mod:`granlog.mobility` or :mod:`granlog.kernels`.

A column of physical height ``L`` is cut into ``N = L / dz`` cells; cell ``i`` (1-based)
spans ``((i - 1) dz, i dz]``. The flux through the bottom face of cell ``i`` is Eq. (7)
with the lag xi equal to one cell,

.. math:: F_i = \\rho_i\\, m(\\alpha_i), \\qquad \\alpha_i = \\frac{\\rho_i}{1 - \\rho_{i-1}},

with the walls rho_0 = 1 and rho_{N+1} = 0 of Section III, so that F_1 = F_{N+1} = 0.
The semi-discrete Eq. (6) then reads

.. math:: \\frac{d\\rho_i}{dt} = \\frac{D}{dz} (F_{i+1} - F_i),

which for dz = 1 is the lattice model Eq. (9). Where ``1 - rho_{i-1} <= 0`` or
``rho_i <= 0`` the flux is 0 (its smooth limit; docs/model.md).

Observables (Section III): mass B = sum rho dz, centre of mass H = sum z rho dz and
average density rho_bar = B^2 / (2 H). Two height conventions are offered:
``"lattice"`` puts cell i at z = i dz (granlog's H = sum z rho(z) for dz = 1) and
``"centre"`` at z = (i - 1/2) dz (a step profile then has H = B^2 / 2 exactly).
They differ by H_lattice = H_centre + B dz / 2.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = [
    "LAWS",
    "mobility_and_slope",
    "face_flux",
    "flux_partials",
    "rhs",
    "jacobian",
    "heights",
    "observables",
]

#: Mobility laws known to the validation suite (same names as granlog's).
LAWS = ("exponential", "fermi")


def mobility_and_slope(alpha, gamma, law):
    """Mobility m(alpha) and its derivative dm/dalpha.

    Parameters
    ----------
    alpha : ndarray
        Ratio rho_i / (1 - rho_{i-1}) (>= 0).
    gamma : float
        Tapping parameter.
    law : {"exponential", "fermi"}
        ``exponential``: m = exp(-alpha / gamma), Eq. (5);
        ``fermi``: m = 1 / (1 + exp((alpha - 1) / gamma)) (Discussion).

    Returns
    -------
    m, dm : ndarray
    """
    alpha = np.asarray(alpha, dtype=np.float64)
    if law == "exponential":
        m = np.exp(-alpha / gamma)
        return m, -m / gamma
    if law == "fermi":
        x = (alpha - 1.0) / gamma
        # m = 1/(1+e^x) = e^{-x}/(1+e^{-x}); use the form that cannot overflow
        e = np.exp(-np.abs(x))
        m = np.where(x > 0, e / (1.0 + e), 1.0 / (1.0 + e))
        return m, -m * (1.0 - m) / gamma
    raise ValueError(f"mobility law {law!r} is not one of {LAWS}")


def _neighbours(rho):
    """Densities below each cell, with the bottom wall rho_0 = 1."""
    below = np.empty_like(rho)
    below[0] = 1.0
    below[1:] = rho[:-1]
    return below


def face_flux(rho, gamma, law="exponential"):
    """Fluxes F_1 .. F_{N+1} through the cell faces (Eq. (7), xi = one cell).

    Parameters
    ----------
    rho : ndarray, shape (N,)
        Cell densities.
    gamma : float
        Tapping parameter.
    law : str
        Mobility law, see :func:`mobility_and_slope`.

    Returns
    -------
    ndarray, shape (N + 1,)
        ``F[i - 1]`` is the flux through the bottom face of cell i (downward counted
        positive); ``F[0] = 0`` (bottom wall) and ``F[N] = 0`` (top wall).
    """
    rho = np.asarray(rho, dtype=np.float64)
    void = 1.0 - _neighbours(rho)
    F = np.zeros(rho.size + 1)
    ok = (void > 0.0) & (rho > 0.0)
    ok[0] = False  # the bottom wall: rho_0 = 1, no void
    alpha = rho[ok] / void[ok]
    m, _ = mobility_and_slope(alpha, gamma, law)
    F[:-1][ok] = rho[ok] * m
    return F


def flux_partials(rho, gamma, law="exponential"):
    """Partial derivatives of F_i with respect to rho_i (upwind) and rho_{i-1} (below).

    With h(u, d) = u m(u / (1 - d)): dh/du = m + alpha m', dh/dd = alpha^2 m'.
    The flux is non-decreasing in the cell above (a monotone two-point flux) only when
    m + alpha m' >= 0, i.e. for the exponential law alpha <= gamma, i.e.
    rho_up <= gamma (1 - rho_down).

    Returns
    -------
    dF_up, dF_down : ndarray, shape (N,)
        ``dF_up[i - 1] = dF_i / d rho_i`` and ``dF_down[i - 1] = dF_i / d rho_{i-1}``
        (zero for the wall face i = 1 and where the flux is guarded to 0).
    """
    rho = np.asarray(rho, dtype=np.float64)
    void = 1.0 - _neighbours(rho)
    up = np.zeros(rho.size)
    down = np.zeros(rho.size)
    ok = (void > 0.0) & (rho >= 0.0)
    ok[0] = False
    alpha = rho[ok] / void[ok]
    m, dm = mobility_and_slope(alpha, gamma, law)
    up[ok] = m + alpha * dm
    down[ok] = alpha * alpha * dm
    return up, down


def rhs(rho, *, gamma, D, law="exponential", dz=1.0):
    """Right-hand side of Eq. (9) (dz = 1) or of the semi-discrete Eq. (6).

    ``d rho_i / dt = (D / dz) (F_{i+1} - F_i)``.
    """
    F = face_flux(rho, gamma, law)
    return (D / dz) * np.diff(F)


def jacobian(rho, *, gamma, D, law="exponential", dz=1.0):
    """Exact tridiagonal Jacobian of :func:`rhs` as a CSC sparse matrix.

    Row i: d/d rho_{i+1} = c dF_{i+1}/d up, d/d rho_i = c (dF_{i+1}/d down - dF_i/d up),
    d/d rho_{i-1} = -c dF_i/d down, with c = D / dz. Columns sum to zero (mass
    conservation).
    """
    up, down = flux_partials(rho, gamma, law)
    c = D / dz
    n = rho.size
    # F_{i+1} partials for rows 1..N (F_{N+1} = 0 has none)
    down_next = np.append(down[1:], 0.0)
    main = c * (down_next - up)
    upper = c * up[1:]  # row i, column i+1
    lower = -c * down[1:]  # row i+1, column i
    return sp.diags([lower, main, upper], [-1, 0, 1], shape=(n, n), format="csc")


def heights(n, dz=1.0, convention="lattice"):
    """Heights z_i of the cells used in H: ``i dz`` ("lattice") or ``(i - 1/2) dz``."""
    i = np.arange(1, n + 1, dtype=np.float64)
    if convention == "lattice":
        return i * dz
    if convention == "centre":
        return (i - 0.5) * dz
    raise ValueError(f"height convention {convention!r} is not 'lattice' or 'centre'")


def observables(rho, dz=1.0, *, convention="lattice", threshold=1e-6):
    """Mass, centre of mass, average density, interface and gap of profiles.

    Parameters
    ----------
    rho : ndarray, shape (..., N)
        Profiles (last axis is the cell index).
    dz : float
        Cell size.
    convention : {"lattice", "centre"}
        Height convention of H, see the module docstring.
    threshold : float
        A cell is occupied when rho > threshold; the interface is the top of the
        top-most occupied cell (b dz), 0 when none is.

    Returns
    -------
    dict of ndarray
        ``mass`` (B = sum rho dz), ``H``, ``density`` (B^2 / (2 H)), ``interface``
        (physical height b dz), ``gap`` (rho_b - rho_{b+1}, rho_{N+1} = 0).
    """
    rho = np.asarray(rho, dtype=np.float64)
    n = rho.shape[-1]
    z = heights(n, dz, convention)
    B = rho.sum(axis=-1) * dz
    H = (rho * z).sum(axis=-1) * dz
    occupied = rho > threshold
    any_occ = occupied.any(axis=-1)
    b = np.where(any_occ, n - np.argmax(occupied[..., ::-1], axis=-1), 0)
    padded = np.concatenate([np.zeros(rho.shape[:-1] + (1,)), rho,
                             np.zeros(rho.shape[:-1] + (1,))], axis=-1)
    top = np.take_along_axis(padded, b[..., None], axis=-1)[..., 0]
    above = np.take_along_axis(padded, (b + 1)[..., None], axis=-1)[..., 0]
    return {
        "mass": B,
        "H": H,
        "density": B * B / (2.0 * H),
        "interface": b * dz,
        "gap": np.where(b > 0, top - above, 0.0),
    }
