"""Study 3: the continuum limit dz -> 0 (xi = dz, same physical height)."""

from __future__ import annotations

import time as _time

import numpy as np

from .config import initial_profile, log_times
from .continuum import grid_study, monotonicity, refine_initial, richardson
from .fipy_model import DEFAULT_TOL, Column, FipyFailure, solve_fipy_columns
from .results import Check, Section, Table

__all__ = ["run_continuum_study", "MIN_GRIDS"]

#: Asserted: number of grids of the continuum study.
MIN_GRIDS = 3


def _f(x, spec=".6f"):
    return "n/a" if x is None or not np.isfinite(x) else format(float(x), spec)


def _times_shown(times):
    """The whole decades and the last time."""
    return [t for t in times if t > 0 and (np.isclose(np.log10(t) % 1, 0) or t == times[-1])]


def _density_table(times, dzs, q, rd, lattice):
    """density(t) on each grid, its observed order and Richardson estimates."""
    rows = []
    for t in _times_shown(times):
        k = int(np.nonzero(times == t)[0][0])
        rows.append([f"{t:g}"] + [_f(x) for x in q[:, k]]
                    + [_f(rd["order"][k], ".2f"), _f(rd["estimate"][k]),
                       _f(rd["estimate_p1"][k]),
                       _f(lattice.density[k] - rd["estimate_p1"][k], ".2e"),
                       "yes" if rd["monotone"][k] else "no"])
    return Table(
        title="density(t) (cell-centre heights, H = sum (i - 1/2) dz rho_i dz) on each grid",
        headers=["t"] + [f"dz={d:g}" for d in dzs]
        + ["observed order", "Richardson (observed p)", "Richardson (p = 1)",
           "lattice - limit (p = 1)", "differences of one sign"],
        rows=rows,
        note="Observed order p = log2(|q(2h) - q(4h)| / |q(h) - q(2h)|) from the three "
             "finest grids; n/a where the differences change sign or vanish.")


def _interface_table(times, dzs, b, rb, v, rv):
    """The quantised and the sub-cell interface position on each grid, extrapolated."""
    brow = []
    for t in _times_shown(times):
        k = int(np.nonzero(times == t)[0][0])
        brow.append([f"{t:g}"] + [f"{x:g}" for x in b[:, k]] + [_f(rb["estimate_p1"][k], ".4g")]
                    + [_f(x, ".4f") for x in v[:, k]]
                    + [_f(rv["order"][k], ".2f"), _f(rv["estimate_p1"][k], ".4f")])
    return Table(
        title="interface position (physical height) on each grid",
        headers=["t"] + [f"b dz, dz={d:g}" for d in dzs] + ["Richardson (p = 1)"]
        + [f"sub-cell, dz={d:g}" for d in dzs] + ["observed order (sub-cell)",
                                                   "Richardson (sub-cell, p = 1)"],
        rows=brow,
        note="b dz is quantised to the grid (it moves in steps of dz), so its differences "
             "are not smooth in dz; the sub-cell position adds the partial filling of the "
             "top cell, (b - 1) dz + dz min(1, rho_b / rho_{b-1}).")


def _monotonicity_table(cfg, times, grids, dzs):
    """Where the two-point flux is not monotone, on each grid (t >= 100)."""
    mrows = []
    for c, dz in zip(grids, dzs, strict=True):
        m = monotonicity(c.rho, cfg.gamma, cfg.law)
        late = times >= min(100.0, times[-1])
        mrows.append([f"{dz:g}", f"{np.mean(m['fraction'][late]):.0%}",
                      _f(np.max(m["max_alpha_over_gamma"][late]), ".3g"),
                      _f(np.min(m["min_slope"][late]), ".3g"), _f(c.mass_drift(), ".2g"),
                      f"{c.info['seconds']:.1f}"])
    return Table(
        title="Where the lattice flux is not monotone (dF/d rho_up < 0, i.e. rho_up > "
              "gamma (1 - rho_down) for the exponential law), t >= 100",
        headers=["dz", "faces in the bulk with dF/d rho_up < 0", "max rho_up / (gamma (1 - "
                 "rho_down))", "most negative dF/d rho_up", "mass drift", "solve s"],
        rows=mrows)


def _fipy_grids(cfg, rho0, times, grids, dzs, sec):
    """FiPy on the grids ``cfg.cont_fipy_dzs`` (one multi-column solve) against the tight
    solve on the same grid; adds the curves and the table (or a failed check) to ``sec``."""
    if not cfg.cont_fipy_dzs:
        return
    tf = times[times <= cfg.cont_fipy_t_max]
    cols = [Column(refine_initial(rho0, dz), dz=dz, gamma=cfg.gamma, D=cfg.D, law=cfg.law)
            for dz in cfg.cont_fipy_dzs]
    try:
        res = solve_fipy_columns(cols, tf, tol=DEFAULT_TOL, convention="centre")
    except FipyFailure as exc:
        sec.checks.append(Check(name="FiPy continuum grids run", value=np.nan,
                                tolerance="runs", passed=False, note=str(exc)))
        return
    fipy_rows = []
    for c, dz in zip(res, cfg.cont_fipy_dzs, strict=True):
        g = grids[dzs.index(dz)]
        err = float(np.max(np.abs(c.density - g.density[: tf.size])))
        c.info["interface_vof"] = None
        sec.curves[c.name] = c
        fipy_rows.append([f"{dz:g}", f"{err:.3g}", f"{tf[-1]:g}", f"{c.mass_drift():.2g}"])
    info = res[0].info
    sec.tables.append(Table(
        title="FiPy on the finer grids against the tight solve on the same grid",
        headers=["dz", "max |density diff|", "up to t", "FiPy mass drift"],
        rows=fipy_rows,
        note=f"One FiPy solve with {info['columns']} columns, {info['cells']} "
             f"cells, {info['steps']} steps, {info['sweeps']} sweeps, "
             f"{info['seconds']:.1f} s."))


def _verdict(times, dzs, rd, lattice, m_last):
    """Whether the grid sequence converges (one sign, shrinking differences at t >= 1e3)
    and the paragraph that says so (``m_last``: the share of non-monotone bulk faces on
    the finest grid, as shown in the monotonicity table).

    Returns
    -------
    (bool, str)
    """
    late = times >= min(1e3, times[-1])
    conv = bool(np.all(rd["monotone"][late])) and bool(np.all(np.isfinite(rd["order"][late])))
    d_last = np.abs(rd["diffs"][:, -1])
    shrinking = bool(np.all(np.diff(d_last) < 0))
    p_late = rd["order"][late]
    if conv and shrinking:
        verdict = (f"**Continuum limit.** The grid sequence converges: at t >= 1e3 the "
                   f"differences between successive grids keep one sign and shrink "
                   f"({', '.join(f'{x:.2e}' for x in d_last)} at t = {times[-1]:g}), with "
                   f"observed order {np.nanmin(p_late):.2f} to {np.nanmax(p_late):.2f} "
                   "(first order or a little below, as expected of a first-order "
                   "scheme on a solution with a discontinuity, the interface). "
                   f"The lattice (dz = 1) differs from the limit by "
                   f"{lattice.density[-1] - rd['estimate_p1'][-1]:.2e} in density at "
                   f"t = {times[-1]:g}. This happens although the flux is not monotone "
                   f"in most of the bulk ({m_last} of the bulk faces at dz = {dzs[-1]:g}): "
                   "monotonicity is sufficient for convergence, not necessary; the "
                   "numerical viscosity of the scheme, (D dz / 2)(dF/d up - dF/d down) = "
                   "(D dz / 2) m (1 + alpha (alpha - 1) / gamma), stays positive for "
                   "gamma >= 1/4.")
    else:
        verdict = ("**Continuum limit.** The grid sequence does not converge cleanly: the "
                   "differences between successive grids "
                   + ("change sign" if not conv else "do not shrink")
                   + f" at late times ({', '.join(f'{x:.2e}' for x in d_last)} at "
                   f"t = {times[-1]:g}). The lattice flux is not a monotone scheme where "
                   f"rho_up > gamma (1 - rho_down), which is the case in {m_last} of the "
                   f"bulk faces at dz = {dzs[-1]:g}, so convergence to the entropy solution "
                   "is not guaranteed.")
    return conv and shrinking, verdict


def run_continuum_study(cfg):
    """Grid sequence dz = cfg.cont_dzs on a column of cfg.cont_L unit sites.

    Every grid is solved tightly (:func:`granlog_validation.continuum.grid_study`); the last
    three grids give the observed order and the Richardson estimate of density(t)
    (cell-centre heights) and of the interface (quantised and sub-cell). FiPy solves
    the grids ``cfg.cont_fipy_dzs`` (one multi-column solve) and is compared with
    the tight solve on the same grid. Where the flux is not monotone
    (rho_up > gamma (1 - rho_down)) is measured on every grid.

    Returns
    -------
    Section
    """
    t_start = _time.perf_counter()
    sec = Section(key="continuum",
                  title=f"Continuum limit dz -> 0 (xi = dz, column of height {cfg.cont_L})")
    rho0 = initial_profile(cfg.cont_L, cfg.seed, cfg.low, cfg.high)
    times = log_times(cfg.cont_t_max, cfg.per_decade)
    dzs = list(cfg.cont_dzs)
    grids = grid_study(rho0, times, dzs, gamma=cfg.gamma, D=cfg.D, law=cfg.law)
    for c in grids:
        sec.curves[c.name] = c
    sec.checks.append(Check(name="continuum study: number of grids", value=float(len(dzs)),
                            tolerance=f">= {MIN_GRIDS}", passed=len(dzs) >= MIN_GRIDS,
                            note=", ".join(f"dz={d:g}" for d in dzs)))
    q = np.array([c.density for c in grids])
    rd = richardson(q)
    b = np.array([c.interface for c in grids])
    rb = richardson(b)
    v = np.array([c.info["interface_vof"] for c in grids])
    rv = richardson(v)
    # the lattice itself in the lattice normalisation, for the distance to the limit
    lattice = grids[0]
    mono = _monotonicity_table(cfg, times, grids, dzs)
    sec.tables += [_density_table(times, dzs, q, rd, lattice),
                   _interface_table(times, dzs, b, rb, v, rv), mono]
    _fipy_grids(cfg, rho0, times, grids, dzs, sec)
    converges, verdict = _verdict(times, dzs, rd, lattice, mono.rows[-1][1])
    sec.text.append(verdict)
    sec.extra.update(times=times, dzs=dzs, richardson=rd, interface_richardson=rb,
                     vof_richardson=rv, converges=converges)
    sec.seconds = _time.perf_counter() - t_start
    return sec
