"""``granlog validate [--quick] [-o DIR]``: the validation suite (``granlog_validation``).

Runs the independent FiPy solve of Eq. (6), the tight scipy solve of Eq. (9), the
continuum-limit study and the mean-field / Eq. (30) comparisons, writes
``DIR/report.md`` with tables, PNG figures and ``DIR/curves.nc``, and returns 1 when an
asserted agreement fails (see docs/validation.md).

The options are defined here, once; ``python -m granlog_validation`` takes them from
this module. Building the parser imports nothing of the suite: :func:`main` imports it
and its extras (FiPy, matplotlib), so a missing or broken suite stops only this command,
with one line on stderr that names the extra to install.
"""

from __future__ import annotations

import argparse
import os

from ..errors import MissingExtraError

__all__ = ["HELP", "INSTALL_HINT", "add_arguments", "main"]

HELP = "run the validation suite (FiPy, tight Eq. (9), continuum limit, mean field) -> report"

#: What to install when the suite or one of its extras cannot be imported.
INSTALL_HINT = "pip install 'granlog[validation]'"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--quick``, ``-o/--output DIR`` (default ``validation-out``), ``--no-plots``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``granlog validate`` sub-parser, or the parser of
        ``python -m granlog_validation``.
    """
    parser.add_argument("--quick", action="store_true",
                        help="small lattice and short times (about a minute; run by the tests)")
    parser.add_argument("-o", "--output", default="validation-out", metavar="DIR",
                        help="directory for report.md, the PNG figures and curves.nc "
                             "(default: validation-out)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")



def main(args: argparse.Namespace) -> int:
    """Run the suite.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        0 when every asserted agreement holds, 1 when one fails.

    Raises
    ------
    MissingExtraError
        When the suite, FiPy or matplotlib cannot be imported (exit 2, one line).
    """
    os.environ.setdefault("FIPY_SOLVERS", "scipy")
    try:  # the suite and its extras are optional: imported here, never by the parser
        from granlog_validation.runner import main as run_main  # noqa: PLC0415
    except Exception as exc:  # noqa: BLE001 (missing or broken: stop this command only)
        raise MissingExtraError.because("the validation suite is not importable", exc,
                                                INSTALL_HINT) from exc
    try:
        import fipy  # noqa: F401, PLC0415
    except Exception as exc:  # noqa: BLE001
        raise MissingExtraError.because("FiPy is not importable", exc,
                                                INSTALL_HINT) from exc
    if not getattr(args, "no_plots", False):
        try:
            import matplotlib  # noqa: F401, PLC0415
        except Exception as exc:  # noqa: BLE001
            raise MissingExtraError.because(
                "matplotlib is not importable (or pass --no-plots)", exc, INSTALL_HINT) from exc
    return run_main(args)
