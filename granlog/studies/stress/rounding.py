"""Rounding: the float64 map against the same map in extended precision, and mass drift.

:func:`rounding` runs granlog's float64 kernel (through :func:`granlog.api.run`), a
float64 twin and a float64 twin with per-site compensated (TwoSum) updates against the
same map in ``numpy.longdouble`` (checked against mpmath, :func:`mpmath_check`), and
:func:`mass_drift` measures the drift of the mass B over long runs in several settings.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...api import run
from ...kernels import map as K
from ...mobility import MOBILITIES, stability_bound
from ...scene import Scene
from .bounds import packing
from .scan import kernel_advance
from .twin import twin_advance, twin_step, twin_stepper

__all__ = ["mpmath_check", "rounding", "mass_drift"]


def _ld_density(B0: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """density = B^2 / (2 H) in longdouble."""
    z = np.arange(1, rho.shape[-1] + 1, dtype=np.longdouble)
    H = np.asarray(rho, dtype=np.longdouble) @ z
    return B0 * B0 / (2 * H)


def mpmath_check(law: str, gamma: float, D: float, L: int, nsteps: int, seed: int = 7
                 ) -> dict[str, Any]:
    """Largest |rho| deviation of the longdouble and float64 twins from mpmath (40 digits).

    Parameters
    ----------
    law : {"exponential", "fermi"}
        Mobility law.
    gamma, D : float
        Tapping parameter and rate constant.
    L, nsteps : int
        Sites and steps (the mpmath map is slow: keep both small).
    seed : int
        Seed of the uniform(0, 1) start.

    Returns
    -------
    dict
        ``L``, ``steps``, ``dps``, ``longdouble_vs_mpmath``, ``float64_vs_mpmath``.
    """
    import mpmath as mp  # a test extra: loaded only for this check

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


def rounding(*, laws: Sequence[str] = MOBILITIES, gamma: float = 1.0, D: float = 1.0,
             L: int = 16, seeds: int = 4, nsteps: int = 1_000_000, n_check: int = 25,
             mp_steps: int = 2_000) -> dict[str, Any]:
    """Float64 map against the same map in numpy.longdouble over ``nsteps`` steps.

    Variants: ``granlog`` (the kernel through :func:`granlog.api.run`, float64),
    ``twin`` (:func:`~granlog.studies.stress.twin.twin_advance`, a float64 loop with the
    kernel's formulas), ``compensated`` (the same loop with a per-site TwoSum error
    term), all from the same float64 starts; the reference is
    :func:`~granlog.studies.stress.twin.twin_stepper` in longdouble, itself checked
    against mpmath (:func:`mpmath_check`). At log-spaced checkpoints: the largest
    |density - density_ref| / density_ref over seeds and the largest relative mass error
    |sum rho - B| / B (sums in longdouble).

    Parameters
    ----------
    laws : sequence of str
        Mobility laws.
    gamma, D : float
        Tapping parameter and rate constant.
    L, seeds, nsteps : int
        Sites, seeds (uniform(0, 1) starts) and steps.
    n_check : int
        Log-spaced checkpoints (fewer when they round to the same step).
    mp_steps : int
        Steps of the mpmath check (on min(L, 6) sites).

    Returns
    -------
    dict
        JSON-ready: the setting, ``checkpoints``, and per law the errors and wall times
        of each variant and the mpmath check.
    """
    checks = np.unique(np.round(np.logspace(0, math.log10(nsteps), n_check))).astype(np.int64)
    out: dict[str, Any] = {
        "gamma": gamma, "D": D, "L": L, "seeds": seeds, "steps": int(nsteps),
        "checkpoints": checks.tolist(), "longdouble_eps": float(np.finfo(np.longdouble).eps),
        "laws": {}}
    for law in laws:
        rho0 = np.stack([np.random.default_rng(s).uniform(0.0, 1.0, L) for s in range(seeds)])
        B0 = rho0.astype(np.longdouble).sum(axis=1)
        res: dict[str, Any] = {}
        # reference: longdouble
        ref = rho0.astype(np.longdouble)
        step = twin_stepper(ref.shape, np.longdouble, D, gamma, law)
        t0 = time.perf_counter()
        ref_dl: list[np.ndarray] = []
        ref_m: list[Any] = []
        done = 0
        for c in checks:
            for _ in range(int(c - done)):
                step(ref)
            done = int(c)
            ref_dl.append(_ld_density(B0, ref))
            ref_m.append(np.max(np.abs(ref.sum(axis=1) - B0) / B0))
        res["longdouble reference"] = {"mass_error": [float(v) for v in ref_m],
                                       "wall_s": time.perf_counter() - t0}
        ref_d = np.array(ref_dl)  # (T, seeds)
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
            d_err: list[Any] = []
            m_err: list[Any] = []
            done = 0
            t0 = time.perf_counter()
            for c in checks:
                twin_advance(hi, lo, int(c - done), float(D), float(gamma),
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
        res["mpmath"] = mpmath_check(law, gamma, D, min(L, 6), mp_steps)
        out["laws"][law] = res
    return out


def mass_drift(*, laws: Sequence[str] = MOBILITIES,
               gammas: Sequence[float] = (0.1, 1.0, 10.0),
               packings: Sequence[str] = ("uniform", "loose", "dense", "close"),
               L: int = 32, seeds: int = 2, nsteps: int = 1_000_000, n_check: int = 13
               ) -> dict[str, Any]:
    """Relative mass drift |sum rho - B| / B of the float64 map over ``nsteps`` steps.

    No reference run is needed: B is known exactly (summed in longdouble from the start).
    For each (law, gamma, packing) at D = granlog's bound: granlog's kernel and the
    compensated float64 twin, at log-spaced checkpoints, and the slope of log(drift)
    against log(t) over the checkpoints at or beyond 10 sqrt(nsteps) (1/2: a random
    walk; 1: a systematic drift, the same rounding error every step).

    Parameters
    ----------
    laws : sequence of str
        Mobility laws.
    gammas : sequence of float
        Tapping parameters.
    packings : sequence of str
        Keys of :data:`~granlog.studies.stress.bounds.PACKINGS`.
    L, seeds, nsteps : int
        Sites, seeds per packing and steps.
    n_check : int
        Log-spaced checkpoints.

    Returns
    -------
    dict
        JSON-ready: the setting, ``checkpoints`` and ``cases`` (per law, gamma and
        packing: the drift of the kernel (``granlog``) and of the compensated twin at
        each checkpoint, and the ``slope``, None with fewer than three late checkpoints).
    """
    checks = np.unique(np.round(np.logspace(0, math.log10(nsteps), n_check))).astype(np.int64)
    out: dict[str, Any] = {"L": L, "seeds": seeds, "steps": int(nsteps),
                           "checkpoints": checks.tolist(), "cases": []}
    for law in laws:
        for g in gammas:
            D = stability_bound(g, law)
            for p in packings:
                rho0 = np.stack([packing(p, s, L, g, law) for s in range(seeds)])
                B0 = rho0.astype(np.longdouble).sum(axis=1)
                kern, comp = rho0.copy(), rho0.copy()
                lo = np.zeros_like(comp)
                ek: list[float] = []
                ec: list[float] = []
                done = 0
                for c in checks:
                    kernel_advance(kern, int(c - done), D, g, law, False)
                    twin_advance(comp, lo, int(c - done), float(D), float(g),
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
