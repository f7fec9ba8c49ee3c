"""``granlog bench [--quick] [--only NAME] -o DIR``: the benchmarks (``granlog_benchmarks``).

Building the parser imports nothing of the benchmarks: :func:`main` imports them and
matplotlib, so a missing or broken benchmark package stops only this command, with one
line on stderr that names the extras to install. ``python -m granlog_benchmarks`` runs
this command (:func:`run_cli`).
"""

from __future__ import annotations

import argparse

from ..cli import main as cli_main
from ..errors import MissingExtraError, SceneError

__all__ = ["HELP", "INSTALL_HINT", "add_arguments", "main", "run_cli"]

HELP = "run the speed and work-precision benchmarks and write tables and plots"

#: What to install when the benchmarks or matplotlib cannot be imported.
INSTALL_HINT = "pip install 'granlog[plot,distributed]'"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``-o/--output DIR`` (default ``bench-out``), ``--quick`` and ``--only NAME``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The ``granlog bench`` sub-parser.
    """
    p.add_argument("-o", "--output", default="bench-out", help="output folder")
    p.add_argument("--quick", action="store_true", help="small sizes (seconds, for CI)")
    p.add_argument("--only", action="append", default=None, metavar="NAME",
                   help="run only this benchmark (map, work-precision, sweep, startup, fits, "
                        "levels, paper, small-sweep, calibration); repeatable")



def main(args: argparse.Namespace) -> int:
    """Run the benchmarks and print one status line per benchmark.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        0 when the benchmarks ran.

    Raises
    ------
    SceneError
        When ``--only`` names an unknown benchmark.
    MissingExtraError
        When the benchmarks or matplotlib cannot be imported (exit 2, one line).
    """
    try:  # optional: imported here, never by the parser
        from granlog_benchmarks import BENCHMARKS, run_benchmarks  # noqa: PLC0415
    except Exception as exc:  # noqa: BLE001 (missing or broken: stop this command only)
        raise MissingExtraError.because("the benchmarks are not importable", exc,
                                                INSTALL_HINT) from exc
    try:
        import matplotlib  # noqa: F401, PLC0415 (every benchmark draws its plot)
    except Exception as exc:  # noqa: BLE001
        raise MissingExtraError.because("matplotlib is not importable", exc,
                                                INSTALL_HINT) from exc
    if args.only:
        unknown = sorted(set(args.only) - set(BENCHMARKS))
        if unknown:
            raise SceneError(f"--only {', '.join(unknown)}: known benchmarks are "
                             f"{', '.join(BENCHMARKS)}")
    results = run_benchmarks(args.output, quick=args.quick, only=args.only)
    for name, res in results.items():
        status = res.get("skipped") or res.get("summary") or "done"
        print(f"{name}: {status}")
    print(f"tables and plots in {args.output}/")
    return 0


def run_cli(argv: list[str] | None = None) -> int:
    """``granlog bench`` with the arguments ``argv`` (list of str); returns the exit code."""
    return cli_main(["bench", *(argv or [])])
