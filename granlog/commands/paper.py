"""``granlog paper -o DIR``: the paper reproduction (the main job of ``make demo``).

Simulates the settings of the paper's Figs. 1-3, archives the runs, fits Eq. (1) and
Eq. (13) per seed, draws the three figures and writes ``DIR/report.md`` with the
fitted parameters next to the published ones (see :mod:`granlog.studies.paper`).
"""

from __future__ import annotations

import argparse

HELP = "reproduce the paper's Figs. 1-3: simulate, archive, fit, plot, report"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", default="demo-out", help="output folder")
    p.add_argument("--seeds", type=int, default=4, help="seeds per setting (default 4)")
    p.add_argument("--quick", action="store_true",
                   help="small lattice and short runs (seconds; the pipeline, not the "
                        "paper's numbers)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes for the fits and figures (default: the cores, at most "
                        "2; 1: in this process)")
    p.add_argument("--no-progress", action="store_true", help="hide progress output")


def main(args: argparse.Namespace) -> int:
    from ..errors import SceneError
    from ..studies.paper import reproduce_paper

    if args.seeds < 1:
        raise SceneError(f"--seeds {args.seeds}: need at least 1")
    if args.workers is not None and args.workers < 1:
        raise SceneError(f"--workers {args.workers}: need at least 1")
    res = reproduce_paper(args.output, quick=args.quick, seeds=args.seeds,
                          progress=not args.no_progress, workers=args.workers)
    ks = res["knight_summary"]
    print(f"granlog paper: {res['seconds']:.0f} s; Eq. (1), mean over "
          f"{int(ks['n_fits'])} seeds:")
    for k, p in enumerate(ks["param"].values):
        print(f"  {str(p):14s} {float(ks['mean_value'][k]):.6g} "
              f"± {float(ks['sem_value'][k]):.2g}")
    print(f"report: {res['paths']['report']}")
    return 0
