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
from dataclasses import dataclass, field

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



@dataclass
class _Levels:
    """The solves of study 2 that its tables and answers share.

    Filled in order by :func:`_scene_times`, :func:`_lattice_solves`,
    :func:`_suite_meanfield`, :func:`_granlog_meanfield` and :func:`_granlog_asymptotic`.

    Attributes
    ----------
    cfg : Config
    method : str
        ``solve_ivp`` method of the tight solves.
    t0, t0_note : float, str
        Gap origin and how it was found.
    decades, times : ndarray
        Whole decades up to ``cfg.t_max``; the compared times (decades and t0 included).
    ref : Curves
        The suite's Eq. (9) solve; ``B`` its mass.
    ode, mp : Outcome
        granlog's ``ode`` and ``map``.
    twin : Curves
        The suite's numpy map.
    fipy : Curves or None
        FiPy dz = 1 of study 1 (when its law matches).
    status : dict
        granlog curve name -> status of its run.
    a0, mf, asym : float, dict, dict
        The lattice-matched a0 and the suite's mean field (k -> Curves) and asymptotic
        formulas (label -> Curves) started from it.
    a0_g, g_asym : float, Curves or None
        granlog's own a0 = B/b(t0) and its ``asymptotic`` curve.
    """

    cfg: object
    method: str
    t0: float
    t0_note: str
    decades: np.ndarray
    times: np.ndarray
    ref: Curves = None
    B: float = np.nan
    ode: object = None
    mp: object = None
    twin: Curves = None
    fipy: Curves | None = None
    status: dict = field(default_factory=dict)
    a0: float = np.nan
    mf: dict = field(default_factory=dict)
    asym: dict = field(default_factory=dict)
    a0_g: float = np.nan
    g_asym: Curves | None = None

    @property
    def exponential(self):
        """Whether the mobility law has the closed forms Eqs. (28)/(30)."""
        return self.cfg.law == "exponential"

    @property
    def model(self):
        """``gamma``, ``D`` and ``law`` as keyword arguments."""
        return {"gamma": self.cfg.gamma, "D": self.cfg.D, "law": self.cfg.law}

    @property
    def k0(self):
        """Index of t0 in ``times``."""
        return int(np.nonzero(self.times == self.t0)[0][0])

    @property
    def after(self):
        """Mask of the compared times >= t0."""
        return self.times >= self.t0

    @property
    def tt(self):
        """Compared times >= t0, counted from t0."""
        return self.times[self.after] - self.t0

    @property
    def show(self):
        """The times of the density and interface tables: decades, t0 and the last."""
        decades = set(self.decades)
        shown = [t for t in self.times if t in decades or t == self.t0 or t == self.times[-1]]
        return sorted(set(shown))

    @property
    def late_start(self):
        """Start of the late window of the difference table and the prefactor answer."""
        return max(self.t0, min(1e5, self.cfg.t_max / 10))

    @property
    def prof_times(self):
        """The times of the profile-shape table."""
        cfg, t0 = self.cfg, self.t0
        return sorted({t for t in (t0, 10 * t0, 100 * t0, cfg.map_t_max, cfg.t_max)
                       if t in set(self.times)})

    def ok_curves(self, out):
        """``out.curves`` when granlog's run succeeded, else None."""
        return out.curves if out.ok else None


def _scene_times(cfg, rho0, method):
    """Gap origin t0 from a dense pass of the tight solve, and the compared times.

    Returns
    -------
    _Levels
        With ``t0``, ``t0_note``, ``decades`` and ``times`` set.
    """
    dense = log_times(min(cfg.t_max, 100.0 * cfg.L), 40)
    pre = solve_reference(rho0, dense, gamma=cfg.gamma, D=cfg.D, law=cfg.law, method=method,
                          keep_profiles=False)
    t0 = gap_origin(dense, pre.gap)
    t0_note = "first time the gap rises to 0.8 from below (dense pass, 40 times per decade)"
    if t0 is None:
        t0 = float(dense[-1])
        t0_note = "the gap never reached 0.8: origin put at the end of the dense pass"
    decades = 10.0 ** np.arange(0, int(np.floor(np.log10(cfg.t_max))) + 1)
    times = log_times(cfg.t_max, cfg.per_decade, extra=tuple(decades) + (t0,))
    return _Levels(cfg=cfg, method=method, t0=t0, t0_note=t0_note, decades=decades,
                   times=times)


def _lattice_solves(lv, rho0, sec):
    """The suite's Eq. (9) solve, granlog's ``ode`` and ``map``, the suite's map twin."""
    cfg, times = lv.cfg, lv.times
    lv.ref = solve_reference(rho0, times, **lv.model, method=lv.method,
                             name="Eq. (9) (suite)")
    lv.B = float(lv.ref.mass[0])
    sec.curves[lv.ref.name] = lv.ref
    lv.ode = run_granlog("ode", rho0, times, **lv.model, profiles=True, name="granlog ode")
    times_map = times[times <= cfg.map_t_max]
    lv.mp = run_granlog("map", rho0, times_map, **lv.model, profiles=True, name="granlog map")
    lv.twin = solve_map_twin(rho0, times[times <= cfg.own_map_t_max], **lv.model,
                             name="map twin (suite)")
    sec.curves[lv.twin.name] = lv.twin
    lv.status.update({"granlog ode": lv.ode.status, "granlog map": lv.mp.status})
    for out in (lv.ode, lv.mp):
        if out.ok:
            sec.curves[out.curves.name] = out.curves
    for name, out in (("granlog ode", lv.ode), ("granlog map", lv.mp)):
        if out.status.startswith("failed"):
            sec.checks.append(Check(name=f"{name} runs", value=np.nan, tolerance="runs",
                                    passed=False, note=out.status))


def _lattice_checks(lv, sec):
    """Asserted: granlog ode against Eq. (9), granlog map against the twin and its mass."""
    cfg, ref, ode, mp = lv.cfg, lv.ref, lv.ode, lv.mp
    if ode.ok:
        ia, ib = _common(ode.curves, ref)
        err = float(np.max(np.abs(ode.curves.density[ia] - ref.density[ib])))
        sec.checks.append(Check(name="granlog ode vs Eq. (9) (suite), density", value=err,
                                tolerance=f"<= {TOL_ODE:g}", passed=bool(err <= TOL_ODE),
                                note=f"L = {cfg.L}, t <= {cfg.t_max:g}, granlog default rtol"))
    if mp.ok:
        ia, ib = _common(mp.curves, lv.twin)
        err = float(np.max(np.abs(mp.curves.density[ia] - lv.twin.density[ib])))
        sec.checks.append(Check(name="granlog map vs the suite's numpy map, density",
                                value=err, tolerance=f"<= {TOL_MAP_TWIN:g}",
                                passed=bool(err <= TOL_MAP_TWIN),
                                note=f"t <= {cfg.own_map_t_max:g}"))
        drift = mp.curves.mass_drift()
        sec.checks.append(Check(name="granlog map mass drift", value=drift,
                                tolerance=f"<= {TOL_MAP_MASS:g}",
                                passed=bool(drift <= TOL_MAP_MASS),
                                note=f"t <= {cfg.map_t_max:g}; granlog's own bound"))


def _suite_meanfield(lv, sec):
    """The suite's mean field (k = 1, 2) and Eqs. (28)/(30) from t0, lattice-matched a0."""
    B, g, D, law = lv.B, lv.cfg.gamma, lv.cfg.D, lv.cfg.law
    times, after, tt = lv.times, lv.after, lv.tt
    rho_t0 = float(lv.ref.density[lv.k0])
    lv.a0 = a0 = float(bulk_from_lattice(rho_t0, B))
    for k in (1.0, 2.0):
        a = meanfield_density(tt, a0, B=B, gamma=g, D=D, k=k, law=law)
        lv.mf[k] = Curves(name=f"mean field k={k:g} (suite)", time=times[after],
                          density=block_density_lattice(a, B),
                          interface=np.ceil(B / a), info={"a": a})
        sec.curves[lv.mf[k].name] = lv.mf[k]
    if lv.exponential:
        for label, fn, k in (("Eq. (30)", eq30_density, 1.0), ("Eq. (30), k=2", eq30_density, 2.0),
                             ("Eq. (28)", eq28_density, 1.0)):
            a = fn(tt, a0, B=B, gamma=g, D=D, k=k)
            lv.asym[label] = Curves(name=f"{label} (suite)", time=times[after],
                                    density=block_density_lattice(a, B), info={"a": a})
            sec.curves[lv.asym[label].name] = lv.asym[label]


def _profile_at_t0(lv):
    """The Eq. (9) profile at t0, clipped to [0, 1].

    The tight solve leaves round-off (|rho| ~ 1e-15) outside [0, 1], which granlog's
    scene validation rejects.
    """
    return np.clip(lv.ref.rho[lv.k0], 0.0, 1.0)


def _granlog_meanfield(lv, sec):
    """granlog's ``meanfield`` (k = 1, 2) from the lattice profile at t0, against the
    suite's closed form from the same a0 = B / b(t0)."""
    B, g, D, law, t0, tt = lv.B, lv.cfg.gamma, lv.cfg.D, lv.cfg.law, lv.t0, lv.tt
    lv.a0_g = a0_g = B / int(lv.ref.interface[lv.k0])
    prof_t0 = _profile_at_t0(lv)
    for k in (1.0, 2.0):
        out = run_granlog("meanfield", prof_t0, tt, gamma=g, D=D, law=law,
                          meanfield_prefactor=k, name=f"granlog meanfield k={k:g}")
        lv.status[out.curves.name if out.ok else f"granlog meanfield k={k:g}"] = out.status
        if out.ok:
            c = out.curves
            c.time = c.time + t0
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


def _granlog_asymptotic(lv, sec):
    """granlog's ``asymptotic`` from the lattice profile at t0, against the suite's
    Eq. (30) from the same a0 = B / b(t0)."""
    B, g, D, law, t0, tt = lv.B, lv.cfg.gamma, lv.cfg.D, lv.cfg.law, lv.t0, lv.tt
    out = run_granlog("asymptotic", _profile_at_t0(lv), tt, gamma=g, D=D, law=law,
                      name="granlog asymptotic")
    lv.status["granlog asymptotic"] = out.status
    if out.ok:
        c = out.curves
        lv.g_asym = Curves(name=c.name, time=c.time + t0,
                           density=block_density_lattice(c.density, B), info={"a": c.density})
        sec.curves[lv.g_asym.name] = lv.g_asym
        if lv.exponential:
            own = eq30_density(tt, lv.a0_g, B=B, gamma=g, D=D, k=1.0)
            err = float(np.nanmax(np.abs(c.density - own)))
            sec.checks.append(Check(
                name="granlog asymptotic vs the suite's Eq. (30) (same a0 = B/b)", value=err,
                tolerance=f"<= {TOL_MEANFIELD_TWIN:g}", passed=bool(err <= TOL_MEANFIELD_TWIN),
                note="paper's c (k = 1) and d"))
    elif out.status.startswith("failed"):
        sec.checks.append(Check(name="granlog asymptotic runs", value=np.nan, tolerance="runs",
                                passed=False, note=out.status))


def _table_curves(lv, sec):
    """(name, Curves or None) of every level, in the order of the tables."""
    rows = [("Eq. (9) (suite)", lv.ref), ("granlog ode", lv.ok_curves(lv.ode)),
            ("granlog map", lv.ok_curves(lv.mp)), ("map twin (suite)", lv.twin),
            ("FiPy dz=1", lv.fipy)]
    rows += [(c.name, c) for c in lv.mf.values()]
    rows += [(c.name, c) for c in lv.asym.values()]
    rows += [(f"granlog meanfield k={k:g}", sec.curves.get(f"granlog meanfield k={k:g}"))
             for k in (1.0, 2.0)]
    rows.append(("granlog asymptotic", lv.g_asym))
    return rows


def _density_table(lv, curves):
    """density(t) of every level at the decades, t0 and the last time."""
    show = lv.show
    rows = []
    for name, c in curves:
        if c is None:
            st = lv.status.get(name, "not available")
            rows.append([name] + [st if i == 0 else "" for i in range(len(show))])
            continue
        rows.append([name] + [_fmt(_at(c, t), ".6f") for t in show])
    return Table(
        title="density(t) = B^2/(2H) (lattice normalisation)",
        headers=["curve"] + [f"t={t:g}" for t in show], rows=rows,
        note=f"B = {lv.B:.6g}; gap origin t0 = {lv.t0:g} ({lv.t0_note}); the mean field and "
             f"Eqs. (28)/(30) start at t0 from a0 = {lv.a0:.6f} (lattice-matched) and are "
             f"shown as B a / (B + a); granlog's from its own a0 = B/b(t0) = {lv.a0_g:.6f}.")


def _difference_table(lv, curves):
    """|density - density(Eq. (9))|, early and late, and the interface agreement."""
    ref, late_start = lv.ref, lv.late_start
    diff_rows = []
    for name, c in curves[1:]:
        if c is None:
            diff_rows.append([name, lv.status.get(name, "not available"), "", "", "", ""])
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
    return Table(
        title="|density - density(Eq. (9))| and interface agreement",
        headers=["curve", "max", "max, t <= 1e3", f"max, t >= {late_start:g}",
                 "same interface b", "compared times"],
        rows=diff_rows,
        note="The map is forward Euler of Eq. (9) with dt = 1 (Eq. (10)); the mean-field "
             "interface is ceil(B/a).")


def _interface_table(lv, curves):
    """Interface b(t) of every level that has one."""
    show = lv.show
    b_rows = []
    for name, c in curves:
        if c is None or c.interface is None:
            continue
        vals = []
        for t in show:
            k = np.nonzero(c.time == t)[0]
            vals.append(_fmt(c.interface[k[0]], "g") if k.size else "")
        b_rows.append([name] + vals)
    return Table(title="interface b(t) (top-most site with rho > 1e-6)",
                 headers=["curve"] + [f"t={t:g}" for t in show], rows=b_rows)


def _profile_table(lv):
    """max_z |rho(z) - rho_Eq.(9)(z)| of the lattice solvers, and the Eq. (9) shape."""
    ref, prof_times = lv.ref, lv.prof_times
    prof_rows = []
    for name, c in (("granlog ode", lv.ok_curves(lv.ode)),
                    ("granlog map", lv.ok_curves(lv.mp)), ("FiPy dz=1", lv.fipy)):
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
    return Table(
        title="profile shape: max_z |rho(z) - rho_Eq.(9)(z)|",
        headers=["curve"] + [f"t={t:g}" for t in prof_times], rows=prof_rows,
        note="Shape of the Eq. (9) profile (occupied part z <= b): " + "; ".join(
            f"t={t:g}: max {mx:.4f}, min {mn:.4f}, median {md:.4f}, rho(b) {rb:.4f}"
            for t, mx, mn, md, rb in shape))


def _prefactor_answer(lv, sec):
    """Which mean-field prefactor k matches the lattice: a table, k_eff(t), the answer."""
    ref, B, late_start = lv.ref, lv.B, lv.late_start
    late = (ref.time >= late_start) & (ref.time >= lv.t0)
    k_rows = []
    mf_err = {}
    for k, c in lv.mf.items():
        ia, ib = _common(c, ref)
        d = c.density[ia] - ref.density[ib]
        sel = ref.time[ib] >= late_start
        mf_err[k] = float(np.max(np.abs(d[sel]))) if sel.any() else np.nan
        k_rows.append([f"k = {k:g}", _fmt(mf_err[k], ".3g"),
                       _fmt(np.mean(d[sel]) if sel.any() else np.nan, ".3g")])
    a_lat = bulk_from_lattice(ref.density, B)
    keff = np.full(ref.time.size, np.nan)
    pos = ref.time > 0
    keff[pos] = effective_prefactor(ref.time[pos], a_lat[pos], B=B, gamma=lv.cfg.gamma,
                                    D=lv.cfg.D) if lv.exponential else np.nan
    keff_late = keff[late]
    sec.tables.append(Table(
        title=f"Which mean-field prefactor? (t >= {late_start:g})",
        headers=["mean field", "max |mf - lattice|", "mean (mf - lattice)"], rows=k_rows,
        note=("k_eff(t) = B (da/dt) / (D a^2 exp(-a/(gamma(1-a)))) of the lattice "
              f"(a its bulk density): median {np.nanmedian(keff_late):.3g}, range "
              f"[{np.nanmin(keff_late):.3g}, {np.nanmax(keff_late):.3g}] over "
              f"t >= {late_start:g}.") if keff_late.size and lv.exponential else ""))
    sec.extra["keff"] = keff
    sec.extra["mf_err"] = mf_err
    better = min(mf_err, key=lambda k: mf_err[k] if np.isfinite(mf_err[k]) else np.inf)
    text = (f"**Which mean-field prefactor matches the lattice?** Over t >= {late_start:g} "
            f"the mean field with k = {better:g} is closer to the lattice "
            f"(max |difference| {mf_err[1.0]:.3g} for k = 1, {mf_err[2.0]:.3g} for k = 2). ")
    if lv.exponential and keff_late.size:
        text += (f"Neither matches: the lattice compacts as if k were about "
                 f"{np.nanmedian(keff_late):.2g} (k_eff from its own da/dt). The block "
                 "argument that gives k = 2 (dH/dt = -D sum F over a uniform block) "
                 "holds exactly for a uniform profile; the lattice profile is not "
                 "uniform (it thins towards the interface, Eq. (13)), and the fluxes "
                 "exp(-alpha/gamma) are dominated by the looser sites.")
    sec.text.append(text)


def _eq30_answer(lv, sec):
    """Where Eq. (30) (and Eq. (28)) is within 1e-3 of the lattice and of the mean field
    it approximates: a table, the long-time curves, the answer (exponential law only)."""
    if not lv.exponential:
        return
    cfg, ref, a0, B, g, D = lv.cfg, lv.ref, lv.a0, lv.B, lv.cfg.gamma, lv.cfg.D
    eq30_rows = []
    for label in ("Eq. (30)", "Eq. (30), k=2", "Eq. (28)"):
        c = lv.asym[label]
        ia, ib = _common(c, ref)
        d = np.abs(c.density[ia] - ref.density[ib])
        tw = first_time_within(ref.time[ib], d, 1e-3)
        eq30_rows.append([label, "lattice Eq. (9)", _fmt(d[-1], ".3g"),
                          f"never (up to t = {ref.time[ib][-1]:g})" if tw is None
                          else f"{tw:g}"])
    # against the mean field they approximate, up to mf_t_max
    tl = np.geomspace(1.0, cfg.mf_t_max, 15 * int(np.log10(cfg.mf_t_max)) + 1)
    a_mf = meanfield_density(tl, a0, B=B, gamma=g, D=D, k=1.0, law=cfg.law)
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
    sec.text.append(f"**Where does Eq. (30) become accurate to 1e-3?** Against the lattice: "
                    f"{r30[3]} (difference {r30[2]} at the last compared time). Against the "
                    f"k = 1 mean field it approximates: {rmf[3]} (difference {rmf[2]} at "
                    f"t - t0 = {cfg.mf_t_max:g}). Eq. (28), which keeps the dropped "
                    f"logarithms, is within 1e-3 of the mean field from "
                    f"{eq30_rows[4][3]}.")


def _knight_row(name, c, t0, sec):
    """The row of the Knight fit of one curve (time counted from t0)."""
    if c is None:
        return None
    sc = _shifted(c, t0, name)
    if np.count_nonzero(sc.time >= 1.0) < 6:
        return [name, f"curve ends at t = {c.time[-1]:g}, before t0 + 6 points"] + [""] * 6
    f = fit_knight_curve(sc.time, sc.density, t_min=1.0)
    v, e = f["value"], f["stderr"]
    sec.extra.setdefault("fits", {})[name] = f
    return ([name] + [f"{_fmt(v[p], '.5g')} ± {_fmt(e[p], '.2g')}" for p in PARAMS]
            + [_fmt(f["rms"], ".2g"),
               f"[{f['window'][0]:g}, {f['window'][1]:g}]" if f["n"] else "",
               "yes" if f["success"] else f["message"][:40]])


def _eq30_knight_check(lv, sec):
    """Eq. (30)'s exact Knight parameters (a row) and the check that the fitter recovers
    them from Eq. (30)'s own curve (in the bulk density a)."""
    ex = eq30_knight(lv.a0, B=lv.B, gamma=lv.cfg.gamma, D=lv.cfg.D, k=1.0)
    c30 = lv.asym["Eq. (30)"]
    fa = fit_knight_curve(c30.time - lv.t0, c30.info["a"], t_min=1.0)
    rel = max(abs(fa["value"][p] - ex[p]) / abs(ex[p]) for p in PARAMS)
    sec.checks.append(Check(name="Knight fit recovers Eq. (30)'s exact parameters",
                            value=float(rel), tolerance="<= 1e-4 relative",
                            passed=bool(rel <= 1e-4),
                            note="fit of the bulk density a(t) of Eq. (30)"))
    return (["Eq. (30) exact mapping (bulk density a, not B a/(B+a))"]
            + [_fmt(ex[p], ".5g") for p in PARAMS] + ["", "", ""])


def _granlog_knight_row(name, out, t0):
    """The row of granlog's own ``fit_knight`` on one of its runs (None if it failed)."""
    if not out.ok:
        return None
    ds = out.ds
    dsh = ds.sel(time=ds.time >= t0).assign_coords(time=lambda d: d.time - t0)
    gk = granlog_knight(dsh, t_min=1.0)
    label = f"{name}, granlog.fit_knight"
    if gk is None:
        return [label, "not available"] + [""] * 6
    if isinstance(gk, str):
        return [label, gk] + [""] * 6
    return ([label] + [f"{_fmt(gk['value'].get(p), '.5g')} ± "
                       f"{_fmt(gk['stderr'].get(p), '.2g')}" for p in PARAMS]
            + ["", f"[1, {float(dsh.time.max()):g}]",
               "yes" if gk["success"] else gk["message"][:40]])


def _knight_table(lv, sec):
    """Knight law Eq. (1) fitted to each curve, Eq. (30)'s exact mapping, granlog's fits."""
    fit_rows = []
    fit_curves = [("Eq. (9) (suite)", lv.ref), ("granlog ode", lv.ok_curves(lv.ode)),
                  ("granlog map", lv.ok_curves(lv.mp)), ("FiPy dz=1", lv.fipy)]
    fit_curves += [(c.name, c) for c in lv.mf.values()]
    fit_curves += [(c.name, c) for c in lv.asym.values()]
    for name, c in fit_curves:
        row = _knight_row(name, c, lv.t0, sec)
        fit_rows.append([name, lv.status.get(name, "not available")] + [""] * 6
                        if row is None else row)
    if lv.exponential:
        fit_rows.append(_eq30_knight_check(lv, sec))
    for name, out in (("granlog ode", lv.ode), ("granlog map", lv.mp)):
        row = _granlog_knight_row(name, out, lv.t0)
        if row is not None:
            fit_rows.append(row)
    fit_t_max = lv.cfg.t_max - lv.t0
    return Table(
        title="Knight law Eq. (1) fitted to each curve (time counted from t0)",
        headers=["curve"] + list(PARAMS) + ["rms", "window t - t0", "converged"],
        rows=fit_rows,
        note=f"Window t - t0 in [1, {fit_t_max:g}]; scipy least_squares, standard errors from the "
             "Jacobian. G and tau drift with the window (docs/fitting.md).")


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
    rho0 = initial_profile(cfg.L, cfg.seed, cfg.low, cfg.high)
    lv = _scene_times(cfg, rho0, "Radau" if cfg.L <= 128 else "BDF")
    _lattice_solves(lv, rho0, sec)
    _lattice_checks(lv, sec)
    if fipy_section is not None:
        lv.fipy = fipy_section.curves.get(fipy_name(cfg.L, cfg.law))
    _suite_meanfield(lv, sec)
    _granlog_meanfield(lv, sec)
    _granlog_asymptotic(lv, sec)

    curves = _table_curves(lv, sec)
    sec.tables += [_density_table(lv, curves), _difference_table(lv, curves),
                   _interface_table(lv, curves), _profile_table(lv)]
    _prefactor_answer(lv, sec)
    _eq30_answer(lv, sec)
    sec.tables.append(_knight_table(lv, sec))

    sec.extra.update(t0=lv.t0, B=lv.B, a0=lv.a0, a0_g=lv.a0_g, times=lv.times,
                     status=lv.status, prof_times=lv.prof_times, method=lv.method,
                     late_start=lv.late_start)
    sec.seconds = _time.perf_counter() - t_start
    return sec
