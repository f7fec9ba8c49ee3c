"""Study 2: every level of the model on one lattice scene.

Eq. (9) (the suite's tight solve), granlog's ``ode`` and ``map``, the suite's own
map twin, FiPy at dz = 1 (from study 1), the mean field Eq. (23) with k = 1 and 2
(the suite's and granlog's), and the asymptotic Eqs. (28) and (30) (the suite's and
granlog's), compared in density(t), interface b(t), profile shape and Knight
parameters.

Conventions: the lattice ``density`` is B^2 / (2 H) with H = sum z rho(z) (granlog's).
The mean field and Eqs. (28)/(30) describe a block of bulk density a; they are
started at the gap origin t0 (the first compared time at which the interface gap
reaches 0.8, as in the paper) from a0 = B rho(t0) / (B - rho(t0)), the bulk density of
a block with the lattice's density at t0, and mapped back with rho = B a / (B + a)
(:mod:`granlog_validation.meanfield`). granlog's ``meanfield``/``asymptotic`` are run from the
lattice profile at t0 with their own a0 = B / b(t0); the suite's mean field started
from that same a0 must agree with them.
"""

from __future__ import annotations

import time as _time

import numpy as np

from .config import initial_profile, log_times
from .curves import Curves
from .granlog_bridge import granlog_knight, run_granlog
from .knight import PARAMS, fit_knight_curve
from .meanfield import (
    block_density_lattice,
    bulk_from_lattice,
    eq28_density,
    eq30_density,
    eq30_knight,
    meanfield_density,
)
from .reference import solve_map_twin, solve_reference
from .results import Check, Section, Table
from .study_fipy import fipy_name

__all__ = ["run_comparison", "gap_origin", "first_time_within", "effective_prefactor",
           "TOL_ODE", "TOL_MAP_TWIN", "TOL_MEANFIELD_TWIN", "TOL_MAP_MASS"]

#: Asserted: granlog ode (its default rtol 1e-8) against the suite's Eq. (9) solve.
TOL_ODE = 1e-6
#: Asserted: granlog map against the suite's numpy twin of Eq. (10).
TOL_MAP_TWIN = 1e-9
#: Asserted: granlog meanfield against the suite's closed form, same a0.
TOL_MEANFIELD_TWIN = 1e-8
#: Asserted: relative mass drift of granlog's map (its documented rounding bound).
TOL_MAP_MASS = 1e-9


def _fmt(x, spec=".4g"):
    if x is None:
        return "n/a"
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "n/a" if not np.isfinite(xf) else format(xf, spec)


def gap_origin(times, gap, threshold=0.8):
    """First time at which the interface gap rises to ``threshold`` from below.

    As in the paper (and granlog's ``origin = "gap"``): a random initial state may
    start with a large gap at its top site, which does not count; the clock starts at
    the first compared time t_k with gap(t_{k-1}) < threshold <= gap(t_k). None if
    that never happens.
    """
    gap = np.asarray(gap)
    hit = np.nonzero((gap[1:] >= threshold) & (gap[:-1] < threshold))[0]
    return None if hit.size == 0 else float(np.asarray(times)[hit[0] + 1])


def first_time_within(t, err, tol):
    """Earliest t after which ``err <= tol`` at every later compared time (None if never)."""
    err = np.asarray(err, dtype=np.float64)
    ok = np.isfinite(err) & (err <= tol)
    if not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    k = 0 if bad.size == 0 else bad[-1] + 1
    return float(np.asarray(t)[k])


def effective_prefactor(t, a, *, B, gamma, D):
    """k_eff(t) = B (da/dt) / (D a^2 exp(-a / (gamma (1 - a)))) from a curve a(t).

    The derivative is taken in ln t (``numpy.gradient``); this is the prefactor that
    the mean field Eq. (23) would need to follow ``a(t)`` locally.
    """
    t = np.asarray(t, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    dadt = np.gradient(a, np.log(t)) / t
    return B * dadt / (D * a * a * np.exp(-a / (gamma * (1.0 - a))))


def _at(curve, t):
    """Value of ``curve.density`` at time t, NaN if t is not one of its times."""
    if curve is None:
        return np.nan
    k = np.nonzero(curve.time == t)[0]
    return float(curve.density[k[0]]) if k.size else np.nan


def _common(a, b):
    """Indices of the common times of two curves."""
    _, ia, ib = np.intersect1d(a.time, b.time, return_indices=True)
    return ia, ib


def _shifted(curve, t0, name):
    """A curve with time counted from t0 (times >= t0 only)."""
    keep = curve.time >= t0
    return Curves(name=name, time=curve.time[keep] - t0, density=curve.density[keep],
                  mass=None if curve.mass is None else curve.mass[keep],
                  interface=None if curve.interface is None else curve.interface[keep])


def run_comparison(cfg, fipy_section=None):
    """Run study 2 on the lattice scene of ``cfg``.

    Parameters
    ----------
    cfg : Config
    fipy_section : Section, optional
        Study 1 (its FiPy dz = 1 curve joins the tables when its law matches).

    Returns
    -------
    Section
    """
    t_start = _time.perf_counter()
    sec = Section(key="lattice", title=f"Lattice scene L = {cfg.L}: all levels of the model")
    L, g, D, law = cfg.L, cfg.gamma, cfg.D, cfg.law
    rho0 = initial_profile(L, cfg.seed, cfg.low, cfg.high)
    method = "Radau" if L <= 128 else "BDF"
    # gap origin t0 from a dense pass of the tight solve
    dense = log_times(min(cfg.t_max, 100.0 * L), 40)
    pre = solve_reference(rho0, dense, gamma=g, D=D, law=law, method=method,
                          keep_profiles=False)
    t0 = gap_origin(dense, pre.gap)
    t0_note = "first time the gap rises to 0.8 from below (dense pass, 40 times per decade)"
    if t0 is None:
        t0 = float(dense[-1])
        t0_note = "the gap never reached 0.8: origin put at the end of the dense pass"
    decades = 10.0 ** np.arange(0, int(np.floor(np.log10(cfg.t_max))) + 1)
    times = log_times(cfg.t_max, cfg.per_decade, extra=tuple(decades) + (t0,))
    ref = solve_reference(rho0, times, gamma=g, D=D, law=law, method=method,
                          name="Eq. (9) (suite)")
    B = float(ref.mass[0])
    sec.curves[ref.name] = ref

    # granlog's lattice solvers and the suite's map twin
    ode = run_granlog("ode", rho0, times, gamma=g, D=D, law=law, profiles=True,
                      name="granlog ode")
    times_map = times[times <= cfg.map_t_max]
    mp = run_granlog("map", rho0, times_map, gamma=g, D=D, law=law, profiles=True,
                     name="granlog map")
    twin = solve_map_twin(rho0, times[times <= cfg.own_map_t_max], gamma=g, D=D, law=law,
                          name="map twin (suite)")
    sec.curves[twin.name] = twin
    status = {"granlog ode": ode.status, "granlog map": mp.status}
    for out in (ode, mp):
        if out.ok:
            sec.curves[out.curves.name] = out.curves
    for name, out in (("granlog ode", ode), ("granlog map", mp)):
        if out.status.startswith("failed"):
            sec.checks.append(Check(name=f"{name} runs", value=np.nan, tolerance="runs",
                                    passed=False, note=out.status))
    if ode.ok:
        ia, ib = _common(ode.curves, ref)
        err = float(np.max(np.abs(ode.curves.density[ia] - ref.density[ib])))
        sec.checks.append(Check(name="granlog ode vs Eq. (9) (suite), density", value=err,
                                tolerance=f"<= {TOL_ODE:g}", passed=bool(err <= TOL_ODE),
                                note=f"L = {L}, t <= {cfg.t_max:g}, granlog default rtol"))
    if mp.ok:
        ia, ib = _common(mp.curves, twin)
        err = float(np.max(np.abs(mp.curves.density[ia] - twin.density[ib])))
        sec.checks.append(Check(name="granlog map vs the suite's numpy map, density",
                                value=err, tolerance=f"<= {TOL_MAP_TWIN:g}",
                                passed=bool(err <= TOL_MAP_TWIN),
                                note=f"t <= {cfg.own_map_t_max:g}"))
        drift = mp.curves.mass_drift()
        sec.checks.append(Check(name="granlog map mass drift", value=drift,
                                tolerance=f"<= {TOL_MAP_MASS:g}",
                                passed=bool(drift <= TOL_MAP_MASS),
                                note=f"t <= {cfg.map_t_max:g}; granlog's own bound"))

    fipy = None
    if fipy_section is not None:
        fipy = fipy_section.curves.get(fipy_name(L, law))

    # mean field and asymptotics from t0
    k0 = int(np.nonzero(times == t0)[0][0])
    rho_t0 = float(ref.density[k0])
    a0 = float(bulk_from_lattice(rho_t0, B))
    after = times >= t0
    tt = times[after] - t0
    mf = {}
    for k in (1.0, 2.0):
        a = meanfield_density(tt, a0, B=B, gamma=g, D=D, k=k, law=law)
        mf[k] = Curves(name=f"mean field k={k:g} (suite)", time=times[after],
                       density=block_density_lattice(a, B),
                       interface=np.ceil(B / a), info={"a": a})
        sec.curves[mf[k].name] = mf[k]
    asym = {}
    if law == "exponential":
        for label, fn, k in (("Eq. (30)", eq30_density, 1.0), ("Eq. (30), k=2", eq30_density, 2.0),
                             ("Eq. (28)", eq28_density, 1.0)):
            a = fn(tt, a0, B=B, gamma=g, D=D, k=k)
            asym[label] = Curves(name=f"{label} (suite)", time=times[after],
                                 density=block_density_lattice(a, B), info={"a": a})
            sec.curves[asym[label].name] = asym[label]

    # granlog's meanfield / asymptotic from the lattice profile at t0
    b_t0 = int(ref.interface[k0])
    a0_g = B / b_t0
    # the tight solve leaves round-off (|rho| ~ 1e-15) outside [0, 1], which granlog's
    # scene validation rejects: hand it the clipped profile
    prof_t0 = np.clip(ref.rho[k0], 0.0, 1.0)
    g_mf = {}
    for k in (1.0, 2.0):
        out = run_granlog("meanfield", prof_t0, tt, gamma=g, D=D, law=law,
                          meanfield_prefactor=k, name=f"granlog meanfield k={k:g}")
        status[out.curves.name if out.ok else f"granlog meanfield k={k:g}"] = out.status
        if out.ok:
            c = out.curves
            c.time = c.time + t0
            g_mf[k] = c
            twin_a = meanfield_density(tt, a0_g, B=B, gamma=g, D=D, k=k, law=law)
            err = float(np.max(np.abs(c.density - twin_a)))
            sec.checks.append(Check(
                name=f"granlog meanfield k={k:g} vs the suite's closed form (same a0 = B/b)",
                value=err, tolerance=f"<= {TOL_MEANFIELD_TWIN:g}",
                passed=bool(err <= TOL_MEANFIELD_TWIN), note=f"a0 = {a0_g:.6g}"))
            # on the lattice normalisation, for the tables
            sec.curves[c.name] = Curves(name=c.name, time=c.time,
                                        density=block_density_lattice(c.density, B),
                                        interface=c.interface, info={"a": c.density})
        elif out.status.startswith("failed"):
            sec.checks.append(Check(name=f"granlog meanfield k={k:g} runs", value=np.nan,
                                    tolerance="runs", passed=False, note=out.status))
    out = run_granlog("asymptotic", prof_t0, tt, gamma=g, D=D, law=law,
                      name="granlog asymptotic")
    status["granlog asymptotic"] = out.status
    g_asym = None
    if out.ok:
        c = out.curves
        g_asym = Curves(name=c.name, time=c.time + t0,
                        density=block_density_lattice(c.density, B), info={"a": c.density})
        sec.curves[g_asym.name] = g_asym
        if law == "exponential":
            own = eq30_density(tt, a0_g, B=B, gamma=g, D=D, k=1.0)
            err = float(np.nanmax(np.abs(c.density - own)))
            sec.checks.append(Check(
                name="granlog asymptotic vs the suite's Eq. (30) (same a0 = B/b)", value=err,
                tolerance=f"<= {TOL_MEANFIELD_TWIN:g}", passed=bool(err <= TOL_MEANFIELD_TWIN),
                note="paper's c (k = 1) and d"))
    elif out.status.startswith("failed"):
        sec.checks.append(Check(name="granlog asymptotic runs", value=np.nan, tolerance="runs",
                                passed=False, note=out.status))

    # ---------------------------------------------------------------- tables
    rows_curves = [("Eq. (9) (suite)", ref), ("granlog ode", ode.curves if ode.ok else None),
                   ("granlog map", mp.curves if mp.ok else None), ("map twin (suite)", twin),
                   ("FiPy dz=1", fipy)]
    rows_curves += [(c.name, c) for c in mf.values()]
    rows_curves += [(c.name, c) for c in asym.values()]
    rows_curves += [(f"granlog meanfield k={k:g}", sec.curves.get(f"granlog meanfield k={k:g}"))
                    for k in (1.0, 2.0)]
    rows_curves.append(("granlog asymptotic", g_asym))
    show = [t for t in times if t in set(decades) or t == t0 or t == times[-1]]
    show = sorted(set(show))
    rows = []
    for name, c in rows_curves:
        if c is None:
            st = status.get(name, "not available")
            rows.append([name] + [st if i == 0 else "" for i in range(len(show))])
            continue
        rows.append([name] + [_fmt(_at(c, t), ".6f") for t in show])
    sec.tables.append(Table(
        title="density(t) = B^2/(2H) (lattice normalisation)",
        headers=["curve"] + [f"t={t:g}" for t in show], rows=rows,
        note=f"B = {B:.6g}; gap origin t0 = {t0:g} ({t0_note}); the mean field and "
             f"Eqs. (28)/(30) start at t0 from a0 = {a0:.6f} (lattice-matched) and are "
             f"shown as B a / (B + a); granlog's from its own a0 = B/b(t0) = {a0_g:.6f}."))

    # differences against Eq. (9)
    diff_rows = []
    late_start = max(t0, min(1e5, cfg.t_max / 10))
    for name, c in rows_curves[1:]:
        if c is None:
            diff_rows.append([name, status.get(name, "not available"), "", "", "", ""])
            continue
        ia, ib = _common(c, ref)
        d = np.abs(c.density[ia] - ref.density[ib])
        tc = ref.time[ib]
        e_early = d[tc <= 1e3].max() if np.any(tc <= 1e3) else np.nan
        e_late = d[tc >= late_start].max() if np.any(tc >= late_start) else np.nan
        same_b = np.nan
        if c.interface is not None and ref.interface is not None:
            same_b = float(np.mean(c.interface[ia] == ref.interface[ib]))
        diff_rows.append([name, _fmt(d.max(), ".3g"), _fmt(e_early, ".3g"), _fmt(e_late, ".3g"),
                          "n/a" if not np.isfinite(same_b) else f"{same_b:.0%}",
                          f"[{tc.min():g}, {tc.max():g}]"])
    sec.tables.append(Table(
        title="|density - density(Eq. (9))| and interface agreement",
        headers=["curve", "max", "max, t <= 1e3", f"max, t >= {late_start:g}",
                 "same interface b", "compared times"],
        rows=diff_rows,
        note="The map is forward Euler of Eq. (9) with dt = 1 (Eq. (10)); the mean-field "
             "interface is ceil(B/a)."))

    # interface b(t)
    b_rows = []
    for name, c in rows_curves:
        if c is None or c.interface is None:
            continue
        vals = []
        for t in show:
            k = np.nonzero(c.time == t)[0]
            vals.append(_fmt(c.interface[k[0]], "g") if k.size else "")
        b_rows.append([name] + vals)
    sec.tables.append(Table(title="interface b(t) (top-most site with rho > 1e-6)",
                            headers=["curve"] + [f"t={t:g}" for t in show], rows=b_rows))

    # profile shape
    prof_times = sorted({t for t in (t0, 10 * t0, 100 * t0, cfg.map_t_max, cfg.t_max)
                         if t in set(times)})
    prof_rows = []
    for name, c in (("granlog ode", ode.curves if ode.ok else None),
                    ("granlog map", mp.curves if mp.ok else None), ("FiPy dz=1", fipy)):
        if c is None or c.rho is None:
            continue
        vals = []
        for t in prof_times:
            kc = np.nonzero(c.time == t)[0]
            kr = np.nonzero(ref.time == t)[0]
            vals.append(_fmt(np.max(np.abs(c.rho[kc[0]] - ref.rho[kr[0]])), ".3g")
                        if kc.size and kr.size else "")
        prof_rows.append([name] + vals)
    shape = []
    for t in prof_times:
        kr = int(np.nonzero(ref.time == t)[0][0])
        r = ref.rho[kr]
        b = int(ref.interface[kr])
        occ = r[:b]
        shape.append((t, occ.max(), occ.min(), float(np.median(occ)), r[b - 1] if b else np.nan))
    sec.tables.append(Table(
        title="profile shape: max_z |rho(z) - rho_Eq.(9)(z)|",
        headers=["curve"] + [f"t={t:g}" for t in prof_times], rows=prof_rows,
        note="Shape of the Eq. (9) profile (occupied part z <= b): " + "; ".join(
            f"t={t:g}: max {mx:.4f}, min {mn:.4f}, median {md:.4f}, rho(b) {rb:.4f}"
            for t, mx, mn, md, rb in shape)))

    # ---------------------------------------------------------------- questions
    late = (ref.time >= late_start) & (ref.time >= t0)
    k_rows = []
    mf_err = {}
    for k, c in mf.items():
        ia, ib = _common(c, ref)
        d = c.density[ia] - ref.density[ib]
        sel = ref.time[ib] >= late_start
        mf_err[k] = float(np.max(np.abs(d[sel]))) if sel.any() else np.nan
        k_rows.append([f"k = {k:g}", _fmt(mf_err[k], ".3g"),
                       _fmt(np.mean(d[sel]) if sel.any() else np.nan, ".3g")])
    a_lat = bulk_from_lattice(ref.density, B)
    keff = np.full(ref.time.size, np.nan)
    pos = ref.time > 0
    keff[pos] = effective_prefactor(ref.time[pos], a_lat[pos], B=B, gamma=g, D=D) \
        if law == "exponential" else np.nan
    keff_late = keff[late]
    sec.tables.append(Table(
        title=f"Which mean-field prefactor? (t >= {late_start:g})",
        headers=["mean field", "max |mf - lattice|", "mean (mf - lattice)"], rows=k_rows,
        note=("k_eff(t) = B (da/dt) / (D a^2 exp(-a/(gamma(1-a)))) of the lattice "
              f"(a its bulk density): median {np.nanmedian(keff_late):.3g}, range "
              f"[{np.nanmin(keff_late):.3g}, {np.nanmax(keff_late):.3g}] over "
              f"t >= {late_start:g}.") if keff_late.size and law == "exponential" else ""))
    sec.extra["keff"] = keff
    sec.extra["mf_err"] = mf_err
    better = min(mf_err, key=lambda k: mf_err[k] if np.isfinite(mf_err[k]) else np.inf)
    text = [f"**Which mean-field prefactor matches the lattice?** Over t >= {late_start:g} "
            f"the mean field with k = {better:g} is closer to the lattice "
            f"(max |difference| {mf_err[1.0]:.3g} for k = 1, {mf_err[2.0]:.3g} for k = 2). "]
    if law == "exponential" and keff_late.size:
        text[0] += (f"Neither matches: the lattice compacts as if k were about "
                    f"{np.nanmedian(keff_late):.2g} (k_eff from its own da/dt). The block "
                    "argument that gives k = 2 (dH/dt = -D sum F over a uniform block) "
                    "holds exactly for a uniform profile; the lattice profile is not "
                    "uniform (it thins towards the interface, Eq. (13)), and the fluxes "
                    "exp(-alpha/gamma) are dominated by the looser sites.")
    # Eq. (30) accuracy
    eq30_rows = []
    if law == "exponential":
        for label in ("Eq. (30)", "Eq. (30), k=2", "Eq. (28)"):
            c = asym[label]
            ia, ib = _common(c, ref)
            d = np.abs(c.density[ia] - ref.density[ib])
            tw = first_time_within(ref.time[ib], d, 1e-3)
            eq30_rows.append([label, "lattice Eq. (9)", _fmt(d[-1], ".3g"),
                              f"never (up to t = {ref.time[ib][-1]:g})" if tw is None
                              else f"{tw:g}"])
        # against the mean field they approximate, up to mf_t_max
        tl = np.geomspace(1.0, cfg.mf_t_max, 15 * int(np.log10(cfg.mf_t_max)) + 1)
        a_mf = meanfield_density(tl, a0, B=B, gamma=g, D=D, k=1.0, law=law)
        a_30 = eq30_density(tl, a0, B=B, gamma=g, D=D, k=1.0)
        a_28 = eq28_density(tl, a0, B=B, gamma=g, D=D, k=1.0)
        for label, a in (("Eq. (30)", a_30), ("Eq. (28)", a_28)):
            d = np.abs(a - a_mf)
            tw = first_time_within(tl, d, 1e-3)
            eq30_rows.append([label, f"mean field k=1 (t - t0 to {cfg.mf_t_max:g})",
                              _fmt(d[-1], ".3g"),
                              f"never (up to t - t0 = {tl[-1]:g})" if tw is None
                              else f"t - t0 = {tw:.3g}"])
        sec.extra["asym_long"] = {"t": tl, "meanfield": a_mf, "eq30": a_30, "eq28": a_28}
        sec.tables.append(Table(
            title="Where does Eq. (30) become accurate to 1e-3?",
            headers=["formula", "against", "|difference| at the last time",
                     "from t on, |difference| <= 1e-3 at every later compared time"],
            rows=eq30_rows,
            note=("Eq. (30) keeps only 1/(gamma(1-rho)) of Eq. (29); the dropped "
                  "ln gamma + 2 ln(1-rho) shift 1-rho by about 2 gamma (1-rho)^2 "
                  "ln(1/(1-rho)), which falls below 1e-3 only when 1 - rho ~ 0.01, "
                  "i.e. ln(ct) ~ 100.")))
        r30 = eq30_rows[0]
        rmf = eq30_rows[3]
        text.append(f"**Where does Eq. (30) become accurate to 1e-3?** Against the lattice: "
                    f"{r30[3]} (difference {r30[2]} at the last compared time). Against the "
                    f"k = 1 mean field it approximates: {rmf[3]} (difference {rmf[2]} at "
                    f"t - t0 = {cfg.mf_t_max:g}). Eq. (28), which keeps the dropped "
                    f"logarithms, is within 1e-3 of the mean field from "
                    f"{eq30_rows[4][3]}.")
    sec.text.extend(text)

    # ---------------------------------------------------------------- Knight fits
    fit_rows = []
    fit_curves = [("Eq. (9) (suite)", ref), ("granlog ode", ode.curves if ode.ok else None),
                  ("granlog map", mp.curves if mp.ok else None), ("FiPy dz=1", fipy)]
    fit_curves += [(c.name, c) for c in mf.values()] + [(c.name, c) for c in asym.values()]
    fit_t_max = cfg.t_max - t0
    for name, c in fit_curves:
        if c is None:
            fit_rows.append([name, status.get(name, "not available")] + [""] * 6)
            continue
        sc = _shifted(c, t0, name)
        if np.count_nonzero(sc.time >= 1.0) < 6:
            fit_rows.append([name, f"curve ends at t = {c.time[-1]:g}, before t0 + 6 points"]
                            + [""] * 6)
            continue
        f = fit_knight_curve(sc.time, sc.density, t_min=1.0)
        v, e = f["value"], f["stderr"]
        fit_rows.append([name] + [f"{_fmt(v[p], '.5g')} ± {_fmt(e[p], '.2g')}" for p in PARAMS]
                        + [_fmt(f["rms"], ".2g"),
                           f"[{f['window'][0]:g}, {f['window'][1]:g}]" if f["n"] else "",
                           "yes" if f["success"] else f["message"][:40]])
        sec.extra.setdefault("fits", {})[name] = f
    if law == "exponential":
        ex = eq30_knight(a0, B=B, gamma=g, D=D, k=1.0)
        fit_rows.append(["Eq. (30) exact mapping (bulk density a, not B a/(B+a))"]
                        + [_fmt(ex[p], ".5g") for p in PARAMS] + ["", "", ""])
        # the fitter must recover Eq. (30)'s parameters from its own curve (in a)
        c30 = asym["Eq. (30)"]
        fa = fit_knight_curve(c30.time - t0, c30.info["a"], t_min=1.0)
        rel = max(abs(fa["value"][p] - ex[p]) / abs(ex[p]) for p in PARAMS)
        sec.checks.append(Check(name="Knight fit recovers Eq. (30)'s exact parameters",
                                value=float(rel), tolerance="<= 1e-4 relative",
                                passed=bool(rel <= 1e-4),
                                note="fit of the bulk density a(t) of Eq. (30)"))
    for name, out in (("granlog ode", ode), ("granlog map", mp)):
        if not out.ok:
            continue
        ds = out.ds
        dsh = ds.sel(time=ds.time >= t0).assign_coords(time=lambda d: d.time - t0)
        gk = granlog_knight(dsh, t_min=1.0)
        if gk is None:
            fit_rows.append([f"{name}, granlog.fit_knight", "not available"] + [""] * 6)
        elif isinstance(gk, str):
            fit_rows.append([f"{name}, granlog.fit_knight", gk] + [""] * 6)
        else:
            fit_rows.append([f"{name}, granlog.fit_knight"]
                            + [f"{_fmt(gk['value'].get(p), '.5g')} ± "
                               f"{_fmt(gk['stderr'].get(p), '.2g')}" for p in PARAMS]
                            + ["", f"[1, {float(dsh.time.max()):g}]",
                               "yes" if gk["success"] else gk["message"][:40]])
    sec.tables.append(Table(
        title="Knight law Eq. (1) fitted to each curve (time counted from t0)",
        headers=["curve"] + list(PARAMS) + ["rms", "window t - t0", "converged"],
        rows=fit_rows,
        note=f"Window t - t0 in [1, {fit_t_max:g}]; scipy least_squares, standard errors from the "
             "Jacobian. G and tau drift with the window (DESIGN.md)."))

    sec.extra.update(t0=t0, B=B, a0=a0, a0_g=a0_g, times=times, status=status,
                     prof_times=prof_times, method=method, late_start=late_start)
    sec.seconds = _time.perf_counter() - t_start
    return sec
