"""Text of a calibration: what was fitted, how, the values with their errors, the verdict."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..fit.report import format_value

__all__ = ["calibration_table", "calibration_report"]


def calibration_table(cal: xr.Dataset) -> str:
    """One row per varied parameter: value +/- stderr, start and bounds."""
    bounds = dict(item.split("=", 1) for item in str(cal.attrs.get("bounds", "")).split())
    rows = [("param", "value ± stderr", "start", "bounds")]
    for p in cal["param"].values:
        v = float(cal["value"].sel(param=p))
        e = float(cal["stderr"].sel(param=p))
        s = float(cal["init_value"].sel(param=p))
        rows.append((str(p), format_value(v, e), f"{s:.6g}", bounds.get(str(p), "")))
    width = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, width, strict=True)).rstrip()
             for r in rows]
    lines.insert(1, "  ".join("-" * w for w in width))
    return "\n".join(lines)


def calibration_report(cal: xr.Dataset, *, scene: bool = True) -> str:
    """Plain-text report of a calibration (``granlog calibrate --report``).

    The setting (varied and fixed parameters, solver and tolerance, data range), the
    table of :func:`calibration_table`, the statistics and the verdict (``success``,
    ``identified``, ``message``), the correlations, lmfit's own report and, with
    ``scene``, the scene evaluated.
    """
    a = cal.attrs
    ok = bool(cal["success"])
    lines = [f"granlog calibrate: {', '.join(str(p) for p in cal['param'].values)}",
             f"model: {a.get('model')}"]
    if a.get("solver") != "map":
        lines.append(f"solver tolerance: rtol = {a.get('solver_rtol')}, atol = "
                     f"{a.get('solver_atol')}")
    lines += [f"fixed: {a.get('fixed') or 'none'}",
              f"data: {a.get('n_times')} points, time {a.get('t_min'):g} .. "
              f"{a.get('t_max'):g}" + (", weighted by 1/sigma" if "sigma" in cal else ""),
              f"method: {a.get('method')}",
              f"evaluations: {a.get('evaluations')} ({a.get('seconds_per_evaluation'):.3g} s "
              f"each; {a.get('rejected_trials')} rejected), wall {a.get('wall_seconds'):.3g} s",
              "", calibration_table(cal), "",
              f"chisqr = {float(cal['chisqr']):.6g}, redchi = {float(cal['redchi']):.6g}, "
              f"aic = {float(cal['aic']):.6g}, bic = {float(cal['bic']):.6g}, "
              f"nfev = {int(cal['nfev'])}",
              f"success: {'yes' if ok else 'no'}; identified: "
              f"{'yes' if bool(cal['identified']) else 'no'}",
              f"message: {cal['message'].item()}"]
    names = [str(p) for p in cal["param"].values]
    pairs = [(names[i], names[j], float(cal["correl"].values[i, j]))
             for i in range(len(names)) for j in range(i + 1, len(names))]
    if pairs:
        lines.append("correlations: " + ", ".join(
            f"({p}, {q}) = {c:+.4f}" if np.isfinite(c) else f"({p}, {q}) = nan"
            for p, q, c in pairs))
    lines += ["", "lmfit report", "------------", str(cal["report"].item())]
    if scene:
        lines += ["", "scene evaluated (TOML)", "----------------------",
                  str(a.get("calibrated_scene_toml", "")).rstrip()]
    return "\n".join(lines) + "\n"
