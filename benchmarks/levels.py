"""Levels: run time against the distance to the map, for every level of the model.

The question users ask (issue 18): how far from the paper's numerics, the exact map
Eq. (10), does each cheaper level take me, and for how much time? Measured in one run:

1. **Levels** on the paper scene (L = 1024, gamma = 1, D = 1, exponential, origin =
   gap, 4 seeds, t to 1e6; quick: L = 128, 2 seeds, t to 1e5): the wall time of
   ``granlog.run`` for the map, the ode at several rtol (atol = rtol 1e-4), the mean
   field at k = 1, 2 and the k fitted to the map (least squares of density over t >= 1e4),
   the asymptotic law Eq. (30), and the hybrid at several t_switch, against
   max |density - map| over the seeds and (a) every output time, (b) t >= 1e4, (c) the
   last time. Every solver is on its own output clock (time since its own gap origin),
   as a user would compare them. The wall time is the best of the repeats.
2. **Hybrid against the map at t = 1e7**: the same scene to t = 1e7 (quick: L = 128 to
   1e6), where the pure map is feasible (minutes): the hybrid's error against it over
   t >= t_switch and at the last time, and its speed-up over the map, for t_switch from
   1e3 to 1e5. Goal: map-accurate to 1e-6 at t = 1e7 at least 10x faster than the map.

The machine is shared: the load average is recorded at the start and the end.
``granlog bench --only levels [--quick] -o bench-out``; writes ``levels.md``,
``levels.json`` and ``levels.png`` into ``bench-out/levels``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from granlog.outputs import save_figure

from ._report import conditions, describe, load, record, write_results

__all__ = ["main", "SIZES"]

#: (L, seeds, t_max of (1), t_max of (2), n_times per decade)
SIZES = {"full": (1024, 4, 1e6, 1e7, 10), "quick": (128, 2, 1e5, 1e6, 6)}
#: rtol of the ode in (1)
RTOLS = {"full": (1e-3, 1e-5, 1e-7, 1e-9), "quick": (1e-3, 1e-6, 1e-9)}
#: t_switch of the hybrid in (1) and (2)
SWITCHES = {"full": (1e3, 3e3, 1e4, 3e4, 1e5), "quick": (1e3, 1e4, 1e5)}
#: errors are also reported from this time on ("late")
LATE = 1e4
#: the goal of (2)
GOAL_ERROR, GOAL_SPEEDUP = 1e-6, 10.0


def _scene(quick, t_max, **kw):
    import granlog

    L, seeds, _, _, per_decade = SIZES["quick" if quick else "full"]
    n_times = int(round(per_decade * math.log10(t_max))) + 1
    return granlog.Scene(L=L, gamma=1.0, D=1.0, seeds=seeds, origin="gap", t_max=t_max,
                         n_times=n_times, **kw)


def _timed(scene, repeats):
    import granlog

    best, ds = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        ds = granlog.run(scene, progress=False)
        best = min(best, time.perf_counter() - t0)
    return best, ds


def _errors(ds, ref, t_from=0.0):
    """max |density - map| on the map's output times (solvers on other clocks:
    interpolated in log t; the map's t = 0 is compared where the solver has it)."""
    t = ref["time"].values
    got = ds["density"].values
    tg = ds["time"].values
    if not np.array_equal(tg, t):
        got = np.array([np.interp(np.log1p(t), np.log1p(tg), g) for g in got])
    d = np.abs(got - ref["density"].values)
    d = np.where(np.isfinite(d), d, np.inf)
    keep = t >= t_from
    return {"all": float(d.max()), "late": float(d[:, t >= LATE].max()) if np.any(
        t >= LATE) else math.nan, "last": float(d[:, -1].max()),
        "from": float(d[:, keep].max())}


def _fit_k(ref, quick):
    """The mean-field prefactor k that fits the map: least squares of density, t >= LATE."""
    from scipy.optimize import minimize_scalar

    import granlog

    t = ref["time"].values
    late = t >= LATE
    target = ref["density"].values[:, late]
    base = _scene(quick, float(t[-1]), solver="meanfield", times=t[late].tolist())

    def cost(logk):
        ds = granlog.run(base.replace(meanfield_prefactor=float(np.exp(logk))),
                         progress=False)
        return float(np.sum((ds["density"].values - target) ** 2))

    t0 = time.perf_counter()
    res = minimize_scalar(cost, bounds=(math.log(0.1), math.log(50.0)), method="bounded",
                          options={"xatol": 1e-4})
    return float(np.exp(res.x)), time.perf_counter() - t0


def _levels(quick):
    L, seeds, t_max, _, _ = SIZES["quick" if quick else "full"]
    size = "quick" if quick else "full"
    rows = []
    t_map, ref = _timed(_scene(quick, t_max), 1 if not quick else 2)
    rows.append({"level": "map", "label": "map (reference)", "wall_s": t_map,
                 "errors": {"all": 0.0, "late": 0.0, "last": 0.0}})
    for rtol in RTOLS[size]:
        w, ds = _timed(_scene(quick, t_max, solver="ode", rtol=rtol, atol=rtol * 1e-4), 2)
        rows.append({"level": "ode", "label": f"ode rtol={rtol:g}", "rtol": rtol,
                     "wall_s": w, "errors": _errors(ds, ref)})
    k_fit, fit_s = _fit_k(ref, quick)
    for k, label in ((1.0, "meanfield k=1"), (2.0, "meanfield k=2"),
                     (k_fit, f"meanfield k={k_fit:.2f} (fitted)")):
        w, ds = _timed(_scene(quick, t_max, solver="meanfield", meanfield_prefactor=k), 3)
        rows.append({"level": "meanfield", "label": label, "k": k, "wall_s": w,
                     "errors": _errors(ds, ref)})
    w, ds = _timed(_scene(quick, t_max, solver="asymptotic"), 3)
    rows.append({"level": "asymptotic", "label": "asymptotic Eq. (30)", "wall_s": w,
                 "errors": _errors(ds, ref)})
    for ts in SWITCHES[size]:
        if ts >= t_max:
            continue
        w, ds = _timed(_scene(quick, t_max, solver="hybrid", t_switch=ts), 2)
        rows.append({"level": "hybrid", "label": f"hybrid t_switch={ts:g}", "t_switch": ts,
                     "wall_s": w, "errors": _errors(ds, ref)})
    return {"L": L, "seeds": seeds, "t_max": t_max, "times": int(ref.sizes["time"]),
            "rows": rows, "k_fitted": k_fit, "k_fit_s": fit_s}


def _hybrid_long(quick):
    L, seeds, _, t_max, _ = SIZES["quick" if quick else "full"]
    t_map, ref = _timed(_scene(quick, t_max), 1)
    rows = []
    for ts in SWITCHES["quick" if quick else "full"]:
        w, ds = _timed(_scene(quick, t_max, solver="hybrid", t_switch=ts), 2)
        e = _errors(ds, ref, t_from=ts)
        before = ref["time"].values <= ts
        same = bool(np.array_equal(ds["density"].values[:, before],
                                   ref["density"].values[:, before]))
        rows.append({"t_switch": ts, "wall_s": w, "speedup": t_map / w,
                     "error_after_switch": e["from"], "error_last": e["last"],
                     "bitwise_before_switch": same,
                     "meets_goal": bool(e["last"] <= GOAL_ERROR and t_map / w >= GOAL_SPEEDUP)})
    w, ds = _timed(_scene(quick, t_max, solver="ode"), 1)
    e = _errors(ds, ref)
    ode = {"wall_s": w, "speedup": t_map / w, "error_last": e["last"], "error_late": e["late"],
           "error_all": e["all"]}
    return {"L": L, "seeds": seeds, "t_max": t_max, "map_wall_s": t_map, "rows": rows,
            "ode": ode}


def _plot(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lv, hy = res["levels"], res["hybrid"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = {"ode": "tab:blue", "meanfield": "tab:green", "asymptotic": "tab:red",
              "hybrid": "tab:purple"}
    floor = 1e-12
    for r in lv["rows"]:
        if r["level"] == "map":
            ax[0].axvline(r["wall_s"], color="k", ls=":", label="map (the reference)")
            continue
        e = max(r["errors"]["late"], floor)
        ax[0].loglog(r["wall_s"], e, "o", color=colors[r["level"]])
        ax[0].annotate(r["label"], (r["wall_s"], e), fontsize=6, xytext=(3, 2),
                       textcoords="offset points")
    ax[0].set_xlabel("wall time of granlog.run (s)")
    ax[0].set_ylabel(f"max |density - map|, t >= {LATE:g}")
    ax[0].set_title(f"L = {lv['L']}, {lv['seeds']} seeds, origin = gap, t to {lv['t_max']:g}")
    ax[0].legend(fontsize=7)
    ts = [r["t_switch"] for r in hy["rows"]]
    ax[1].loglog(ts, [max(r["error_after_switch"], floor) for r in hy["rows"]], "o-",
                 label="max over t >= t_switch")
    ax[1].loglog(ts, [max(r["error_last"], floor) for r in hy["rows"]], "s-",
                 label=f"at t = {hy['t_max']:g}")
    ax[1].axhline(GOAL_ERROR, color="gray", ls="--", lw=0.8, label="goal 1e-6")
    ax[1].set_xlabel("t_switch")
    ax[1].set_ylabel("hybrid: max |density - map|")
    tw = ax[1].twinx()
    tw.semilogx(ts, [r["speedup"] for r in hy["rows"]], "^:", color="tab:orange")
    tw.set_ylabel("speed-up over the map", color="tab:orange")
    ax[1].set_title(f"hybrid to t = {hy['t_max']:g} (L = {hy['L']}, {hy['seeds']} seeds)")
    ax[1].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def _markdown(res):
    lv, hy, m = res["levels"], res["hybrid"], res["machine"]
    q = " --quick" if res["quick"] else ""
    lines = [
        "# Levels: wall time against the distance to the map",
        "",
        f"Command: `granlog bench --only levels{q} -o bench-out`",
        "",
        describe(m),
        "",
        f"## Every level against the map: L = {lv['L']}, gamma = 1, D = 1, origin = gap, "
        f"{lv['seeds']} seeds, t to {lv['t_max']:g} ({lv['times']} output times)",
        "",
        "| level | wall (s) | x map | max err, all t | max err, t >= 1e4 | err at t_max |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    t_map = lv["rows"][0]["wall_s"]
    for r in lv["rows"]:
        e = r["errors"]
        lines.append(f"| {r['label']} | {r['wall_s']:.3g} | {r['wall_s'] / t_map:.3g} | "
                     f"{e['all']:.2g} | {e['late']:.2g} | {e['last']:.2g} |")
    lines += [
        "",
        f"The fitted k ({lv['k_fitted']:.3f}) is the least-squares fit of the mean field to "
        f"the map's density over t >= 1e4 (it needs the map run; the fit took "
        f"{lv['k_fit_s']:.2f} s). Each solver is on its own clock (time since its own gap "
        "origin); off the map's output times a solver is interpolated in log t.",
        "",
        f"## The hybrid to t = {hy['t_max']:g} against the pure map (L = {hy['L']}, "
        f"{hy['seeds']} seeds, origin = gap; the map took {hy['map_wall_s']:.1f} s)",
        "",
        "| t_switch | wall (s) | speed-up over the map | max err, t >= t_switch | "
        f"err at t = {hy['t_max']:g} | bitwise the map before | goal met |",
        "|---:|---:|---:|---:|---:|---|---|",
    ]
    for r in hy["rows"]:
        lines.append(f"| {r['t_switch']:g} | {r['wall_s']:.3g} | {r['speedup']:.1f} | "
                     f"{r['error_after_switch']:.2g} | {r['error_last']:.2g} | "
                     f"{r['bitwise_before_switch']} | {r['meets_goal']} |")
    o = hy["ode"]
    lines += [
        f"| (ode alone) | {o['wall_s']:.3g} | {o['speedup']:.1f} | {o['error_late']:.2g} "
        f"(t >= 1e4) | {o['error_last']:.2g} | | |",
        "",
        f"Goal: error <= {GOAL_ERROR:g} at t = {hy['t_max']:g} and >= {GOAL_SPEEDUP:g}x "
        f"faster than the map: {res['goal']}.",
        "",
    ]
    return "\n".join(lines)


def main(out_dir, quick=False):
    """Run the measurements and write levels.md/json/png into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load_start = load()
    levels = _levels(quick)
    hybrid = _hybrid_long(quick)
    best = [r for r in hybrid["rows"] if r["meets_goal"]]
    goal = (f"met (t_switch = {best[0]['t_switch']:g}: error {best[0]['error_last']:.2g}, "
            f"{best[0]['speedup']:.0f}x)" if best else "NOT met")
    res = {"machine": record(load_start),
           "levels": levels, "hybrid": hybrid, "quick": quick, "goal": goal}
    write_results(out, "levels", res, _markdown(res), lambda png: _plot(res, png))
    res["summary"] = (f"hybrid to t = {hybrid['t_max']:g}: goal (<= 1e-6 at the end, >= 10x "
                      f"faster than the map) {goal}; " + conditions(res["machine"]))
    return res


if __name__ == "__main__":  # pragma: no cover
    print(main(sys.argv[1] if len(sys.argv) > 1 else "bench-out/levels",
               quick="--quick" in sys.argv)["summary"])
