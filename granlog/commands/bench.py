"""``granlog bench [--quick] [--only NAME] -o DIR``: the benchmarks of ``benchmarks/``."""

from __future__ import annotations

HELP = "run the speed and work-precision benchmarks and write tables and plots"


def add_arguments(p):
    p.add_argument("-o", "--output", default="bench-out", help="output folder")
    p.add_argument("--quick", action="store_true", help="small sizes (seconds, for CI)")
    p.add_argument("--only", action="append", default=None, metavar="NAME",
                   help="run only this benchmark (map, work-precision, sweep); repeatable")


def main(args):
    from granlog_benchmarks import BENCHMARKS, run_benchmarks

    if args.only:
        unknown = sorted(set(args.only) - set(BENCHMARKS))
        if unknown:
            from .._validate import SceneError

            raise SceneError(f"--only {', '.join(unknown)}: known benchmarks are "
                             f"{', '.join(BENCHMARKS)}")
    results = run_benchmarks(args.output, quick=args.quick, only=args.only)
    for name, res in results.items():
        status = res.get("skipped") or res.get("summary") or "done"
        print(f"{name}: {status}")
    print(f"tables and plots in {args.output}/")
    return 0


def run_cli(argv=None):
    from ..cli import main as cli_main

    return cli_main(["bench", *(argv or [])])
