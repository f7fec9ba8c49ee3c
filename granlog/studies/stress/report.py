"""The report of the stress suite, and its driver :func:`run_stress`.

:func:`run_stress` runs the three studies (:mod:`~granlog.studies.stress.scan`,
:mod:`~granlog.studies.stress.extremes`, :mod:`~granlog.studies.stress.rounding`),
draws their figures (:mod:`~granlog.studies.stress.plots`) and writes ``stress.md``
(:func:`report_markdown`) and ``stress.json`` (every number).
"""

from __future__ import annotations

import json
import math
import platform
import time
from pathlib import Path
from typing import Any

import numba as nb
import numpy as np

from ..._version import __version__
from .bounds import PACKINGS
from .extremes import extremes
from .plots import plot_mass_drift, plot_rounding, plot_stability
from .rounding import mass_drift, rounding
from .scan import MASS_TOL, stability_scan

__all__ = ["report_markdown", "run_stress"]


def _fmt(x: Any) -> str:
    """A measured value (float, dict of floats, text) for a table cell."""
    if isinstance(x, float):
        return f"{x:.3g}"
    if isinstance(x, dict):
        return ", ".join(f"{k} {_fmt(v)}" for k, v in x.items())
    return str(x)


def _stability_table(scan: dict[str, Any], law: str) -> str:
    """Markdown table of the bounds and critical D per gamma, for one law."""
    res = scan["laws"][law]
    lines = ["| gamma | granlog bound | sharp bound | " + " | ".join(
        f"critical D: {p}" for p in scan["packings"]) + " |",
        "|---|---|---|" + "---|" * len(scan["packings"])]
    for g, crit in res["critical_D"].items():
        cells = [f"{crit[p]:.4f}" if crit[p] < 2.5 else ">= 2.5" for p in scan["packings"]]
        lines.append(f"| {float(g):.3g} | {res['bound'][g]:.4f} | {res['sharp_bound'][g]:.4f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def report_markdown(results: dict[str, Any], quick: bool) -> str:
    """The Markdown report ``stress.md`` of a :func:`run_stress` result."""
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


def _jsonable(x: Any) -> Any:
    """``x`` with numpy scalars as Python numbers, non-finite floats as None."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def run_stress(out_dir: str | Path, quick: bool = False) -> dict[str, Any]:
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
        report), ``ok`` (no check failed: every extreme passes, granlog's bound is safe
        for every law, and the mass of the float64 runs keeps to 1e-10 in the rounding
        study and to :data:`~granlog.studies.stress.scan.MASS_TOL` in the drift study),
        ``files``, ``wall_s``.
    """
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
    (out / "stress.md").write_text(report_markdown(results, quick))
    files += [out / "stress.md", out / "stress.json"]
    results["files"] = [str(f) for f in files]
    (out / "stress.json").write_text(json.dumps(_jsonable(results), indent=1))
    return results
