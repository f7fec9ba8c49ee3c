"""The paper's Fig. 2 curve calibrated back to the lattice model.

What ``granlog study fig2-calibration`` runs.

The paper fits Eq. (1) to its lattice run (L = 1024, gamma = 1, D = 1, clock from the
instant the interface gap is 0.8) and publishes rho_inf = 0.989749, delta_rho_inf =
0.150325, G = 0.230741, tau = 806.443. Here that published curve, evaluated at
log-spaced times from 1 to 1e6, is the "measured" curve, and :func:`granlog.calibrate`
asks which (gamma, D) of the map, Eq. (10), with ``origin = "gap"`` reproduce it,
starting away from the answer (gamma = D = 0.7). How close the recovered gamma and D
come to the paper's gamma = 1, D = 1 is the result (``fig2-calibration.md``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..archive import to_netcdf
from ..calibration.core import calibrate
from ..calibration.report import calibration_report, calibration_table
from ..fit.models import knight
from ..outputs import check_folder, write_text
from ..plotting import plot_calibration
from ..progress import status
from ..scene import Scene

__all__ = ["FIG2_KNIGHT", "fig2_curve", "fig2_calibration"]

#: Eq. (1) fitted to the paper's Fig. 2 (its caption).
FIG2_KNIGHT = {"rho_inf": 0.989749, "delta_rho_inf": 0.150325, "G": 0.230741,
               "tau": 806.443}
#: Where the calibration starts (away from the paper's gamma = 1, D = 1).
START = {"gamma": 0.7, "D": 0.7}


def fig2_curve(n: int = 40, t_max: float = 1e6) -> xr.DataArray:
    """Eq. (1) with the paper's Fig. 2 parameters at ``n`` log-spaced times 1..t_max."""
    t = np.geomspace(1.0, t_max, n)
    return xr.DataArray(knight(t, **FIG2_KNIGHT), dims="time", coords={"time": t},
                        name="density", attrs={"long_name": "Eq. (1), the paper's Fig. 2 fit"})


def fig2_calibration(out_dir: str | Path, *, quick: bool = False, seeds: int | None = None,
                     progress: bool | None = True) -> dict[str, Any]:
    """Calibrate gamma and D of the map to the paper's Fig. 2 curve; write the report.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (checked before any work): ``fig2-calibration.nc``,
        ``fig2-calibration.txt`` (full report), ``fig2-calibration.md``,
        ``fig2-calibration.png``, ``fig2-curve.csv`` (the curve calibrated to).
    quick : bool
        L = 128, t to 1e4, 20 points (the pipeline, not the numbers).
    seeds : int, optional
        Seeds of the scene (default 4, the bundled ``paper_fig2``; 1 quick).
    progress : bool, optional
        Status lines and the bar over evaluations.

    Returns
    -------
    dict
        ``seconds``, ``paths``, ``values`` {param: (value, stderr)}, ``success``.
    """
    out = check_folder(Path(out_dir))
    scene = Scene.bundled("paper_fig2")
    n, t_max = (20, 1e4) if quick else (40, 1e6)
    if quick:
        scene = scene.replace(L=128, t_max=t_max, seeds=1)
    if seeds is not None:
        scene = scene.replace(seeds=int(seeds))
    data = fig2_curve(n, t_max)
    paths = {k: out / f"fig2-calibration.{k}" for k in ("nc", "txt", "md", "png")}
    paths["csv"] = out / "fig2-curve.csv"
    t0 = time.perf_counter()
    status(f"calibrating gamma, D of the map (L = {scene.L}, {scene.n_seeds} seeds, origin "
           f"= 'gap') to Eq. (1) of Fig. 2 at {n} times", progress)
    cal = calibrate(data, scene, vary=("gamma", "D"), initial=START, solver="map",
                    progress=progress)
    seconds = time.perf_counter() - t0
    to_netcdf(cal, paths["nc"])
    csv = "time,density\n" + "".join(f"{float(t)!r},{float(y)!r}\n" for t, y in zip(
        data["time"].values, data.values, strict=True))
    write_text(paths["csv"], csv, what="curve")
    write_text(paths["txt"], calibration_report(cal), what="report")
    plot_calibration(cal, paths["png"])
    values = {str(p): (float(v), float(e)) for p, v, e in zip(
        cal["param"].values, cal["value"].values, cal["stderr"].values, strict=True)}
    rms = float(np.sqrt(np.mean(cal["residual"].values ** 2)))
    worst = float(np.max(np.abs(cal["residual"].values)))
    g, d = values["gamma"][0], values["D"][0]
    published = ", ".join(f"{k} = {v}" for k, v in FIG2_KNIGHT.items())
    lines = [
        "# The paper's Fig. 2 curve calibrated back to the map",
        "",
        f"Eq. (1) with the published parameters ({published}) at {n} log-spaced times "
        f"from 1 to {t_max:g}; the map, Eq. (10), L = {scene.L}, "
        f"{scene.n_seeds} seed(s), origin = 'gap' (gap threshold {scene.gap_threshold}), "
        f"gamma and D fitted from gamma = {START['gamma']}, D = {START['D']} (unweighted).",
        "",
        "```",
        calibration_table(cal),
        "```",
        "",
        f"- gamma = {g:.4f} ({100 * (g - 1):+.2f} % from the paper's 1), D = {d:.4f} "
        f"({100 * (d - 1):+.2f} % from the paper's 1)",
        f"- rms residual {rms:.2g}, largest {worst:.2g} (density units)",
        f"- success: {bool(cal['success'])}; message: {cal['message'].item()}",
        f"- {cal.attrs['evaluations']} evaluations, {cal.attrs['seconds_per_evaluation']:.2f} s "
        f"each, {seconds:.0f} s in all",
        "",
        f"Command: `granlog study fig2-calibration -o OUT{' --quick' if quick else ''}`",
    ]
    write_text(paths["md"], "\n".join(lines) + "\n", what="report")
    status(f"wrote {paths['md']}", progress)
    return {"seconds": seconds, "paths": {**{k: str(v) for k, v in paths.items()},
                                          "report": str(paths["md"])},
            "values": values, "success": bool(cal["success"]), "rms": rms}
