"""The continuum limit dz -> 0 of Eq. (6) with xi = dz, on a column of fixed height.

A lattice of L unit sites becomes N = L / dz cells of size dz; the initial profile is
the lattice profile, constant on each unit site (``numpy.repeat``), so every grid
starts from the same function rho_0(z) and dz = 1 is the lattice itself. The flux
keeps its form with the lag xi equal to one cell, so each grid solves
d rho_i/dt = (D/dz)(F_{i+1} - F_i): a conservative two-point scheme for the
conservation law d rho/dt = D d f(rho)/dz, f(rho) = rho m(rho / (1 - rho)).

Heights use the cell-centre convention (H = sum (i - 1/2) dz rho_i dz), for which a
step profile gives H = B^2 / 2 on every grid, so ``density`` has a dz-independent
meaning; the interface is the top of the top-most cell above 1e-6 (quantised to dz),
and ``interface_vof`` adds the partial filling of that cell,
(b - 1) dz + dz min(1, rho_b / rho_{b-1}).

Why the sequence may fail to converge: the two-point flux h(u, d) = u m(u / (1 - d))
(u the cell above, d the cell below) is a monotone scheme only where dh/du >= 0,
i.e. m + alpha m' >= 0; for the exponential law this is alpha <= gamma, i.e.
rho_up <= gamma (1 - rho_down). In a compacted bulk alpha = rho / (1 - rho) >> gamma,
so there the scheme is not monotone and the usual convergence theory (monotone
schemes converge to the entropy solution) does not apply. :func:`monotonicity`
measures where that happens.
"""

from __future__ import annotations

import numpy as np

from .model import flux_partials
from .reference import solve_reference

__all__ = [
    "refine_initial",
    "grid_study",
    "interface_vof",
    "richardson",
    "monotonicity",
]


def refine_initial(rho0, dz):
    """The lattice profile ``rho0`` (unit sites) on cells of size dz = 1/r (r integer)."""
    r = int(round(1.0 / dz))
    if abs(r * dz - 1.0) > 1e-12:
        raise ValueError(f"dz = {dz!r} is not 1 / integer")
    return np.repeat(np.asarray(rho0, dtype=np.float64), r)


def grid_study(rho0, times, dzs, *, gamma=1.0, D=1.0, law="exponential", rtol=1e-10,
               atol=1e-14, method="BDF"):
    """Tight solves (:func:`granlog_validation.reference.solve_reference`) on several grids.

    Parameters
    ----------
    rho0 : array_like, shape (L,)
        Lattice initial profile.
    times : array_like
        Output times (physical model time, the same on every grid).
    dzs : sequence of float
        Cell sizes, e.g. (1, 1/2, 1/4, 1/8).
    rtol, atol, method
        Handed to :func:`~granlog_validation.reference.solve_reference` (BDF: on the finer
        grids it is several times cheaper than Radau at the same tolerance).

    Returns
    -------
    list of Curves
        Centre convention; ``info["interface_vof"]`` holds the sub-cell interface.
    """
    out = []
    for dz in dzs:
        c = solve_reference(refine_initial(rho0, dz), times, gamma=gamma, D=D, law=law,
                            dz=dz, rtol=rtol, atol=atol, method=method,
                            name=f"reference dz={dz:g}",
                            convention="centre")
        c.info["interface_vof"] = interface_vof(c.rho, dz)
        out.append(c)
    return out


def interface_vof(rho, dz, threshold=1e-6):
    """Sub-cell interface (b - 1) dz + dz min(1, rho_b / rho_{b-1}) of profiles (T, N)."""
    rho = np.atleast_2d(np.asarray(rho, dtype=np.float64))
    n = rho.shape[-1]
    occ = rho > threshold
    b = np.where(occ.any(axis=-1), n - np.argmax(occ[:, ::-1], axis=-1), 0)
    res = np.zeros(rho.shape[0])
    for k, bk in enumerate(b):
        if bk == 0:
            continue
        top = rho[k, bk - 1]
        below = rho[k, bk - 2] if bk >= 2 else 1.0
        frac = min(1.0, top / below) if below > 0 else 1.0
        res[k] = (bk - 1) * dz + dz * frac
    return res


def richardson(values, ratio=2.0):
    """Observed order and Richardson estimate from the last three grids of a sequence.

    Parameters
    ----------
    values : array_like, shape (G, ...)
        The quantity on G >= 3 grids, coarsest first, each refined by ``ratio``.
    ratio : float
        Refinement ratio between consecutive grids.

    Returns
    -------
    dict of ndarray
        ``order`` p = log(|q1 - q0| / |q2 - q1|) / log(ratio) (NaN where the
        differences vanish or change sign: no asymptotic range), ``estimate``
        q2 + (q2 - q1) / (ratio^p - 1) (NaN where the order is not positive),
        ``estimate_p1`` the same with p = 1, ``monotone`` (the differences keep their
        sign), ``diffs`` the successive differences q_{k+1} - q_k.
    """
    q = np.asarray(values, dtype=np.float64)
    if q.shape[0] < 3:
        raise ValueError("Richardson extrapolation needs at least three grids")
    d = np.diff(q, axis=0)
    d1, d2 = d[-2], d[-1]
    same_sign = np.sign(d1) == np.sign(d2)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(same_sign & (d2 != 0), np.log(np.abs(d1 / d2)) / np.log(ratio), np.nan)
        est = np.where(p > 0, q[-1] + d2 / (ratio ** p - 1.0), np.nan)
    est1 = q[-1] + d2 / (ratio - 1.0)
    mono = np.all(np.sign(d) == np.sign(d[-1]), axis=0)
    return {"order": p, "estimate": est, "estimate_p1": est1, "monotone": mono, "diffs": d}


def monotonicity(rho, gamma, law="exponential", threshold=1e-6):
    """Where the two-point flux is not monotone in the cell above (dF/d rho_up < 0).

    Parameters
    ----------
    rho : ndarray, shape (N,) or (T, N)
        Profiles.

    Returns
    -------
    dict
        ``fraction`` of the interior faces between two occupied cells with
        dF/d rho_up < 0 (per profile), ``min_slope`` the most negative dF/d rho_up,
        ``max_alpha_over_gamma``: max over those faces of rho_up / (gamma (1 - rho_down)).
    """
    rho = np.atleast_2d(np.asarray(rho, dtype=np.float64))
    frac, smin, amax = [], [], []
    for r in rho:
        up, _ = flux_partials(r, gamma, law)
        occ = r > threshold
        faces = np.zeros(r.size, bool)
        faces[1:] = occ[1:] & occ[:-1]
        if not faces.any():
            frac.append(0.0), smin.append(0.0), amax.append(0.0)
            continue
        slope = up[faces]
        alpha = r[1:][faces[1:]] / (1.0 - r[:-1][faces[1:]])
        frac.append(float(np.mean(slope < 0)))
        smin.append(float(slope.min()))
        amax.append(float(alpha.max() / gamma))
    return {"fraction": np.array(frac), "min_slope": np.array(smin),
            "max_alpha_over_gamma": np.array(amax)}
