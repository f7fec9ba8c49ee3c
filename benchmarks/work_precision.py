"""Work-precision benchmark: error of ``density(t)`` against run time, every solver.

For one fixed initial profile (seed 0, uniform densities on [0, 1]; L = 1024,
gamma = 1, D = 1, exponential mobility, origin = "start"), ``density(t)`` at
log-spaced times from 1 to t_max = 1e8 is compared with a tight reference of Eq. (9):
two independent integrations at rtol ~1e-11 (granlog's RODAS4 at rtol = 1e-12 and
SUNDIALS CVODE BDF through scikit-sundae at rtol = 1e-11, or ODEPACK LSODA through
scipy when scikit-sundae is missing), whose agreement is reported. Measured:

- ``ode`` (granlog's RODAS4) at several rtol (atol = rtol * 1e-4);
- scipy ``solve_ivp`` BDF with the same compiled right-hand side and the same analytic
  Jacobian (sparse), the peer;
- CVODE BDF with a banded analytic Jacobian, when scikit-sundae is installed;
- the map Eq. (10), which is Eq. (9) by forward Euler at dt = 1: its "error" is the
  difference between the two models (only when ``granlog.solvers.map`` exists);
- ``meanfield`` (Eq. (23), k = 1) and ``asymptotic`` (Eq. (30)).

Times are the minimum over several runs after a warm-up run (the map, at 1e11 site
updates, runs once). Failures are listed as failures. Outputs in ``out_dir``:
``work_precision.md`` (table), ``work_precision.json`` (the data, also read by
``solver = "auto"`` when copied to ``granlog/data/work_precision.json``) and
``work_precision.png`` (log-log plot).

Run: ``granlog bench --only work-precision -o bench-out`` (or
``python -m granlog_benchmarks.work_precision bench-out [--quick]``).
"""

from __future__ import annotations

import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from granlog.outputs import save_figure, write_text

__all__ = ["main", "CONFIG", "QUICK_CONFIG", "ship", "replot"]

#: The benchmark's scene (full run).
CONFIG = {
    "L": 1024,
    "gamma": 1.0,
    "D": 1.0,
    "mobility": "exponential",
    "seed": 0,
    "low": 0.0,
    "high": 1.0,
    "t_max": 1e8,
    "n_times": 33,
    "late_from": 1e4,
    "ode_rtols": [1e-3, 3e-4, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10],
    "bdf_rtols": [1e-5, 1e-6, 1e-7, 1e-8],
    "cvode_rtols": [1e-6, 1e-8, 1e-10],
    "repeats": 3,
    "ref_rtol": 1e-12,
    "ref2_rtol": 1e-11,
}
#: The quick variant (< 1 min): a smaller lattice and a shorter time.
QUICK_CONFIG = dict(
    CONFIG,
    L=128,
    t_max=1e6,
    n_times=19,
    late_from=1e3,
    ode_rtols=[1e-4, 1e-6, 1e-8],
    bdf_rtols=[1e-6],
    cvode_rtols=[1e-8],
    repeats=2,
    ref_rtol=1e-11,
    ref2_rtol=1e-11,
)

ATOL_FACTOR = 1e-4


# --------------------------------------------------------------------- helpers
def _times(cfg):
    """Log-spaced output times from 1 to t_max, rounded to whole steps (for the map)."""
    return np.unique(np.round(np.logspace(0.0, math.log10(cfg["t_max"]), cfg["n_times"])))


def _initial(cfg):
    return np.random.default_rng(cfg["seed"]).uniform(cfg["low"], cfg["high"], cfg["L"])


def _scene(cfg, solver, **kw):
    from granlog import Scene

    return Scene(L=cfg["L"], gamma=cfg["gamma"], D=cfg["D"], mobility=cfg["mobility"],
                 seeds=[cfg["seed"]], low=cfg["low"], high=cfg["high"], solver=solver,
                 t_max=cfg["t_max"], **kw)


def _timed(fn, repeats, warmup=True):
    """Run ``fn`` once to warm up (if ``warmup``), then ``repeats`` times (>= 1).

    Returns the minimum CPU time of the process (``time.process_time``: every solver
    here runs on one thread, and CPU time is what a shared machine does not inflate),
    the minimum wall time, and the last value.
    """
    if warmup:
        fn()
    best_cpu = best_wall = math.inf
    value = None
    for _ in range(max(1, repeats)):
        c0, w0 = time.process_time(), time.perf_counter()
        value = fn()
        best_cpu = min(best_cpu, time.process_time() - c0)
        best_wall = min(best_wall, time.perf_counter() - w0)
    return best_cpu, best_wall, value


def _density_from_profiles(y, B):
    from granlog.observables import center_of_mass, mean_density

    return mean_density(B, center_of_mass(y))


def _compiled_model(cfg):
    """Compiled right-hand side and analytic Jacobian (granlog's kernels) for peers."""
    from granlog.kernels import ode as K

    L = cfg["L"]
    D, ig, law = cfg["D"], 1.0 / cfg["gamma"], K.LAW_CODES[cfg["mobility"]]
    F, P, Q = np.zeros(L + 1), np.zeros(L + 1), np.zeros(L + 1)
    jac = np.zeros((4, L))

    def rhs(t, y, out=None):
        out = np.empty(L) if out is None else out
        K.rhs(y, D, ig, law, F, out)
        return out

    def jac_diagonals(y):
        K.rhs_jac(y, D, ig, law, F, P, Q, jac[3], jac[0], jac[1, : L - 1], jac[2, : L - 1])
        return jac[0], jac[1, : L - 1], jac[2, : L - 1]

    return rhs, jac_diagonals


def _solve(name, scene, y0, times):
    """Solver ``name`` on ``y0`` with the parameters of ``scene``."""
    from granlog.solvers.base import Problem, get_solver

    return get_solver(name).solve(Problem.from_scene(scene, y0, times))


def _run_ode(cfg, rtol, atol):
    sc = _scene(cfg, "ode", rtol=rtol, atol=atol)
    y0 = _initial(cfg)[None, :]
    times = _times(cfg)

    def go():
        return _solve("ode", sc, y0, times)

    return go


def _run_scipy_bdf(cfg, rtol, atol):
    import scipy.sparse as sp
    from scipy.integrate import solve_ivp

    L = cfg["L"]
    rhs, jd = _compiled_model(cfg)
    rows = np.concatenate([np.arange(L), np.arange(1, L), np.arange(L - 1)])
    cols = np.concatenate([np.arange(L), np.arange(L - 1), np.arange(1, L)])

    def jac(t, y):
        d, lo, up = jd(y)
        return sp.csc_matrix((np.concatenate([d, lo, up]), (rows, cols)), shape=(L, L))

    y0 = _initial(cfg)
    times = _times(cfg)

    def go():
        r = solve_ivp(rhs, (0.0, times[-1]), y0, method="BDF", t_eval=times, rtol=rtol,
                      atol=atol, jac=jac)
        if r.status != 0:
            raise RuntimeError(f"solve_ivp BDF: {r.message}")
        return r

    return go


def _have_sundae():
    try:
        import sksundae  # noqa: F401
    except ImportError:
        return False
    return True


def _run_cvode(cfg, rtol, atol):
    import sksundae as sun

    L = cfg["L"]
    rhs, jd = _compiled_model(cfg)
    i0, i1 = np.arange(L), np.arange(L - 1)

    def f(t, y, yp):
        rhs(t, y, yp)

    def jfn(t, y, yp, JJ):
        d, lo, up = jd(y)
        JJ[i0, i0] = d
        JJ[i1 + 1, i1] = lo
        JJ[i1, i1 + 1] = up

    y0 = _initial(cfg)
    tspan = np.concatenate([[0.0], _times(cfg)])

    def go():
        s = sun.cvode.CVODE(f, jacfn=jfn, linsolver="band", lband=1, uband=1, rtol=rtol,
                            atol=atol, max_num_steps=10**8)
        r = s.solve(tspan, y0)
        if not r.success:
            raise RuntimeError(f"CVODE: {r.message}")
        return r.y[1:]

    return go


def _run_lsoda(cfg, rtol, atol):
    from scipy.integrate import solve_ivp

    rhs, _ = _compiled_model(cfg)
    y0 = _initial(cfg)
    times = _times(cfg)
    r = solve_ivp(rhs, (0.0, times[-1]), y0, method="LSODA", t_eval=times, rtol=rtol,
                  atol=atol, lband=1, uband=1)
    if r.status != 0:
        raise RuntimeError(f"LSODA: {r.message}")
    return r.y.T


def _reference(cfg, out_dir):
    """Density of Eq. (9) at the benchmark times from two independent tight methods."""
    key = {k: cfg[k] for k in ("L", "gamma", "D", "mobility", "seed", "low", "high",
                               "t_max", "n_times", "ref_rtol", "ref2_rtol")}
    cache = Path(out_dir) / "work_precision_reference.json"
    if cache.exists():
        data = json.loads(cache.read_text())
        if data.get("key") == key:
            return data
    B = _initial(cfg).sum()
    t0 = time.perf_counter()
    r1 = _run_ode(cfg, cfg["ref_rtol"], cfg["ref_rtol"] * 1e-4)()
    s1 = time.perf_counter() - t0
    d1 = r1.density[0]
    t0 = time.perf_counter()
    if _have_sundae():
        y2 = _run_cvode(cfg, cfg["ref2_rtol"], cfg["ref2_rtol"] * 1e-4)()
        name2 = f"CVODE BDF (scikit-sundae), banded analytic Jacobian, rtol {cfg['ref2_rtol']:g}"
    else:
        y2 = _run_lsoda(cfg, cfg["ref2_rtol"], cfg["ref2_rtol"] * 1e-4)
        name2 = f"LSODA (scipy), banded finite-difference Jacobian, rtol {cfg['ref2_rtol']:g}"
    s2 = time.perf_counter() - t0
    d2 = _density_from_profiles(y2, B)
    data = {
        "key": key,
        "density": d1.tolist(),
        "methods": [f"granlog ode (RODAS4), rtol {cfg['ref_rtol']:g}", name2],
        "seconds": [s1, s2],
        "agreement": float(np.max(np.abs(d1 - d2))),
    }
    write_text(cache, json.dumps(data))
    return data


def _errors(d, ref, times, late_from):
    d = np.asarray(d, dtype=np.float64)
    diff = np.abs(d - ref)
    if not np.all(np.isfinite(diff)):
        e_all = math.inf
    else:
        e_all = float(diff.max())
    late = times >= late_from
    dl = diff[late]
    e_late = float(dl.max()) if np.all(np.isfinite(dl)) else math.inf
    return e_all, e_late


def _entry(solver, label, **kw):
    e = {"solver": solver, "label": label, "status": "ok", "message": ""}
    e.update(kw)
    return e


def _measure(cfg, out_dir, log):
    times = _times(cfg)
    ref_data = _reference(cfg, out_dir)
    ref = np.asarray(ref_data["density"])
    log(f"reference: {ref_data['methods']} agree to {ref_data['agreement']:.2g}")
    B = _initial(cfg).sum()
    late = cfg["late_from"]
    reps = cfg["repeats"]
    entries = []

    def record(solver, label, go, to_density, repeats=reps, warmup=True, **kw):
        try:
            sec, wall, val = _timed(go, repeats, warmup)
            e_all, e_late = _errors(to_density(val), ref, times, late)
            ent = _entry(solver, label, seconds=sec, wall_seconds=wall, error=e_all,
                         error_late=e_late, **kw)
        except Exception as exc:  # noqa: BLE001 (a failure is a result here)
            ent = _entry(solver, label, seconds=math.nan, wall_seconds=math.nan,
                         error=math.inf, error_late=math.inf, status="failed",
                         message=f"{type(exc).__name__}: {exc}"[:400], **kw)
        entries.append(ent)
        log(f"{label}: {ent['status']} {ent['seconds']:.4g} s, error {ent['error']:.3g}")
        return ent

    for rtol in cfg["ode_rtols"]:
        atol = rtol * ATOL_FACTOR
        ent = record("ode", f"ode rtol={rtol:g}", _run_ode(cfg, rtol, atol),
                     lambda r: r.density[0], rtol=rtol, atol=atol)
        if ent["status"] == "ok":
            r = _run_ode(cfg, rtol, atol)()
            ent["steps"] = int(r.attrs["steps"])
            ent["rejected"] = int(r.attrs["rejected"])
    for rtol in cfg["bdf_rtols"]:
        atol = rtol * ATOL_FACTOR
        record("scipy-bdf", f"solve_ivp BDF rtol={rtol:g}", _run_scipy_bdf(cfg, rtol, atol),
               lambda r: _density_from_profiles(r.y.T, B), repeats=max(1, reps - 1),
               rtol=rtol, atol=atol)
    if _have_sundae():
        for rtol in cfg["cvode_rtols"]:
            atol = rtol * ATOL_FACTOR
            record("cvode", f"CVODE BDF rtol={rtol:g}", _run_cvode(cfg, rtol, atol),
                   lambda y: _density_from_profiles(y, B), repeats=max(1, reps - 1),
                   rtol=rtol, atol=atol)
    # 1e11 site updates at full size: one run, after a short warm-up of the kernel
    sc = _scene(cfg, "map")
    y0 = _initial(cfg)[None, :]
    _solve("map", sc, y0, times[:2])
    record("map", "map (Eq. 10, dt = 1)", lambda: _solve("map", sc, y0, times),
           lambda r: r.density[0], repeats=1, warmup=False)
    y0 = _initial(cfg)[None, :]
    record("meanfield", "meanfield (Eq. 23, k = 1)",
           lambda: _solve("meanfield", _scene(cfg, "meanfield"), y0, times),
           lambda r: r.density[0])
    # the dH/dt balance's prefactor, for information (auto keeps the scene's k)
    record("meanfield-k2", "meanfield (Eq. 23, k = 2)",
           lambda: _solve("meanfield", _scene(cfg, "meanfield", meanfield_prefactor=2.0), y0,
                                   times),
           lambda r: r.density[0])
    ent = record("asymptotic", "asymptotic (Eq. 30)",
                 lambda: _solve("asymptotic", _scene(cfg, "asymptotic"), y0, times),
                 lambda r: r.density[0])
    va = _solve("asymptotic", _scene(cfg, "asymptotic"), y0, times).attrs["valid_from"]
    ent["valid_from"] = float(va)
    if ent["status"] == "ok" and not math.isfinite(ent["error"]):
        ent["status"] = "failed"
        ent["message"] = (f"Eq. (30) is <= 0 (undefined) before t = {va:.4g}; error from "
                          f"t = {late:g} on: {ent['error_late']:.3g}")
    return entries, ref_data


def _speedup(entries):
    """Time of scipy BDF over the time of ode at equal error (log-log interpolation)."""
    ode = sorted((e["error"], e["seconds"]) for e in entries
                 if e["solver"] == "ode" and e["status"] == "ok" and e["error"] > 0)
    out = []
    if len(ode) < 2:
        return out
    le = np.log([o[0] for o in ode])
    ls = np.log([o[1] for o in ode])
    for e in entries:
        if e["solver"] != "scipy-bdf" or e["status"] != "ok" or e["error"] <= 0:
            continue
        x = math.log(e["error"])
        if x < le[0]:
            continue  # more accurate than any ode run measured
        # above the loosest ode run: take that run's time (ode is then more accurate)
        t_ode = math.exp(float(np.interp(x, le, ls))) if x <= le[-1] else ode[-1][1]
        out.append({"bdf_rtol": e["rtol"], "error": e["error"], "bdf_seconds": e["seconds"],
                    "ode_seconds_at_equal_error": t_ode, "ratio": e["seconds"] / t_ode})
    return out


def _goal(entries, cfg):
    ok = [e for e in entries if e["solver"] == "ode" and e["status"] == "ok"
          and e["error"] <= 1e-7]
    if not ok:
        return {"met": False, "text": "no ode run reached error <= 1e-7"}
    best = min(ok, key=lambda e: e["seconds"])
    full = cfg["L"] == 1024 and cfg["t_max"] >= 1e8
    met = best["seconds"] <= 0.5 and full
    text = (f"ode reaches t = {cfg['t_max']:g} at L = {cfg['L']} with max error "
            f"{best['error']:.2g} <= 1e-7 in {best['seconds']:.3f} s of CPU "
            f"(rtol = {best['rtol']:g})")
    if not full:
        text += "; the 0.5 s goal (L = 1024, t = 1e8) is checked by the full run"
    return {"met": bool(met), "rtol": best["rtol"], "seconds": best["seconds"],
            "error": best["error"], "text": text}


def _write_md(path, result):
    cfg = result["config"]
    ref = result["reference"]
    lines = [
        "# Work-precision: error of density(t) against run time",
        "",
        f"Scene: L = {cfg['L']}, gamma = {cfg['gamma']}, D = {cfg['D']}, "
        f"{cfg['mobility']} mobility, seed {cfg['seed']} (uniform [{cfg['low']}, "
        f"{cfg['high']}]), origin = start; {cfg['n_times']} log-spaced times from 1 to "
        f"{cfg['t_max']:g}.",
        "",
        f"Reference: {ref['methods'][0]} and {ref['methods'][1]}; they agree to "
        f"{ref['agreement']:.2g} in density.",
        "",
        f"Error = max |density - reference| over all times (and over t >= "
        f"{cfg['late_from']:g}); time = CPU time of the process, min of {cfg['repeats']} "
        "runs after a warm-up (peers: one fewer; the map: one run); wall time beside it "
        "(inflated when the machine is shared).",
        "",
        "| solver | setting | CPU (s) | wall (s) | steps | max error | error t >= late "
        "| status |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for e in result["entries"]:
        setting = f"rtol {e['rtol']:g}, atol {e['atol']:g}" if "rtol" in e else ""
        sec = "" if not math.isfinite(e["seconds"]) else f"{e['seconds']:.4g}"
        wall = "" if not math.isfinite(e["wall_seconds"]) else f"{e['wall_seconds']:.4g}"
        steps = str(e.get("steps", ""))
        status = e["status"] + (f" ({e['message']})" if e["message"] else "")
        lines.append(f"| {e['label']} | {setting} | {sec} | {wall} | {steps} | "
                     f"{e['error']:.3g} | {e['error_late']:.3g} | {status} |")
    lines += ["", f"Goal: {result['goal']['text']}" + (" (met)" if result["goal"]["met"]
                                                       else " (not met)"),
              "", "Speed-up over scipy solve_ivp BDF (same rhs and analytic Jacobian) at "
              "equal error (ode time interpolated log-log between its runs):"]
    for s in result["speedup"]:
        lines.append(f"- error {s['error']:.2g}: solve_ivp BDF {s['bdf_seconds']:.3g} s, "
                     f"ode {s['ode_seconds_at_equal_error']:.3g} s -> {s['ratio']:.0f}x")
    lines += ["", f"Machine: {result['machine']}", ""]
    write_text(path, "\n".join(lines))


def _plot(path, result):
    result = _unfinite(result)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = {"ode": ("o-", "C0"), "scipy-bdf": ("s-", "C1"), "cvode": ("^-", "C2"),
              "map": ("D", "C3"), "meanfield": ("v", "C4"), "meanfield-k2": ("^", "C6"),
              "asymptotic": ("P", "C5")}
    fig, ax = plt.subplots(figsize=(7, 5))
    ok = [e for e in result["entries"] if e["status"] == "ok" and math.isfinite(e["error"])]
    finite_errs = [e["error"] for e in ok if e["error"] > 0]
    top = max(finite_errs) * 3 if finite_errs else 1.0
    for solver, (fmt, color) in styles.items():
        pts = [e for e in ok if e["solver"] == solver]
        if pts:
            pts.sort(key=lambda e: e["error"])
            ax.loglog([e["seconds"] for e in pts], [max(e["error"], 1e-16) for e in pts],
                      fmt, color=color, label=pts[0]["label"].split(" rtol")[0])
        bad = [e for e in result["entries"] if e["solver"] == solver and e not in ok]
        for e in bad:
            x = e["seconds"] if math.isfinite(e["seconds"]) else None
            if x is not None:
                ax.loglog([x], [top], "x", color=color, ms=10)
                ax.annotate(f"{e['label']}: undefined/failed", (x, top), fontsize=7,
                            color=color)
    for e in result["entries"]:  # an entry undefined early on: show its late error
        if e["solver"] == "asymptotic" and math.isfinite(e.get("error_late") or math.inf):
            ax.loglog([e["seconds"]], [e["error_late"]], "P", mfc="none",
                      color=styles["asymptotic"][1],
                      label=f"asymptotic, t >= {result['config']['late_from']:g} only")
    agree = result["reference"]["agreement"]
    ax.set_ylim(bottom=agree / 30)
    ax.axhspan(agree / 30, agree, color="grey", alpha=0.15, lw=0)
    ax.text(ax.get_xlim()[0] * 1.5 if ax.get_xlim()[0] > 0 else 1e-4, agree * 1.3,
            f"reference methods agree to {agree:.1g}", fontsize=7, color="grey")
    ax.axhline(1e-7, color="grey", lw=0.8, ls=":")
    ax.axvline(0.5, color="grey", lw=0.8, ls=":")
    cfg = result["config"]
    ax.set_xlabel("CPU time (s, min of repeats)")
    ax.set_ylabel("max |density - reference|")
    ax.set_title(f"Work-precision, L = {cfg['L']}, t up to {cfg['t_max']:g}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def main(out_dir, quick=False):
    """Run the work-precision benchmark and write its table, data and plot.

    Parameters
    ----------
    out_dir : str or Path
        Folder for ``work_precision.md``, ``work_precision.json``, ``work_precision.png``
        (and a cached reference, reused when the configuration is unchanged).
    quick : bool
        Smaller sizes (L = 128, t up to 1e6; under a minute).

    Returns
    -------
    dict
        The data written to the JSON file, with a one-line ``summary``.
    """
    cfg = QUICK_CONFIG if quick else CONFIG
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log_lines = []

    def log(msg):
        log_lines.append(msg)

    entries, ref = _measure(cfg, out, log)
    result = {
        "config": {k: v for k, v in cfg.items()},
        "quick": bool(quick),
        "reference": {k: ref[k] for k in ("methods", "seconds", "agreement")},
        "entries": entries,
        "machine": f"{platform.machine()}, {platform.python_implementation()} "
                   f"{platform.python_version()}, {platform.system()}",
    }
    result["speedup"] = _speedup(entries)
    result["goal"] = _goal(entries, cfg)
    ratios = [s["ratio"] for s in result["speedup"]]
    result["summary"] = result["goal"]["text"] + (
        f"; {min(ratios):.0f}x-{max(ratios):.0f}x faster than solve_ivp BDF at equal error"
        if ratios else "")
    write_text(out / "work_precision.json",
        json.dumps(_finite(result), indent=2, allow_nan=False))
    _write_md(out / "work_precision.md", result)
    _plot(out / "work_precision.png", result)
    return result


def _finite(x):
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    return x


def _unfinite(result):
    """Inverse of :func:`_finite` for the numbers the plot reads (None -> inf / nan)."""
    out = dict(result)
    ents = []
    for e in result["entries"]:
        e = dict(e)
        for k in ("error", "error_late"):
            e[k] = math.inf if e.get(k) is None else e[k]
        for k in ("seconds", "wall_seconds"):
            e[k] = math.nan if e.get(k) is None else e[k]
        ents.append(e)
    out["entries"] = ents
    return out


def replot(json_path, png_path=None):
    """Redraw the PNG from a written ``work_precision.json``."""
    src = Path(json_path)
    _plot(png_path or src.with_suffix(".png"), json.loads(src.read_text()))


def ship(json_path, package_dir=None):
    """Copy a (full) benchmark JSON to ``granlog/data/work_precision.json`` for ``auto``."""
    src = Path(json_path)
    data = json.loads(src.read_text())
    if data.get("quick"):
        raise ValueError(f"{src} is from a quick run: ship a full run's table")
    if package_dir is None:
        import granlog

        package_dir = Path(granlog.__file__).parent / "data"
    dst = Path(package_dir) / "work_precision.json"
    dst.parent.mkdir(parents=True, exist_ok=True)
    write_text(dst, src.read_text())
    return dst


if __name__ == "__main__":
    import sys

    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    res = main(args[0] if args else "bench-out/work-precision", quick="--quick" in sys.argv)
    print(res["summary"])
