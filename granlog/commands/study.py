"""``granlog study NAME -o DIR [--quick]``: studies beyond the paper (docs/protocols.md).

* ``knight-map``: Eq. (1) fitted across the tapping intensity gamma on the lattice, with
  the paper's theory (Eq. (30)) beside it (:mod:`granlog.studies.intensity`);
* ``protocols``: tapping protocols, a sudden switch of gamma (the memory-effect test)
  and a ramp of gamma up and down (:mod:`granlog.studies.tapping`);
* ``fig2-calibration``: the paper's Fig. 2 curve (Eq. (1), published parameters)
  calibrated back to gamma and D of the map (:mod:`granlog.studies.calibration`).
"""

from __future__ import annotations

import argparse

HELP = ("studies beyond the paper: knight-map (Eq. (1) across gamma), protocols (switch, "
        "ramp), fig2-calibration (Fig. 2 calibrated back to gamma, D)")

#: study name -> (module, function) of granlog.studies
STUDIES = {
    "knight-map": ("granlog.studies.intensity", "knight_map"),
    "protocols": ("granlog.studies.tapping", "run_protocols"),
    "fig2-calibration": ("granlog.studies.calibration", "fig2_calibration"),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", choices=sorted(STUDIES), metavar="NAME",
                   help="the study: " + ", ".join(sorted(STUDIES)))
    p.add_argument("-o", "--output", required=True, help="output folder (created)")
    p.add_argument("--quick", action="store_true",
                   help="small lattice and short runs (the pipeline, not the numbers; what "
                        "the test suite runs)")
    p.add_argument("--seeds", type=int, default=None,
                   help="seeds per setting (default: the study's)")
    p.add_argument("--no-progress", action="store_true", help="hide progress output")


def main(args: argparse.Namespace) -> int:
    import importlib

    from ..errors import SceneError

    if args.seeds is not None and args.seeds < 1:
        raise SceneError(f"--seeds {args.seeds}: need at least 1")
    mod_name, fn_name = STUDIES[args.name]
    fn = getattr(importlib.import_module(mod_name), fn_name)
    res = fn(args.output, quick=args.quick, seeds=args.seeds,
             progress=not args.no_progress)
    print(f"granlog study {args.name}: {res['seconds']:.0f} s; report: "
          f"{res['paths']['report']}")
    return 0
