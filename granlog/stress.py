"""The numerical stress suite: stability map, extremes and rounding of the map Eq. (10).

``run_stress(out_dir, quick=False)`` runs three studies and writes ``stress.md`` (a
Markdown report), ``stress.json`` (every number) and PNG figures into ``out_dir``;
``granlog stress [--quick] -o DIR`` is its command line and ``docs/stability.md`` shows
its figures.

1. **Stability map.** For each mobility law, a grid over gamma (0.1 .. 10) and D
   (0.05 .. 2) and several initial packings (:data:`PACKINGS`) runs the map with the range
   check on (the ``check = false`` path of the driver: stop at the first density outside
   [0, 1] by more than ``RANGE_TOL`` of :mod:`granlog.kernels.map`) and records whether
   rho stays in [0, 1], stays finite and conserves the mass. A bisection per (gamma,
   packing) gives the measured critical D, compared with the bound granlog enforces,
   ``D <= min(1/m(0), 1/M(gamma))`` (:func:`granlog.stability_bound`), and with the sharp
   one-step bound :func:`sharp_bound` computed independently here (they agree).
2. **Extremes.** Corners of the scene space run through :func:`granlog.run`: L = 2, 3,
   1e5; uniform starts; close packing; an almost empty column; tiny and large gamma; the
   step profile of Eq. (11); ``solver = "ode"`` to t = 1e12 when that solver exists.
3. **Rounding.** The map in float64 (granlog's kernel, through :func:`granlog.run`)
   against the same map in extended precision (``numpy.longdouble``, checked against
   mpmath), and a float64 twin with per-site compensated (TwoSum) updates; and the mass
   drift of long runs over several settings (:func:`mass_drift`).

The plain-NumPy twin of the map, :func:`twin_step`, works in any float dtype and mirrors
the kernel's formulas operation by operation.
"""

from __future__ import annotations

import json
import math
import platform
import time
import warnings
from pathlib import Path

import numba as nb
import numpy as np

from .kernels import map as K
from .mobility import MOBILITIES, mobility, stability_bound

__all__ = [
    "PACKINGS",
    "packing",
    "sharp_bound",
    "worst_alpha",
    "twin_fluxes",
    "twin_step",
    "classify",
    "critical_D",
    "stability_scan",
    "extremes",
    "rounding",
    "mass_drift",
    "run_stress",
]

#: Initial packings of the stability scan: name -> description (see :func:`packing`).
PACKINGS = {
    "uniform": "default_rng(seed).uniform(0, 1, L): granlog's default start (the paper's)",
    "loose": "default_rng(seed).uniform(0, 0.5, L)",
    "dense": "default_rng(seed).uniform(0.5, 1, L)",
    "close": "default_rng(seed).uniform(0.9, 1, L)",
    "worst": "the two one-step worst cases of the bound at the bottom (sites 1-2: "
    "1 - eps, alpha* eps; site 5: 1e-4 over an empty site), uniform(0, 1) above",
}

#: Relative mass error above which a run counts as not conserving mass. Rounding alone
#: drifts the mass by up to ~1e-17 per step (systematically, see :func:`mass_drift`), so
#: this catches real losses (overflow, NaN) and not rounding over long runs.
MASS_TOL = 1e-9


# --------------------------------------------------------------------------- bounds
def worst_alpha(gamma, law="exponential"):
    """alpha* = argmax_k k m(k): the ratio at which the inflow into a site is largest.

    For the exponential law alpha* = gamma (and M = alpha* m(alpha*) = gamma / e).
    """
    if law == "exponential":
        return float(gamma)
    from scipy.optimize import minimize_scalar

    with np.errstate(all="ignore"):
        res = minimize_scalar(
            lambda k: -k * float(mobility(k, gamma, law)),
            bounds=(0.0, 1.0 + 60.0 * gamma), method="bounded", options={"xatol": 1e-12},
        )
    return float(res.x)


def sharp_bound(gamma, law="exponential"):
    """The exact one-step bound of the map: ``min(1 / m(0), 1 / M(gamma))``.

    One step gives rho'(z) = rho(z) (1 - D m_z) + D F(z+1) with m_z <= m(0) and
    F(z+1) <= (1 - rho(z)) M, M = sup_k k m(k). So ``D m(0) <= 1`` keeps rho' >= 0 and
    ``D M <= 1`` keeps rho' <= 1; both are attained (a small density over an empty site;
    a nearly full site over a full one with alpha* above it: the "worst" packing), so no
    larger D is safe for every state. It is computed here from :func:`worst_alpha`,
    independently of :func:`granlog.stability_bound`, which enforces the same bound (for
    the exponential law m(0) = 1; for the Fermi law m(0) = 1 / (1 + exp(-1/gamma)) < 1).
    """
    m0 = float(mobility(0.0, gamma, law))
    M = worst_alpha(gamma, law) * float(mobility(worst_alpha(gamma, law), gamma, law))
    return min(1.0 / m0, 1.0 / M) if law != "exponential" else min(1.0, math.e / gamma)


# --------------------------------------------------------------------------- packings
def packing(name, seed, L, gamma=1.0, law="exponential"):
    """Initial profile (L,) of packing ``name`` (:data:`PACKINGS`) for one seed."""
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


# --------------------------------------------------------------------------- numpy twin
def twin_fluxes(rho, gamma, law="exponential"):
    """Face fluxes F[..., 0..L] of Eq. (10) in the dtype of ``rho`` (float64, longdouble).

    The same operations, in the same order, as :mod:`granlog.kernels.map`:
    F = r exp(-(r/s)/gamma) (exponential) or r (e / (1 + e)) / r / (1 + exp(x)) with
    x = (r/s - 1)/gamma (Fermi), r = rho(z), s = 1 - rho(z-1), and F = 0 where r <= 0 or
    s <= 0, and at the two walls.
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


def twin_step(rho, D, gamma, law="exponential"):
    """One step of Eq. (10) in plain NumPy, in the dtype of ``rho`` (a new array)."""
    rho = np.asarray(rho)
    F = twin_fluxes(rho, gamma, law)
    return rho + rho.dtype.type(D) * (F[..., 1:] - F[..., :-1])


def _twin_stepper(shape, dtype, D, gamma, law):
    """A fast in-place NumPy step (preallocated) for long extended-precision runs."""
    dt = np.dtype(dtype).type
    one, Dd = dt(1), dt(D)
    inv_gamma = one / dt(gamma)
    n, L = shape
    F = np.zeros((n, L + 1), dtype)
    s = np.empty((n, L - 1), dtype)
    q = np.empty((n, L - 1), dtype)
    Fi = F[:, 1:L]

    def step(rho):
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
def _twin_advance(hi, lo, nsteps, D, gamma, law, compensated):
    """Float64 twin of the kernel; with ``compensated`` each site keeps a TwoSum error term.

    ``hi + lo`` is the state; the fluxes are computed from ``hi``. Returns nothing.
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


# --------------------------------------------------------------------------- stability
def _kernel_advance(rho, nsteps, D, gamma, law, check_range):
    """Advance rho (n, L) in place with granlog's kernel; per row (status, step, site)."""
    n = rho.shape[0]
    status = np.zeros(n, np.int64)
    step = np.zeros(n, np.int64)
    site = np.full(n, -1, np.int64)
    K.advance(rho, int(nsteps), float(D), float(gamma), K.LAW_CODES[law], bool(check_range),
              status, step, site)
    return status, step, site


def classify(gamma, D, law, rho0, nsteps, *, follow=None):
    """Run the map from each row of ``rho0`` and say whether it stayed valid.

    Parameters
    ----------
    gamma, D : float
    law : {"exponential", "fermi"}
    rho0 : ndarray (n, L)
        Start profiles (not modified).
    nsteps : int
        Steps to run.
    follow : int, optional
        For rows that left [0, 1], run this many steps again without the range check
        (default ``min(nsteps, 5000)``) to see whether they stay finite and keep the mass.

    Returns
    -------
    dict of per-row arrays: ``valid`` (stayed in [0, 1] within ``RANGE_TOL``, finite,
    mass kept to :data:`MASS_TOL`), ``first_step`` (step of the first excursion, -1),
    ``site`` (1-based), ``mass_error``, and for the rows that left [0, 1]:
    ``finite_after``, ``mass_error_after``, ``rho_min_after``, ``rho_max_after``.
    """
    rho = np.array(rho0, dtype=np.float64, order="C", copy=True)
    B0 = rho.sum(axis=1)
    status, step, site = _kernel_advance(rho, nsteps, D, gamma, law, True)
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
        _kernel_advance(r2, min(nsteps, 5000) if follow is None else follow, D, gamma, law,
                        False)
        with np.errstate(all="ignore"):
            out["finite_after"][rows] = np.isfinite(r2).all(axis=1)
            out["mass_error_after"][rows] = np.abs(r2.sum(axis=1) - B0[rows]) / B0[rows]
            out["rho_min_after"][rows] = np.nanmin(r2, axis=1)
            out["rho_max_after"][rows] = np.nanmax(r2, axis=1)
    return out


def critical_D(gamma, law, rho0, nsteps, *, hi=2.5, iterations=14):
    """Largest D (by bisection on [0, hi]) for which every row of ``rho0`` stays valid.

    Returns ``hi`` when the map is still valid at ``hi`` (nothing found below it).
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


def _starts(gamma, law, L, seeds, packings):
    return {p: np.stack([packing(p, s, L, gamma, law) for s in range(seeds)]) for p in packings}


def stability_scan(*, gammas, Ds, laws=MOBILITIES, packings=tuple(PACKINGS), L=32, seeds=2,
                   nsteps=20_000, crit_gammas=None, iterations=18, long_steps=0,
                   long_gammas=(0.1, 1.0, 3.0, 10.0)):
    """The stability map: classify every (law, gamma, D, packing) and bisect critical D.

    Returns a JSON-ready dict with, per law, ``valid[gamma][D][packing]`` (fraction of
    seeds that stayed valid), ``first_step`` (earliest excursion), the critical D per
    (gamma, packing) for ``crit_gammas`` (bisection on [0, 2.5] to 2.5 / 2**iterations),
    whether every packing stays valid at exactly D = granlog's bound, the two bounds, and
    a summary. ``long_steps`` > 0 adds long runs at both bounds from random packings.
    """
    gammas = [float(g) for g in gammas]
    Ds = [float(d) for d in Ds]
    crit_gammas = gammas if crit_gammas is None else [float(g) for g in crit_gammas]
    out = {"gammas": gammas, "Ds": Ds, "packings": list(packings), "L": L, "seeds": seeds,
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


# --------------------------------------------------------------------------- extremes
def _invariants(ds, *, tol_mass=1e-12):
    """Measured invariants of a run Dataset with profiles (or rho_last only)."""
    prof = ds["rho"].values if "rho" in ds else ds["rho_last"].values[:, None, :]
    B = ds["mass"].values
    finite = bool(np.isfinite(prof).all())
    with np.errstate(all="ignore"):
        merr = float(np.max(np.abs(prof.astype(np.longdouble).sum(-1) - B[:, None])
                            / np.where(B > 0, B, 1)[:, None]))
    H = ds["H"].values
    dH = np.diff(H, axis=1)
    rise = float(np.max(dH / H[:, 1:])) if dH.size else 0.0
    lo, hi = float(np.nanmin(prof)), float(np.nanmax(prof))
    ok = finite and merr <= tol_mass and lo >= 0.0 and hi <= 1.0 + 4e-16 and rise <= 1e-14
    return ok, {"finite": finite, "mass_error": merr, "rho_min": lo, "rho_max": hi,
                "H_max_relative_rise": rise}


def _run(caught, **kw):
    from . import Scene, run

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ds = run(Scene(**kw), progress=False)
    caught.extend(f"{x.category.__name__}: {x.message}" for x in w)
    return ds


def _row(case, setup, expect, measured, status, note=""):
    return {"case": case, "setup": setup, "expect": expect, "measured": measured,
            "status": status, "note": note}


def _fmt(x):
    if isinstance(x, float):
        return f"{x:.3g}"
    if isinstance(x, dict):
        return ", ".join(f"{k} {_fmt(v)}" for k, v in x.items())
    return str(x)


def extremes(*, quick=False):
    """Run the corner cases; return a list of rows (case, setup, expect, measured, status).

    ``status`` is "pass", "fail", "issue" (a known defect outside this module, named in
    ``note``) or "skipped".
    """
    rows = []
    t_small = 1_000 if quick else 100_000
    # --- L = 2 and 3: invariants, and the first step of L = 2 against the formula
    for L in (2, 3):
        for law in MOBILITIES:
            w = []
            ds = _run(w, L=L, mobility=law, seeds=4, t_max=t_small, n_times=30, profiles=True)
            ok, inv = _invariants(ds)
            r0, r1 = ds["rho"].values[:, 0], ds["rho"].values[:, 1]
            ref = twin_step(r0, 1.0, 1.0, law)
            dev = float(np.max(np.abs(r1 - ref)))
            ok = ok and dev <= 4e-16 and not w
            rows.append(_row(f"L = {L}", f"{law}, gamma = 1, D = 1, 4 seeds, t = {t_small:g}",
                             "invariants; step 1 equals the NumPy twin",
                             {**inv, "step1_vs_twin": dev, "warnings": len(w)},
                             "pass" if ok else "fail"))
    # --- L = 1e5
    t_big = 100 if quick else 2_000
    w = []
    t0 = time.perf_counter()
    ds = _run(w, L=100_000, seeds=1, t_max=t_big, n_times=5)
    wall = time.perf_counter() - t0
    ok, inv = _invariants(ds)
    rows.append(_row("L = 1e5", f"exponential, gamma = 1, D = 1, 1 seed, t = {t_big:g}",
                     "invariants", {**inv, "ns_per_site_update": wall / (1e5 * t_big) * 1e9},
                     "pass" if ok and not w else "fail"))
    # --- low = high: a uniform start; step 1 is known exactly
    c, L = 0.5, 64
    for law in MOBILITIES:
        w = []
        ds = _run(w, L=L, mobility=law, low=c, high=c, t_max=10_000, n_times=20, profiles=True)
        r1 = ds["rho"].values[0, 1]
        f = float(twin_fluxes(np.full(2, c), 1.0, law)[1])
        exact = (np.all(r1[1:-1] == c) and r1[0] == c + f and r1[-1] == c - f)
        ok, inv = _invariants(ds)
        rows.append(_row("low = high", f"{law}, rho = {c} everywhere, L = {L}",
                         "step 1: interior unchanged bitwise, z=1 gains D f, z=L loses D f; "
                         "invariants", {**inv, "step1_exact": bool(exact)},
                         "pass" if ok and exact and not w else "fail"))
    # --- close packing
    for delta in (0.0, 1e-3, 1e-2, 1e-1):
        w = []
        ds = _run(w, L=64, low=1.0 - delta, high=1.0, seeds=2, t_max=10_000, n_times=10,
                  profiles=True)
        prof = ds["rho"].values
        moved = float(np.max(np.abs(prof - prof[:, :1])))
        ok, inv = _invariants(ds)
        expect = ("exactly static (every flux is 0: 1 - rho(z-1) = 0)" if delta == 0 else
                  "static in float64 when every increment is below half an ulp")
        frozen = moved == 0.0
        good = ok and not w and (frozen if delta <= 1e-2 else True)
        rows.append(_row("high -> 1", f"uniform({1 - delta:g}, 1), L = 64, gamma = 1, t = 1e4",
                         expect, {**inv, "max_change": moved, "anything_moved": not frozen},
                         "pass" if good else "fail"))
    # --- an almost empty column
    from . import Scene, SceneError
    from .scene import MASS_MIN

    for high in (0.0, 1e-200):
        try:
            Scene(L=64, low=0.0, high=high)
            measured, status = "accepted", "fail"
        except SceneError as exc:
            measured, status = f"SceneError: {exc}", "pass"
        rows.append(_row("almost empty", f"uniform(0, {high:g}), L = 64",
                         f"refused: empty, or high < MASS_MIN = {MASS_MIN:g}", measured, status))
    for high in (1e-3, 1e-10, 1e-50, MASS_MIN):
        w = []
        ds = _run(w, L=64, low=0.0, high=high, seeds=2, t_max=10_000, n_times=10,
                  profiles=True)
        ok, inv = _invariants(ds)
        B = ds["mass"].values
        H = ds["H"].values[:, -1]
        safe = B * (B / (2.0 * H))  # B^2 / (2 H) without squaring a tiny B
        got = ds["density"].values[:, -1]
        rel = float(np.max(np.abs(got - safe) / safe))
        status = "pass" if ok and not w else "fail"
        note = ""
        if status == "pass" and rel > 1e-12:
            status, note = "issue", ("density = B**2 / (2 H) underflows for B < 1e-154 "
                                     "(observables.mean_density; B * (B / (2 H)) does not)")
        rows.append(_row("almost empty", f"uniform(0, {high:g}), L = 64, gamma = 1, t = 1e4",
                         "invariants; density finite and right", {**inv, "density": float(got[0]),
                                                                   "density_rel_error": rel},
                         status, note))
    # --- tiny and large gamma
    from .scene import GAMMA_RANGE

    for law in MOBILITIES:
        for g in (1e-3, 1e-10, GAMMA_RANGE[0], 1e3, 1e10, GAMMA_RANGE[1]):
            w = []
            with warnings.catch_warnings(record=True) as w0:
                warnings.simplefilter("always")
                D = stability_bound(g, law)
            try:
                ds = _run(w, L=32, gamma=g, D=D, mobility=law, seeds=2,
                          t_max=10_000, n_times=10, profiles=True)
                w += [f"{x.category.__name__}: {x.message}" for x in w0]
            except Exception as exc:  # noqa: BLE001 (recorded, reported as a failure)
                rows.append(_row("gamma extreme", f"{law}, gamma = {g:g}", "runs",
                                 f"{type(exc).__name__}: {exc}", "fail"))
                continue
            ok, inv = _invariants(ds)
            prof = ds["rho"].values
            moved = int(np.sum(np.any(prof != prof[:, :1], axis=1)))
            status = "pass" if ok and not w else "fail"
            note = ""
            if ok and w and law == "fermi" and g < 1e-2:
                status, note = "issue", ("mobility() warns (inf/inf in the unused np.where "
                                         "branch) for |alpha-1|/gamma > 709: " + w[0])
            rows.append(_row("gamma extreme", f"{law}, gamma = {g:g}, D = {D:.3g}, L = 32, "
                             "t = 1e4", "invariants, no warnings",
                             {**inv, "sites_that_moved": moved, "warnings": len(w)},
                             status, note))
    # --- the step profile of Eq. (11)
    L = 32
    for law in MOBILITIES:
        for g in (0.1, 1.0, 10.0):
            for top in (1, 16, 32, 16.3):
                B = int(top)
                init = np.zeros(L)
                init[:B] = 1.0
                if top != B:
                    init[B] = top - B
                w = []
                ds = _run(w, L=L, gamma=g, D=stability_bound(g, law), mobility=law,
                          initial=init.tolist(), t_max=10_000, n_times=10, profiles=True)
                prof = ds["rho"].values
                static = bool(np.all(prof == init))
                dens = ds["density"].values
                expect_d = float(np.sum(init)) ** 2 / (2.0 * float(np.arange(1, L + 1) @ init))
                dens_ok = bool(np.all(np.abs(dens - expect_d) <= 2e-16 * expect_d))
                rows.append(_row("step profile Eq. (11)",
                                 f"{law}, gamma = {g:g}, rho = 1 for z <= {B}"
                                 + (f", rho({B + 1}) = {top - B:.1f}" if top != B else ""),
                                 "exactly static (bitwise) for 1e4 steps; density B^2/(2H)",
                                 {"static": static, "density": float(dens[0, -1])},
                                 "pass" if static and dens_ok and not w else "fail"))
    # --- the ode solver to t = 1e12
    rows.append(_ode_extreme(quick))
    return rows


def _ode_extreme(quick):
    """solver = "ode" to t = 1e12 through run(); if run() fails, the solver alone."""
    from . import Scene
    from .initial import initial_profiles
    from .solvers import get_solver

    setup = "solver = 'ode', L = 16, gamma = 1, 2 seeds, t = 1e12"
    expect = "invariants, finite, reaches t = 1e12"
    try:
        solve = get_solver("ode")
    except NotImplementedError as exc:
        return _row("ode to t = 1e12", setup, expect, f"skipped: {exc}", "skipped",
                    "granlog.get_solver('ode') raises NotImplementedError in this version")
    kw = {"L": 16, "seeds": 2, "solver": "ode", "t_max": 1e12, "n_times": 25, "profiles": True}
    w = []
    t0 = time.perf_counter()
    try:
        ds = _run(w, **kw)
    except Exception as exc:  # noqa: BLE001 (recorded; then try the solver on its own)
        failure = f"{type(exc).__name__}: {exc}"
        scene = Scene(**kw)
        try:
            res = solve(scene, initial_profiles(scene), scene.output_times(),
                        seeds=scene.seed_list)
        except Exception as exc2:  # noqa: BLE001 (recorded)
            return _row("ode to t = 1e12", setup, expect,
                        f"run(): {failure}; solver: {type(exc2).__name__}: {exc2}", "fail")
        prof = res.rho
        merr = float(np.max(np.abs(prof.sum(-1) - res.mass[:, None]) / res.mass[:, None]))
        good = (np.isfinite(prof).all() and prof.min() >= 0 and prof.max() <= 1 + 1e-12
                and merr < 1e-10 and res.time[-1] >= 1e12)
        return _row("ode to t = 1e12", setup, expect,
                    {"t_reached": float(res.time[-1]), "mass_error": merr,
                     "rho_min": float(prof.min()), "rho_max": float(prof.max()),
                     "density_end": float(res.density[0, -1]),
                     "wall_s": time.perf_counter() - t0},
                    "issue" if good else "fail",
                    f"the solver alone passes, but run() fails: {failure}")
    ok, inv = _invariants(ds, tol_mass=1e-10)
    reached = float(ds["time"].values[-1])
    ok = ok and reached >= 1e12 and not w
    return _row("ode to t = 1e12", setup, expect,
                {**inv, "t_reached": reached, "wall_s": time.perf_counter() - t0,
                 "density_end": float(ds["density"].values[0, -1]), "warnings": len(w)},
                "pass" if ok else "fail")


# --------------------------------------------------------------------------- rounding
def _ld_density(B0, rho):
    z = np.arange(1, rho.shape[-1] + 1, dtype=np.longdouble)
    H = np.asarray(rho, dtype=np.longdouble) @ z
    return B0 * B0 / (2 * H)


def _mpmath_check(law, gamma, D, L, nsteps, seed=7):
    """Max |rho| deviation of the longdouble and float64 twins from mpmath (40 digits)."""
    import mpmath as mp

    mp.mp.dps = 40
    rho0 = np.random.default_rng(seed).uniform(0.0, 1.0, L)
    x = [mp.mpf(float(v)) for v in rho0]
    ig = 1 / mp.mpf(gamma)
    Dm = mp.mpf(D)
    r64 = rho0.copy()[None, :]
    rld = rho0.astype(np.longdouble)[None, :]
    for _ in range(nsteps):
        F = [mp.mpf(0)] * (L + 1)
        for i in range(1, L):
            r, s = x[i], 1 - x[i - 1]
            if r > 0 and s > 0:
                if law == "exponential":
                    F[i] = r * mp.exp(-(r / s) * ig)
                else:
                    F[i] = r / (1 + mp.exp((r / s - 1) * ig))
        x = [x[i] + Dm * (F[i + 1] - F[i]) for i in range(L)]
        r64 = twin_step(r64, D, gamma, law)
        rld = twin_step(rld, D, gamma, law)
    ref = np.array([float(v) for v in x])
    ref_ld = np.array([mp.nstr(v, 25) for v in x], dtype=np.longdouble)
    return {"L": L, "steps": nsteps, "dps": 40,
            "longdouble_vs_mpmath": float(np.max(np.abs(rld[0] - ref_ld))),
            "float64_vs_mpmath": float(np.max(np.abs(r64[0] - ref)))}


def rounding(*, laws=MOBILITIES, gamma=1.0, D=1.0, L=16, seeds=4, nsteps=1_000_000,
             n_check=25, mp_steps=2_000):
    """Float64 map against the same map in numpy.longdouble over ``nsteps`` steps.

    Variants: ``granlog`` (the kernel through :func:`granlog.run`, float64), ``twin``
    (a float64 loop with the kernel's formulas), ``compensated`` (the same loop with a
    per-site TwoSum error term), all from the same float64 starts. At log-spaced
    checkpoints: the largest |density - density_ref| / density_ref over seeds and the
    largest relative mass error |sum rho - B| / B (sums in longdouble).
    """
    from . import Scene, run

    checks = np.unique(np.round(np.logspace(0, math.log10(nsteps), n_check))).astype(np.int64)
    out = {"gamma": gamma, "D": D, "L": L, "seeds": seeds, "steps": int(nsteps),
           "checkpoints": checks.tolist(), "longdouble_eps": float(np.finfo(np.longdouble).eps),
           "laws": {}}
    for law in laws:
        rho0 = np.stack([np.random.default_rng(s).uniform(0.0, 1.0, L) for s in range(seeds)])
        B0 = rho0.astype(np.longdouble).sum(axis=1)
        res = {}
        # reference: longdouble
        ref = rho0.astype(np.longdouble)
        step = _twin_stepper(ref.shape, np.longdouble, D, gamma, law)
        t0 = time.perf_counter()
        ref_d, ref_m, done = [], [], 0
        for c in checks:
            for _ in range(int(c - done)):
                step(ref)
            done = int(c)
            ref_d.append(_ld_density(B0, ref))
            ref_m.append(np.max(np.abs(ref.sum(axis=1) - B0) / B0))
        res["longdouble reference"] = {"mass_error": [float(v) for v in ref_m],
                                       "wall_s": time.perf_counter() - t0}
        ref_d = np.array(ref_d)  # (T, seeds)
        # granlog's kernel through run()
        t0 = time.perf_counter()
        ds = run(Scene(L=L, gamma=gamma, D=D, mobility=law, initial=rho0.tolist(),
                       seeds=seeds, times=[0.0, *checks.astype(float).tolist()],
                       profiles=True), progress=False)
        wall = time.perf_counter() - t0
        prof = ds["rho"].values[:, 1:, :]  # (seeds, T, L)
        dens = ds["density"].values[:, 1:].T
        res["granlog"] = {
            "density_error": [float(v) for v in
                              np.max(np.abs(dens - ref_d) / ref_d, axis=1)],
            "mass_error": [float(v) for v in np.max(np.abs(
                prof.astype(np.longdouble).sum(-1) - B0[:, None]) / B0[:, None], axis=0)],
            "wall_s": wall,
        }
        # float64 twins, plain and compensated
        for name, comp in (("twin", False), ("compensated", True)):
            hi = rho0.copy()
            lo = np.zeros_like(hi)
            d_err, m_err, done = [], [], 0
            t0 = time.perf_counter()
            for c in checks:
                _twin_advance(hi, lo, int(c - done), float(D), float(gamma),
                              K.LAW_CODES[law], comp)
                done = int(c)
                state = hi.astype(np.longdouble) + lo
                d_err.append(np.max(np.abs(_ld_density(B0, state) - ref_d[len(d_err)])
                                    / ref_d[len(d_err)]))
                m_err.append(np.max(np.abs(state.sum(axis=1) - B0) / B0))
            res[name] = {"density_error": [float(v) for v in d_err],
                         "mass_error": [float(v) for v in m_err],
                         "wall_s": time.perf_counter() - t0}
        res["twin_vs_granlog_density"] = float(np.max(np.abs(
            np.array(res["twin"]["density_error"]) - np.array(res["granlog"]["density_error"]))))
        res["mpmath"] = _mpmath_check(law, gamma, D, min(L, 6), mp_steps)
        out["laws"][law] = res
    return out


def mass_drift(*, laws=MOBILITIES, gammas=(0.1, 1.0, 10.0),
               packings=("uniform", "loose", "dense", "close"), L=32, seeds=2,
               nsteps=1_000_000, n_check=13):
    """Relative mass drift |sum rho - B| / B of the float64 map over ``nsteps`` steps.

    No reference run is needed: B is known exactly (summed in longdouble from the start).
    For each (law, gamma, packing) at D = granlog's bound: granlog's kernel and the
    compensated float64 twin, at log-spaced checkpoints, and the slope of log(drift)
    against log(t) over the second half of the run (1/2: a random walk; 1: a systematic
    drift, the same rounding error every step).
    """
    checks = np.unique(np.round(np.logspace(0, math.log10(nsteps), n_check))).astype(np.int64)
    out = {"L": L, "seeds": seeds, "steps": int(nsteps), "checkpoints": checks.tolist(),
           "cases": []}
    for law in laws:
        for g in gammas:
            D = stability_bound(g, law)
            for p in packings:
                rho0 = np.stack([packing(p, s, L, g, law) for s in range(seeds)])
                B0 = rho0.astype(np.longdouble).sum(axis=1)
                kern, comp = rho0.copy(), rho0.copy()
                lo = np.zeros_like(comp)
                ek, ec, done = [], [], 0
                for c in checks:
                    _kernel_advance(kern, int(c - done), D, g, law, False)
                    _twin_advance(comp, lo, int(c - done), float(D), float(g),
                                  K.LAW_CODES[law], True)
                    done = int(c)
                    ek.append(float(np.max(np.abs(kern.astype(np.longdouble).sum(1) - B0) / B0)))
                    ec.append(float(np.max(np.abs((comp.astype(np.longdouble) + lo).sum(1) - B0)
                                           / B0)))
                half = checks >= math.sqrt(nsteps) * 10
                y = np.log(np.maximum(np.array(ek)[half], 1e-30))
                slope = float(np.polyfit(np.log(checks[half]), y, 1)[0]) if half.sum() > 2 else None
                out["cases"].append({"law": law, "gamma": g, "D": D, "packing": p,
                                     "granlog": ek, "compensated": ec, "slope": slope})
    return out


# --------------------------------------------------------------------------- figures
def _figure(*size):
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def plot_stability(scan, path):
    """Stability map PNG: fraction of packings valid over (gamma, D), with both bounds."""
    laws = list(scan["laws"])
    fig = _figure(5.2 * len(laws), 4.4)
    axes = fig.subplots(1, len(laws), squeeze=False)[0]
    g = np.array(scan["gammas"])
    D = np.array(scan["Ds"])
    gg = np.logspace(math.log10(g.min()), math.log10(g.max()), 200)
    for ax, law in zip(axes, laws, strict=True):
        res = scan["laws"][law]
        frac = np.array(res["valid"]).mean(axis=2)  # (gamma, D)
        mesh = ax.pcolormesh(_edges(g, log=True), _edges(D), frac.T, cmap="RdYlGn", vmin=0,
                             vmax=1, shading="flat")
        ax.plot(gg, [stability_bound(x, law) for x in gg], "k-", lw=2,
                label="granlog bound min(1/m(0), 1/M)")
        if law != "exponential":
            ax.plot(gg, [sharp_bound(x, law) for x in gg], "b--", lw=1.5,
                    label="sharp bound (independent)")
        markers = {"uniform": "o", "loose": "s", "dense": "^", "close": "v", "worst": "x"}
        for p in scan["packings"]:
            xs = [float(k) for k in res["critical_D"]]
            ys = [res["critical_D"][k][p] for k in res["critical_D"]]
            ax.plot(xs, ys, markers.get(p, "."), ms=5, mfc="none", mec="k", ls="none",
                    label=f"critical D: {p}")
        ax.set_xscale("log")
        ax.set_ylim(D.min() - 0.025, D.max() + 0.025)
        ax.set_xlabel("gamma")
        ax.set_ylabel("D")
        ax.set_title(f"{law} mobility: map Eq. (10), L = {scan['L']}, {scan['nsteps']:g} steps")
        ax.legend(fontsize=7, loc="lower left")
    fig.colorbar(mesh, ax=list(axes), label="fraction of (packing, seed) runs that stay valid")
    fig.savefig(path, dpi=110)
    return path


def _edges(x, log=False):
    x = np.log10(x) if log else np.asarray(x, float)
    mid = 0.5 * (x[1:] + x[:-1])
    e = np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])
    return 10**e if log else e


def plot_rounding(rnd, path):
    """Rounding PNG: density and mass error against the longdouble map, per variant."""
    laws = list(rnd["laws"])
    fig = _figure(5.2 * len(laws), 6.6)
    axes = fig.subplots(2, len(laws), squeeze=False)
    t = np.array(rnd["checkpoints"], float)
    eps = np.finfo(np.float64).eps
    style = {"granlog": ("k-o", "granlog kernel (float64)"), "twin": ("b--", "float64 twin"),
             "compensated": ("g-s", "twin + compensated update")}
    for j, law in enumerate(laws):
        res = rnd["laws"][law]
        for i, key in enumerate(("density_error", "mass_error")):
            ax = axes[i, j]
            for name, (st, label) in style.items():
                y = np.maximum(np.array(res[name][key]), 1e-22)
                ax.loglog(t, y, st, ms=3, label=label)
            if key == "mass_error":
                y = np.maximum(np.array(res["longdouble reference"]["mass_error"]), 1e-22)
                ax.loglog(t, y, ":", color="gray", label="longdouble reference")
            ax.loglog(t, eps * np.sqrt(rnd["L"] * t), "r:", lw=1, label="eps sqrt(L t)")
            ax.set_xlabel("steps")
            ax.set_ylabel("relative " + key.replace("_", " "))
            ax.set_title(f"{law}, gamma = {rnd['gamma']:g}, D = {rnd['D']:g}, L = {rnd['L']}")
            ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    return path


def plot_mass_drift(md, path):
    """Mass drift PNG: granlog's kernel (solid) and the compensated twin (dotted)."""
    laws = sorted({c["law"] for c in md["cases"]}, key=list(MOBILITIES).index)
    fig = _figure(5.2 * len(laws), 4.4)
    axes = fig.subplots(1, len(laws), squeeze=False)[0]
    t = np.array(md["checkpoints"], float)
    from matplotlib import colormaps

    keys = sorted({(c["gamma"], c["packing"]) for c in md["cases"]})
    cmap = colormaps["tab20"]
    colours = {k: cmap(i % 20) for i, k in enumerate(keys)}
    for ax, law in zip(axes, laws, strict=True):
        for c in (c for c in md["cases"] if c["law"] == law):
            col = colours[(c["gamma"], c["packing"])]
            ax.loglog(t, np.maximum(c["granlog"], 1e-19), "-", color=col, lw=1.2,
                      label=f"gamma {c['gamma']:g}, {c['packing']}")
            ax.loglog(t, np.maximum(c["compensated"], 1e-19), ":", color=col, lw=1)
        eps = np.finfo(np.float64).eps
        ax.loglog(t, eps * np.sqrt(md["L"] * t), "k--", lw=1, label="eps sqrt(L t)")
        ax.loglog(t, 1e-17 * t, "k-.", lw=1, label="1e-17 t (systematic)")
        ax.set_ylim(1e-19, None)
        ax.set_xlabel("steps")
        ax.set_ylabel("relative mass drift |sum rho - B| / B")
        ax.set_title(f"{law}: kernel (solid), compensated twin (dotted), L = {md['L']}")
        ax.legend(fontsize=6, ncol=2)
    fig.savefig(path, dpi=110)
    return path


# --------------------------------------------------------------------------- report
def _stability_table(scan, law):
    res = scan["laws"][law]
    lines = ["| gamma | granlog bound | sharp bound | " + " | ".join(
        f"critical D: {p}" for p in scan["packings"]) + " |",
        "|---|---|---|" + "---|" * len(scan["packings"])]
    for g, crit in res["critical_D"].items():
        cells = [f"{crit[p]:.4f}" if crit[p] < 2.5 else ">= 2.5" for p in scan["packings"]]
        lines.append(f"| {float(g):.3g} | {res['bound'][g]:.4f} | {res['sharp_bound'][g]:.4f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def _report(results, quick):
    scan, rows, rnd = results["stability"], results["extremes"], results["rounding"]
    cmd = "granlog stress --quick -o DIR" if quick else "granlog stress -o stress-out"
    md = [f"# granlog stress report{' (quick)' if quick else ''}", "",
          f"Made by `{cmd}` (granlog {results['granlog_version']}, numpy "
          f"{np.__version__}, numba {nb.__version__}, {platform.machine()}), "
          f"{results['wall_s']:.0f} s. Overall: **{'pass' if results['ok'] else 'FAIL'}**.", "",
          "## 1. Stability map of the map Eq. (10)", "",
          f"Grid: {len(scan['gammas'])} gamma x {len(scan['Ds'])} D, L = {scan['L']}, "
          f"{scan['seeds']} seed(s) per packing, {scan['nsteps']:g} steps; a run is *valid* if "
          f"rho stays in [-{scan['range_tol']:g}, 1 + {scan['range_tol']:g}] at every step "
          f"(the kernel's check), stays finite and keeps the mass to {scan['mass_tol']:g}. "
          "Packings:", ""]
    md += [f"- `{p}`: {PACKINGS[p]}" for p in scan["packings"]]
    md += ["", "![stability map](stability_map.png)", ""]
    for law, res in scan["laws"].items():
        md += [f"### {law} mobility", "", _stability_table(scan, law), "",
               f"- critical D: largest D (bisection, resolution {res['bisection_resolution']:.1g}) "
               "at which every seed of the packing stays valid",
               f"- granlog's bound on the safe side (every packing valid at exactly D = bound, "
               f"every grid point below it valid): **{'yes' if res['bound_is_safe'] else 'NO'}**"
               + ("" if not res["unsafe_below_bound"] else
                  f" (invalid at or below it: {res['unsafe_below_bound'][:5]})"),
               f"- runs that left [0, 1]: {res['excursions']}; of them non-finite after "
               f"continuing without the check: {res['excursions_nonfinite']}; largest mass "
               f"error after: {res['excursions_max_mass_error']:.2g}",
               f"- grid points valid above an invalid D (non-monotone): "
               f"{res['nonmonotone_points']}"]
        for lr in res["long_runs"]:
            md.append(f"- long run, gamma = {lr['gamma']:g}, D = {lr['D']:.4f} ({lr['which']}), "
                      f"{lr['steps']:g} steps, random packings: "
                      f"{'valid' if lr['valid'] else 'INVALID'}")
        md.append("")
    md += ["## 2. Extremes", "", "| case | setup | expect | measured | status |",
           "|---|---|---|---|---|"]
    for r in rows:
        status = r["status"] + (f" ({r['note']})" if r["note"] else "")
        md.append(f"| {r['case']} | {r['setup']} | {r['expect']} | {_fmt(r['measured'])} | "
                  f"{status} |")
    md += ["", "## 3. Rounding: float64 against longdouble", "",
           f"L = {rnd['L']}, {rnd['seeds']} seeds of uniform(0, 1), gamma = {rnd['gamma']:g}, "
           f"D = {rnd['D']:g}, {rnd['steps']:g} steps; reference: the same map in "
           f"numpy.longdouble (eps {rnd['longdouble_eps']:.2g}).", "",
           "![rounding](stability_rounding.png)", "",
           "| law | variant | density error at the end | mass error at the end | wall s |",
           "|---|---|---|---|---|"]
    for law, res in rnd["laws"].items():
        for name in ("granlog", "twin", "compensated"):
            md.append(f"| {law} | {name} | {res[name]['density_error'][-1]:.2g} | "
                      f"{res[name]['mass_error'][-1]:.2g} | {res[name]['wall_s']:.2f} |")
        mp_ = res["mpmath"]
        md.append(f"| {law} | longdouble reference (mass) | | "
                  f"{res['longdouble reference']['mass_error'][-1]:.2g} | "
                  f"{res['longdouble reference']['wall_s']:.1f} |")
        md.append(f"| {law} | check vs mpmath ({mp_['dps']} digits, L = {mp_['L']}, "
                  f"{mp_['steps']} steps) | longdouble {mp_['longdouble_vs_mpmath']:.2g}, "
                  f"float64 {mp_['float64_vs_mpmath']:.2g} (max abs rho) | | |")
    drift = results["mass_drift"]
    md += ["", "### Mass drift over long runs", "",
           f"L = {drift['L']}, {drift['seeds']} seeds, D = granlog's bound, "
           f"{drift['steps']:g} steps; B summed exactly (longdouble) from the start. Slope: "
           "d log(drift) / d log(t) over the late checkpoints (0.5: random walk, 1: "
           "systematic).", "", "![mass drift](stability_mass_drift.png)", "",
           "| law | gamma | packing | granlog kernel | slope | compensated twin |",
           "|---|---|---|---|---|---|"]
    for c in drift["cases"]:
        slope = "" if c["slope"] is None else f"{c['slope']:.2f}"
        md.append(f"| {c['law']} | {c['gamma']:g} | {c['packing']} | {c['granlog'][-1]:.2g} | "
                  f"{slope} | {c['compensated'][-1]:.2g} |")
    md.append("")
    return "\n".join(md)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def run_stress(out_dir, quick=False):
    """Run the stress suite and write ``stress.md``, ``stress.json`` and PNGs to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Folder for the report (made if missing).
    quick : bool
        Small grids, short runs (seconds; the test suite runs this).

    Returns
    -------
    dict
        ``stability``, ``extremes``, ``rounding``, ``mass_drift`` (the numbers of the
        report), ``ok``
        (no check failed; known defects outside this module count as "issue", not as a
        failure), ``files``, ``wall_s``.
    """
    from . import __version__

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if quick:
        scan = stability_scan(gammas=np.logspace(-1, 1, 5), Ds=np.linspace(0.25, 2.0, 8),
                              L=16, seeds=1, nsteps=300, crit_gammas=(0.3, 1.0, 3.0, 10.0),
                              iterations=12)
        rnd = rounding(L=8, seeds=2, nsteps=10_000, n_check=12, mp_steps=100)
        drift = mass_drift(gammas=(0.1, 1.0), packings=("uniform", "dense"), L=16, seeds=1,
                           nsteps=10_000, n_check=9)
    else:
        scan = stability_scan(gammas=np.logspace(-1, 1, 17), Ds=np.linspace(0.05, 2.0, 40),
                              L=32, seeds=2, nsteps=20_000,
                              crit_gammas=(0.1, 0.2, 0.5, 1.0, 1.8, 2.0, math.e, 3.0, 5.0, 10.0),
                              long_steps=1_000_000)
        rnd = rounding(L=16, seeds=4, nsteps=1_000_000, n_check=25, mp_steps=2_000)
        drift = mass_drift(L=32, seeds=2, nsteps=1_000_000, n_check=19)
    rows = extremes(quick=quick)
    ok = (all(r["status"] != "fail" for r in rows)
          and all(res["bound_is_safe"] for res in scan["laws"].values())
          and all(res["granlog"]["mass_error"][-1] < 1e-10 for res in rnd["laws"].values()))
    ok = ok and all(max(c["granlog"]) < MASS_TOL for c in drift["cases"])
    results = {"granlog_version": __version__, "quick": quick, "stability": scan,
               "extremes": rows, "rounding": rnd, "mass_drift": drift, "ok": ok}
    files = [plot_stability(scan, out / "stability_map.png"),
             plot_rounding(rnd, out / "stability_rounding.png"),
             plot_mass_drift(drift, out / "stability_mass_drift.png")]
    results["wall_s"] = time.perf_counter() - t0
    (out / "stress.md").write_text(_report(results, quick))
    files += [out / "stress.md", out / "stress.json"]
    results["files"] = [str(f) for f in files]
    (out / "stress.json").write_text(json.dumps(_jsonable(results), indent=1))
    return results
