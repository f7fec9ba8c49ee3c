"""Study 1: FiPy (dz = 1) against the tight solve of Eq. (9), and its order in dt."""

from __future__ import annotations

import time as _time

import numpy as np

from .config import initial_profile, log_times
from .fipy_model import (
    DEFAULT_TOL,
    SWEEP_TOL,
    Column,
    FipyFailure,
    refine_schedule,
    solve_fipy_columns,
)
from .reference import solve_reference
from .results import Check, Section, Table

__all__ = ["run_fipy_study", "fipy_name", "ref_name", "FIPY_TOL_DENSITY", "ORDER_RANGE"]

#: Asserted: max_t |rho_bar_FiPy - rho_bar_Eq.(9)| at dz = 1 with the default control.
FIPY_TOL_DENSITY = 1e-4
#: Asserted: observed order in dt (between the default steps and twice them).
ORDER_RANGE = (0.8, 1.25)


def _fmt(x, spec=".3g"):
    return "n/a" if x is None or not np.isfinite(x) else format(x, spec)


def fipy_name(L, law):
    """Label of the FiPy (dz = 1) curve of a scene."""
    return f"fipy dz=1 L={L} ({law})"


def ref_name(L, law):
    """Label of the Eq. (9) reference curve of a scene."""
    return f"reference L={L} ({law})"


def _scene(cfg, L, laws, t_max, sec, rows, notes):
    """One scene of study 1: the laws as the columns of one FiPy solve against Eq. (9).

    Appends the table rows, the note and the checks; returns what the dt study of the
    first scene needs, ``(L, laws, times, refs, cols, info)``, or None when FiPy failed.
    """
    laws = tuple(laws)
    rho0 = initial_profile(L, cfg.seed, cfg.low, cfg.high)
    times = log_times(t_max, 4 * cfg.per_decade, extra=(0.1, 0.3))
    refs = {law: solve_reference(rho0, times, gamma=cfg.gamma, D=cfg.D, law=law,
                                 method="Radau" if L <= 128 else "BDF",
                                 name=ref_name(L, law)) for law in laws}
    cols = [Column(rho0, gamma=cfg.gamma, D=cfg.D, law=law, name=fipy_name(L, law))
            for law in laws]
    try:
        fipy = solve_fipy_columns(cols, times, tol=DEFAULT_TOL)
    except FipyFailure as exc:
        sec.checks.append(Check(name=f"FiPy dz=1 L={L} runs", value=np.nan,
                                tolerance="runs", passed=False, note=str(exc)))
        return None
    info = fipy[0].info
    for law, f in zip(laws, fipy, strict=True):
        ref = refs[law]
        err = np.abs(f.density - ref.density)
        k = int(np.argmax(err))
        same_b = float(np.mean(f.interface == ref.interface))
        rows.append([f"{L}", law, _fmt(err.max()), _fmt(times[k], "g"), f"{same_b:.0%}",
                     _fmt(np.max(np.abs(f.rho - ref.rho))), _fmt(f.mass_drift()),
                     f"{t_max:g}"])
        sec.checks.append(Check(
            name=f"FiPy dz=1 vs Eq. (9), density, L={L}, {law}", value=float(err.max()),
            tolerance=f"<= {FIPY_TOL_DENSITY:g}",
            passed=bool(err.max() <= FIPY_TOL_DENSITY),
            note=f"{times.size} times in [0, {t_max:g}], default step control "
                 f"(tol = {DEFAULT_TOL:g})"))
        sec.curves[ref.name] = ref
        sec.curves[f.name] = f
    notes.append(f"L = {L}: one FiPy solve ({info['columns']} column(s), "
                 f"{info['cells']} cells), {info['steps']} steps, {info['sweeps']} "
                 f"sweeps, {info['rejected']} rejected, largest final residual "
                 f"{info['worst_residual']:.2g}, densities in [{info['min_rho']:.3g}, "
                 f"{info['max_rho']:.6g}], {info['seconds']:.0f} s")
    return L, laws, times, refs, cols, info


def _replays(cols, sched, times_o, sec):
    """The accepted steps replayed with pairs and quadruples merged (2 dt, 4 dt).

    Returns
    -------
    (dict, dict, str or None)
        factor -> densities of the columns (factor 1 not included), factor -> number of
        steps, and the reason when a replay failed (the later ones are not run).
    """
    runs, steps = {}, {}
    for factor in (2, 4):
        sch = refine_schedule(sched, times_o, 1.0 / factor)
        try:
            out = solve_fipy_columns(cols, times_o, schedule=sch, keep_profiles=False)
        except FipyFailure as exc:
            return runs, steps, f"{factor} dt: {exc}"
        runs[factor] = [c.density for c in out]
        steps[factor] = int(sch.size)
        for c in out:
            c.name = f"{c.name} {factor}dt"
            sec.curves[c.name] = c
    return runs, steps, None


def _dt_order(cfg, first, sec):
    """Convergence in dt on the first scene: observed order and Richardson, a table."""
    L, laws, times, refs, cols, info = first
    t_o = min(cfg.fipy_order_t_max, times[-1])
    sel = times <= t_o
    times_o = times[sel]
    sched = info["schedule"]
    sched = sched[sched <= t_o]
    runs = {1: [sec.curves[c.name].density[sel] for c in cols]}
    steps = {1: int(sched.size)}
    more_runs, more_steps, failed = _replays(cols, sched, times_o, sec)
    runs.update(more_runs)
    steps.update(more_steps)
    order_rows = []
    orders = {}
    for j, law in enumerate(laws):
        ref_d = refs[law].density[sel]
        if failed is not None:
            sec.checks.append(Check(name=f"FiPy dz=1 observed order in dt, {law}",
                                    value=np.nan, tolerance="replays run", passed=False,
                                    note=failed))
            continue
        e = {f: float(np.max(np.abs(runs[f][j] - ref_d))) for f in runs}
        rich = float(np.max(np.abs(2 * runs[1][j] - runs[2][j] - ref_d)))
        p12 = float(np.log2(e[2] / e[1])) if e[1] > 0 else np.nan
        p24 = float(np.log2(e[4] / e[2])) if e[2] > 0 else np.nan
        orders[law] = (e, p12, p24, rich)
        order_rows.append([law, _fmt(e[1]), _fmt(e[2]), _fmt(e[4]), _fmt(p12, ".2f"),
                           _fmt(p24, ".2f"), _fmt(rich)])
        sec.checks.append(Check(
            name=f"FiPy dz=1 observed order in dt, L={L}, {law}", value=p12,
            tolerance=f"in [{ORDER_RANGE[0]}, {ORDER_RANGE[1]}]",
            passed=bool(ORDER_RANGE[0] <= p12 <= ORDER_RANGE[1]),
            note=f"log2(e(2dt)/e(dt)), max density error over t <= {t_o:g}"))
    sec.tables.append(Table(
        title=f"Convergence in dt (implicit Euler, L = {L}): the default steps replayed "
              "with pairs and quadruples merged",
        headers=["mobility", "e(dt)", "e(2dt)", "e(4dt)", "order dt/2dt", "order 2dt/4dt",
                 "e of 2 rho(dt) - rho(2dt)"],
        rows=order_rows,
        note=f"e = max over the {times_o.size} output times t <= {t_o:g} of |rho_bar - "
             f"rho_bar(Eq. (9))|; {', '.join(str(v) for v in steps.values())} steps."))
    sec.extra.update(times=times, times_o=times_o, runs=runs, orders=orders, laws=laws,
                     steps=steps, refs=refs, order_L=L)


def run_fipy_study(cfg):
    """FiPy at dz = 1 against :func:`granlog_validation.reference.solve_reference`.

    For each scene (L, laws, t_max) of ``cfg.fipy_scenes`` the laws are the columns of
    one FiPy solve; the largest density difference at every output time is asserted
    to be <= :data:`FIPY_TOL_DENSITY`. On the first scene the accepted step sequence
    restricted to ``cfg.fipy_order_t_max`` is replayed with pairs and quadruples of
    steps merged (2 dt, 4 dt): the observed order log2(e(2dt) / e(dt)) is asserted to
    lie in :data:`ORDER_RANGE`, and the Richardson combination 2 rho(dt) - rho(2 dt)
    shows that what is left is the O(dt) error of implicit Euler.

    Returns
    -------
    Section
    """
    t_start = _time.perf_counter()
    sec = Section(key="fipy", title="FiPy (dz = 1) against Eq. (9)")
    rows, notes = [], []
    first = None
    for L, laws, t_max in cfg.fipy_scenes:
        scene = _scene(cfg, L, laws, t_max, sec, rows, notes)
        if first is None and scene is not None:
            first = scene
    sec.tables.append(Table(
        title="FiPy (dz = 1, default step control) against the tight solve of Eq. (9)",
        headers=["L", "mobility", "max abs density diff", "at t", "same interface",
                 "max abs rho(z) diff", "FiPy mass drift", "up to t"],
        rows=rows,
        note="; ".join(notes) + f". Sweep tolerance {SWEEP_TOL:.0e} (residual of the "
             "implicit equations); reference: solve_ivp Radau (BDF for L > 128), rtol "
             "1e-10, atol 1e-14, exact sparse Jacobian."))
    if first is not None:
        _dt_order(cfg, first, sec)
    sec.seconds = _time.perf_counter() - t_start
    return sec
