"""The stability map of the map Eq. (10): where does it keep 0 <= rho <= 1?

For each mobility law, a grid over gamma and D and several initial packings
(:data:`~granlog.studies.stress.bounds.PACKINGS`) runs granlog's map kernel with the
range check on (the ``check = false`` path of the driver: stop at the first density
outside [0, 1] by more than :data:`granlog.kernels.map.RANGE_TOL`) and records whether
rho stays in [0, 1], stays finite and conserves the mass (:func:`classify`). A bisection
per (gamma, packing) gives the measured critical D (:func:`critical_D`), compared with
the bound granlog enforces, :func:`granlog.mobility.stability_bound`, and with the sharp
one-step bound :func:`~granlog.studies.stress.bounds.sharp_bound` computed independently
(:func:`stability_scan`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...kernels import map as K
from ...mobility import MOBILITIES, stability_bound
from .bounds import PACKINGS, packing, sharp_bound

__all__ = ["MASS_TOL", "kernel_advance", "classify", "critical_D", "stability_scan"]

#: Relative mass error above which a run counts as not conserving mass. Rounding alone
#: drifts the mass by up to ~1e-17 per step (systematically, see
#: :func:`granlog.studies.stress.rounding.mass_drift`), so this catches real losses
#: (overflow, NaN) and not rounding over long runs.
MASS_TOL = 1e-9


def kernel_advance(rho: np.ndarray, nsteps: int, D: float, gamma: float, law: str,
                   check_range: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance ``rho`` (n, L) in place with granlog's map kernel.

    Parameters
    ----------
    rho : numpy.ndarray, shape (n, L), float64, C-contiguous
        The state (modified in place).
    nsteps : int
        Steps.
    D, gamma : float
        Rate constant and tapping parameter.
    law : {"exponential", "fermi"}
        Mobility law.
    check_range : bool
        Stop a row at its first density outside [0, 1] (beyond ``RANGE_TOL``).

    Returns
    -------
    (status, step, site) : tuple of numpy.ndarray, shape (n,)
        Per row: non-zero status when the row left [0, 1], the step and the 0-based site
        of the excursion (-1 when none).
    """
    n = rho.shape[0]
    status = np.zeros(n, np.int64)
    step = np.zeros(n, np.int64)
    site = np.full(n, -1, np.int64)
    K.advance(rho, int(nsteps), float(D), float(gamma), K.LAW_CODES[law], bool(check_range),
              status, step, site)
    return status, step, site


def classify(gamma: float, D: float, law: str, rho0: np.ndarray, nsteps: int, *,
             follow: int | None = None) -> dict[str, np.ndarray]:
    """Run the map from each row of ``rho0`` and say whether it stayed valid.

    Parameters
    ----------
    gamma, D : float
        Tapping parameter and rate constant.
    law : {"exponential", "fermi"}
        Mobility law.
    rho0 : numpy.ndarray, shape (n, L)
        Start profiles (not modified).
    nsteps : int
        Steps to run.
    follow : int, optional
        For rows that left [0, 1], run this many steps again without the range check
        (default ``min(nsteps, 5000)``) to see whether they stay finite and keep the mass.

    Returns
    -------
    dict of numpy.ndarray, shape (n,)
        ``valid`` (stayed in [0, 1] within ``RANGE_TOL``, finite, mass kept to
        :data:`MASS_TOL`), ``first_step`` (step of the first excursion, -1), ``site``
        (1-based), ``mass_error``, and for the rows that left [0, 1]: ``finite_after``,
        ``mass_error_after``, ``rho_min_after``, ``rho_max_after``.
    """
    rho = np.array(rho0, dtype=np.float64, order="C", copy=True)
    B0 = rho.sum(axis=1)
    status, step, site = kernel_advance(rho, nsteps, D, gamma, law, True)
    finite = np.isfinite(rho).all(axis=1)
    with np.errstate(all="ignore"):
        merr = np.abs(rho.sum(axis=1) - B0) / B0
    left = status != 0
    valid = ~left & finite & (merr <= MASS_TOL)
    out = {
        "valid": valid,
        "first_step": np.where(left, step, -1),
        "site": np.where(left, site + 1, -1),
        "mass_error": np.where(left, np.nan, merr),
        "finite_after": np.ones(len(B0), bool),
        "mass_error_after": np.full(len(B0), np.nan),
        "rho_min_after": np.full(len(B0), np.nan),
        "rho_max_after": np.full(len(B0), np.nan),
    }
    if left.any():
        rows = np.flatnonzero(left)
        r2 = np.array(rho0[rows], dtype=np.float64, order="C", copy=True)
        kernel_advance(r2, min(nsteps, 5000) if follow is None else follow, D, gamma, law,
                       False)
        with np.errstate(all="ignore"):
            out["finite_after"][rows] = np.isfinite(r2).all(axis=1)
            out["mass_error_after"][rows] = np.abs(r2.sum(axis=1) - B0[rows]) / B0[rows]
            out["rho_min_after"][rows] = np.nanmin(r2, axis=1)
            out["rho_max_after"][rows] = np.nanmax(r2, axis=1)
    return out


def critical_D(gamma: float, law: str, rho0: np.ndarray, nsteps: int, *, hi: float = 2.5,
               iterations: int = 14) -> float:
    """Largest D (by bisection on [0, hi]) for which every row of ``rho0`` stays valid.

    Parameters
    ----------
    gamma : float
        Tapping parameter.
    law : {"exponential", "fermi"}
        Mobility law.
    rho0 : numpy.ndarray, shape (n, L)
        Start profiles.
    nsteps : int
        Steps of every run.
    hi : float
        Upper end of the bisection.
    iterations : int
        Bisection steps (resolution hi / 2**iterations).

    Returns
    -------
    float
        The largest valid D found, or ``hi`` when the map is still valid at ``hi``.
    """
    if classify(gamma, hi, law, rho0, nsteps, follow=0)["valid"].all():
        return hi
    lo = 0.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if classify(gamma, mid, law, rho0, nsteps, follow=0)["valid"].all():
            lo = mid
        else:
            hi = mid
    return lo


def _starts(gamma: float, law: str, L: int, seeds: int, packings: Sequence[str]
            ) -> dict[str, np.ndarray]:
    """Start profiles (seeds, L) per packing."""
    return {p: np.stack([packing(p, s, L, gamma, law) for s in range(seeds)]) for p in packings}


def stability_scan(*, gammas: Sequence[float] | np.ndarray, Ds: Sequence[float] | np.ndarray,
                   laws: Sequence[str] = MOBILITIES, packings: Sequence[str] = tuple(PACKINGS),
                   L: int = 32, seeds: int = 2, nsteps: int = 20_000,
                   crit_gammas: Sequence[float] | np.ndarray | None = None,
                   iterations: int = 18,
                   long_steps: int = 0,
                   long_gammas: Sequence[float] = (0.1, 1.0, 3.0, 10.0)) -> dict[str, Any]:
    """The stability map: classify every (law, gamma, D, packing) and bisect critical D.

    Parameters
    ----------
    gammas, Ds : sequence of float
        The grid.
    laws : sequence of str
        Mobility laws.
    packings : sequence of str
        Keys of :data:`~granlog.studies.stress.bounds.PACKINGS`.
    L, seeds, nsteps : int
        Sites, seeds per packing and steps of every run.
    crit_gammas : sequence of float, optional
        Gammas at which the critical D is bisected (default: ``gammas``).
    iterations : int
        Bisection steps (on [0, 2.5], to 2.5 / 2**iterations).
    long_steps : int
        When > 0, long runs of that many steps at both bounds from random packings.
    long_gammas : sequence of float
        Gammas of the long runs.

    Returns
    -------
    dict
        JSON-ready: per law, ``valid[gamma][D][packing]`` (fraction of seeds that stayed
        valid), ``first_step`` (earliest excursion), the critical D per (gamma, packing)
        for ``crit_gammas``, whether every packing stays valid at exactly D = granlog's
        bound, the two bounds, and a summary.
    """
    gammas = [float(g) for g in gammas]
    Ds = [float(d) for d in Ds]
    crit_gammas = gammas if crit_gammas is None else [float(g) for g in crit_gammas]
    out: dict[str, Any] = {
        "gammas": gammas, "Ds": Ds, "packings": list(packings), "L": L, "seeds": seeds,
        "nsteps": nsteps, "range_tol": K.RANGE_TOL, "mass_tol": MASS_TOL, "laws": {}}
    for law in laws:
        valid = np.zeros((len(gammas), len(Ds), len(packings)))
        first = np.full((len(gammas), len(Ds), len(packings)), -1, np.int64)
        nonfinite = 0
        lost_mass = 0.0
        n_left = 0
        for ig, g in enumerate(gammas):
            starts = _starts(g, law, L, seeds, packings)
            for iD, D in enumerate(Ds):
                for ip, p in enumerate(packings):
                    res = classify(g, D, law, starts[p], nsteps)
                    valid[ig, iD, ip] = res["valid"].mean()
                    fs = res["first_step"][res["first_step"] > 0]
                    first[ig, iD, ip] = fs.min() if fs.size else -1
                    left = res["first_step"] > 0
                    n_left += int(left.sum())
                    nonfinite += int((~res["finite_after"][left]).sum())
                    if left.any():
                        lost_mass = max(lost_mass, float(np.nanmax(res["mass_error_after"][left])))
        # grid points valid above an invalid D (same gamma, packing): a non-monotone region
        islands = 0
        for ig in range(len(gammas)):
            for ip in range(len(packings)):
                bad = np.flatnonzero(valid[ig, :, ip] < 1)
                if bad.size:
                    islands += int(np.sum(valid[ig, bad[0]:, ip] == 1))
        crit = {}
        at_bound = {}
        for g in crit_gammas:
            starts = _starts(g, law, L, seeds, packings)
            crit[repr(g)] = {p: critical_D(g, law, starts[p], nsteps, iterations=iterations)
                             for p in packings}
            at_bound[repr(g)] = {
                p: bool(classify(g, stability_bound(g, law), law, starts[p], nsteps,
                                 follow=0)["valid"].all()) for p in packings}
        bound = {repr(g): stability_bound(g, law) for g in sorted(set(gammas) | set(crit_gammas))}
        sharp = {repr(g): sharp_bound(g, law) for g in sorted(set(gammas) | set(crit_gammas))}
        # is granlog's bound on the safe side: every grid point at or below it valid?
        unsafe = [(gammas[ig], Ds[iD], packings[ip])
                  for ig in range(len(gammas)) for iD in range(len(Ds))
                  for ip in range(len(packings))
                  if Ds[iD] <= bound[repr(gammas[ig])] and valid[ig, iD, ip] < 1]
        long_runs = []
        if long_steps:
            for g in long_gammas:
                pairs = [("granlog bound", stability_bound(g, law))]
                if sharp_bound(g, law) > pairs[0][1] * (1 + 1e-12):
                    pairs.append(("sharp bound", sharp_bound(g, law)))
                for which, D in pairs:
                    starts = _starts(g, law, L, seeds, [p for p in packings if p != "worst"])
                    rows = np.concatenate(list(starts.values()))
                    res = classify(g, D, law, rows, long_steps)
                    long_runs.append({"gamma": g, "D": D, "which": which, "steps": long_steps,
                                      "valid": bool(res["valid"].all()),
                                      "max_mass_error": float(np.nanmax(res["mass_error"]))
                                      if res["valid"].any() else None})
        out["laws"][law] = {
            "valid": valid.tolist(),
            "first_step": first.tolist(),
            "critical_D": crit,
            "bound": bound,
            "sharp_bound": sharp,
            "unsafe_below_bound": unsafe,
            "valid_at_bound": at_bound,
            "bound_is_safe": not unsafe and all(all(v.values()) for v in at_bound.values()),
            "bisection_resolution": 2.5 / 2**iterations,
            "nonmonotone_points": islands,
            "excursions": n_left,
            "excursions_nonfinite": nonfinite,
            "excursions_max_mass_error": lost_mass,
            "long_runs": long_runs,
        }
    return out
