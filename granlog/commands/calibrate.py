"""``granlog calibrate DATA --scene SCENE.toml --vary gamma,D -o CAL.nc``: fit the model.

The measured curve is a NetCDF file with ``density(time)`` (and optionally
``sigma(time)``) or a CSV with columns ``time,density`` (optionally ``sigma``). The
calibration (:func:`granlog.calibrate`) goes to ``CAL.nc``; ``--report`` writes the
text report, ``--plot`` the figure. Every output is checked before any work.
"""

from __future__ import annotations

import argparse
from typing import Any

from ..errors import SceneError

__all__ = ["HELP", "add_arguments", "main", "parse_pairs"]

HELP = "fit the lattice model (gamma, D, ...) to a measured density(time); write CAL.nc"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``granlog calibrate``."""
    p.add_argument("data", metavar="DATA", help="the measured curve: NetCDF with density(time) "
                                               "or CSV with columns time,density[,sigma]")
    p.add_argument("--scene", required=True, metavar="SCENE.toml",
                   help="the template scene (TOML file or bundled scene name); fields not "
                        "varied stay as they are")
    p.add_argument("--vary", default="gamma,D", metavar="P,Q",
                   help="parameters to fit, comma-separated: gamma, D, low, high, "
                        "meanfield_prefactor, density_scale, time_scale (default gamma,D)")
    p.add_argument("-o", "--output", required=True, metavar="CAL.nc",
                   help="archive of the calibration to write (NetCDF)")
    p.add_argument("--report", metavar="CAL.txt", default=None, help="also write a text report")
    p.add_argument("--plot", metavar="CAL.png", default=None,
                   help="also draw the data, the calibrated model and the residuals (PNG)")
    p.add_argument("--solver", default=None, choices=("ode", "map", "meanfield", "asymptotic"),
                   help="solver evaluating the model (default ode)")
    p.add_argument("--sigma", type=float, default=None,
                   help="standard deviation of every data point (default: the file's sigma "
                        "column, else unweighted)")
    p.add_argument("--initial", action="append", default=[], metavar="NAME=VALUE",
                   help="starting value of a varied parameter (default: the scene's)")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=MIN:MAX",
                   help="bounds of a varied parameter (either side may be empty)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--strict", action="store_true",
                   help="exit with status 1 when the calibration is not a success")


def _float(option: str, item: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise SceneError(f"--{option} {item!r}: {text!r} is not a number") from None


def parse_pairs(option: str, items: list[str], *, ranges: bool = False) -> dict[str, Any]:
    """``NAME=VALUE`` (or ``NAME=MIN:MAX`` with ``ranges``) items as a dict."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            form = "NAME=MIN:MAX, e.g. gamma=0.5:2" if ranges else "NAME=VALUE, e.g. gamma=0.8"
            raise SceneError(f"--{option} {item!r}: expected {form}")
        if ranges:
            lo, colon, hi = text.partition(":")
            if not colon:
                raise SceneError(f"--{option} {item!r}: expected NAME=MIN:MAX, e.g. "
                                 "gamma=0.5:2")
            out[name] = (None if not lo.strip() else _float(option, item, lo),
                         None if not hi.strip() else _float(option, item, hi))
        else:
            out[name] = _float(option, item, text)
    return out


def main(args: argparse.Namespace) -> int:
    """Calibrate; write the archive (and report, plot); 0, or 1 with --strict on failure."""
    import sys
    from pathlib import Path

    from ..archive import to_netcdf
    from ..calibration.core import calibrate
    from ..calibration.data import read_curve
    from ..calibration.inputs import parse_vary
    from ..calibration.report import calibration_report, calibration_table
    from ..outputs import check_output, write_text
    from .run import load_scene

    vary = parse_vary(args.vary)
    initial = parse_pairs("initial", args.initial)
    bounds = parse_pairs("bounds", args.bounds, ranges=True)
    scene_input = args.scene if Path(args.scene).exists() else None
    inputs = [args.data, scene_input]
    check_output(args.output, inputs=inputs, what="calibration archive")
    if args.report:
        check_output(args.report, inputs=[*inputs, args.output], what="report")
    if args.plot:
        from ..plotting import figure

        figure(figsize=(1, 1))  # the plot extra is there (else one line, before the work)
        check_output(args.plot, inputs=[*inputs, args.output, args.report], what="figure")
    scene = load_scene(args.scene)
    curve = read_curve(args.data)
    sigma = args.sigma if args.sigma is not None else curve.get("sigma")
    cal = calibrate(curve["density"], scene, vary, initial=initial or None,
                    bounds=bounds or None, sigma=sigma, solver=args.solver,
                    progress=False if args.no_progress else None)
    cal.attrs["source_path"] = str(Path(args.data).resolve())
    to_netcdf(cal, args.output, inputs=inputs)
    ok = bool(cal["success"])
    print(f"wrote {args.output}: calibration of {', '.join(vary)} to {cal.sizes['time']} points "
          f"with solver {cal.attrs['solver']}, {cal.attrs['evaluations']} evaluations, "
          f"{cal.attrs['wall_seconds']:.1f} s: {'success' if ok else 'NOT a success'}")
    print(calibration_table(cal))
    if ok:  # what lmfit said, and the notes on it (poor fit, rejected trials, solver)
        print(f"message: {cal['message'].item()}")
    if args.report:
        write_text(args.report, calibration_report(cal), what="report")
        print(f"wrote {args.report}")
    if args.plot:
        from ..plotting import plot_calibration

        plot_calibration(cal, args.plot)
        print(f"wrote {args.plot}")
    if not ok:
        print(f"calibration not a success: {cal['message'].item()}", file=sys.stderr)
    return 1 if (not ok and args.strict) else 0
