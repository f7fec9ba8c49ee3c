"""Extremes: the corners of the scene space, each run through :func:`granlog.api.run`.

L = 2, 3 and 1e5; uniform starts (step 1 known exactly); close packing; an almost empty
column (refused below :data:`granlog.scene.MASS_MIN`); tiny and large gamma, up to the
ends of :data:`granlog.scene.GAMMA_RANGE`; the step profile of Eq. (11), which must be
exactly static; and ``solver = "ode"`` to t = 1e12. Each row says what is expected,
what was measured (:func:`invariants` and case-specific numbers) and "pass" or "fail".
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
import xarray as xr

from ...api import run
from ...errors import SceneError
from ...mobility import MOBILITIES, stability_bound
from ...scene import GAMMA_RANGE, MASS_MIN, Scene
from .twin import twin_fluxes, twin_step

__all__ = ["invariants", "extremes", "ode_extreme"]


def invariants(ds: xr.Dataset, *, tol_mass: float = 1e-12) -> tuple[bool, dict[str, Any]]:
    """Measured invariants of a run: finite, mass kept, 0 <= rho <= 1, H never rises.

    Parameters
    ----------
    ds : xarray.Dataset
        A run with profiles (or with ``rho_last`` only).
    tol_mass : float
        Largest relative mass error |sum rho - B| / B allowed (sums in longdouble).

    Returns
    -------
    (ok, measured) : (bool, dict)
        ``ok`` when every invariant holds; ``measured``: ``finite``, ``mass_error``,
        ``rho_min``, ``rho_max``, ``H_max_relative_rise``.
    """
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


def _run(caught: list[str], **kw: Any) -> xr.Dataset:
    """``run(Scene(**kw))``, appending the warnings it raised to ``caught``."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ds = run(Scene(**kw), progress=False)
    caught.extend(f"{x.category.__name__}: {x.message}" for x in w)
    return ds


def _row(case: str, setup: str, expect: str, measured: Any, status: str, note: str = ""
         ) -> dict[str, Any]:
    return {"case": case, "setup": setup, "expect": expect, "measured": measured,
            "status": status, "note": note}


def extremes(*, quick: bool = False) -> list[dict[str, Any]]:
    """Run the corner cases of the scene space through :func:`granlog.api.run`.

    Parameters
    ----------
    quick : bool
        Shorter runs (L = 2, 3 and L = 1e5).

    Returns
    -------
    list of dict
        One row per case: ``case``, ``setup``, ``expect``, ``measured``, ``status``
        ("pass" or "fail") and ``note``.
    """
    rows: list[dict[str, Any]] = []
    t_small = 1_000 if quick else 100_000
    # --- L = 2 and 3: invariants, and the first step of L = 2 against the formula
    for L in (2, 3):
        for law in MOBILITIES:
            w: list[str] = []
            ds = _run(w, L=L, mobility=law, seeds=4, t_max=t_small, n_times=30, profiles=True)
            ok, inv = invariants(ds)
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
    ok, inv = invariants(ds)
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
        ok, inv = invariants(ds)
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
        ok, inv = invariants(ds)
        expect = ("exactly static (every flux is 0: 1 - rho(z-1) = 0)" if delta == 0 else
                  "static in float64 when every increment is below half an ulp")
        frozen = moved == 0.0
        good = ok and not w and (frozen if delta <= 1e-2 else True)
        rows.append(_row("high -> 1", f"uniform({1 - delta:g}, 1), L = 64, gamma = 1, t = 1e4",
                         expect, {**inv, "max_change": moved, "anything_moved": not frozen},
                         "pass" if good else "fail"))
    # --- an almost empty column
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
        ok, inv = invariants(ds)
        B = ds["mass"].values
        H = ds["H"].values[:, -1]
        safe = B * (B / (2.0 * H))  # B^2 / (2 H) without squaring a tiny B
        got = ds["density"].values[:, -1]
        rel = float(np.max(np.abs(got - safe) / safe))
        rows.append(_row("almost empty", f"uniform(0, {high:g}), L = 64, gamma = 1, t = 1e4",
                         "invariants; density finite and right", {**inv, "density": float(got[0]),
                                                                   "density_rel_error": rel},
                         "pass" if ok and not w and rel <= 1e-12 else "fail"))
    # --- tiny and large gamma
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
            ok, inv = invariants(ds)
            prof = ds["rho"].values
            moved = int(np.sum(np.any(prof != prof[:, :1], axis=1)))
            rows.append(_row("gamma extreme", f"{law}, gamma = {g:g}, D = {D:.3g}, L = 32, "
                             "t = 1e4", "invariants, no warnings",
                             {**inv, "sites_that_moved": moved, "warnings": len(w)},
                             "pass" if ok and not w else "fail"))
    # --- the step profile of Eq. (11)
    L = 32
    for law in MOBILITIES:
        for g in (0.1, 1.0, 10.0):
            for top in (1, 16, 32, 16.3):
                full = int(top)
                init = np.zeros(L)
                init[:full] = 1.0
                if top != full:
                    init[full] = top - full
                w = []
                ds = _run(w, L=L, gamma=g, D=stability_bound(g, law), mobility=law,
                          initial=init.tolist(), t_max=10_000, n_times=10, profiles=True)
                prof = ds["rho"].values
                static = bool(np.all(prof == init))
                dens = ds["density"].values
                expect_d = float(np.sum(init)) ** 2 / (2.0 * float(np.arange(1, L + 1) @ init))
                dens_ok = bool(np.all(np.abs(dens - expect_d) <= 2e-16 * expect_d))
                rows.append(_row("step profile Eq. (11)",
                                 f"{law}, gamma = {g:g}, rho = 1 for z <= {full}"
                                 + (f", rho({full + 1}) = {top - full:.1f}"
                                    if top != full else ""),
                                 "exactly static (bitwise) for 1e4 steps; density B^2/(2H)",
                                 {"static": static, "density": float(dens[0, -1])},
                                 "pass" if static and dens_ok and not w else "fail"))
    # --- the ode solver to t = 1e12
    rows.append(ode_extreme())
    return rows


def ode_extreme() -> dict[str, Any]:
    """``solver = "ode"`` (the RODAS4 integrator of Eq. (9)) to t = 1e12 through run().

    Returns
    -------
    dict
        A row of :func:`extremes`: "pass" when the run reaches t = 1e12 with the
        invariants (mass to 1e-10) and no warning, else "fail" (with the error raised,
        if any).
    """
    setup = "solver = 'ode', L = 16, gamma = 1, 2 seeds, t = 1e12"
    expect = "invariants, finite, reaches t = 1e12"
    w: list[str] = []
    t0 = time.perf_counter()
    try:
        ds = _run(w, L=16, seeds=2, solver="ode", t_max=1e12, n_times=25, profiles=True)
    except Exception as exc:  # noqa: BLE001 (recorded, reported as a failure)
        return _row("ode to t = 1e12", setup, expect, f"{type(exc).__name__}: {exc}", "fail")
    ok, inv = invariants(ds, tol_mass=1e-10)
    reached = float(ds["time"].values[-1])
    ok = ok and reached >= 1e12 and not w
    return _row("ode to t = 1e12", setup, expect,
                {**inv, "t_reached": reached, "wall_s": time.perf_counter() - t0,
                 "density_end": float(ds["density"].values[0, -1]), "warnings": len(w)},
                "pass" if ok else "fail")
