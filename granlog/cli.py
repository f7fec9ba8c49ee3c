"""The ``granlog`` command line: one sub-command per module in :mod:`granlog.commands`.

Each command module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``main(args) -> int``; module-level imports there stay light so that ``--help`` is fast.

This module is the one error boundary of the command line (:func:`main`):

==============================================  ====  ===================================
what happened                                   exit  what is printed on stderr
==============================================  ====  ===================================
bad input, options, paths, files, scheduler     2     one line: the thing and the fix
(:data:`USER_ERRORS`, argparse errors)
the model failed (``UnstableRunError``,          1     one line: seed, step/time, site
``SolverFailure``), fits failed (``FitError``)
Ctrl-C                                          130   ``granlog CMD: interrupted``
anything else (a bug)                           1     one line naming the error; rerun
                                                      with ``--debug`` for the traceback
==============================================  ====  ===================================

With ``--debug`` (or ``GRANLOG_DEBUG=1``) the traceback is printed as well.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
from collections.abc import Sequence
from typing import Any, NoReturn

from ._version import __version__
from .errors import (
    ArchiveError,
    ExecutionError,
    FitError,
    GranlogError,
    MissingExtraError,
    OutputError,
    SceneError,
    SolverError,
)

__all__ = ["main", "build_parser", "COMMANDS", "USER_ERRORS", "one_line"]

#: command name -> module
COMMANDS = {
    "run": "granlog.commands.run",
    "fit": "granlog.commands.fit",
    "plot": "granlog.commands.plot",
    "paper": "granlog.commands.paper",
    "compare": "granlog.commands.compare",
    "validate": "granlog.commands.validate",
    "stress": "granlog.commands.stress",
    "bench": "granlog.commands.bench",
    "scenes": "granlog.commands.scenes",
    "study": "granlog.commands.study",
    "calibrate": "granlog.commands.calibrate",
    "upgrade": "granlog.commands.upgrade",
    "combine": "granlog.commands.combine",
}

#: Errors a user causes (exit 2): bad input, paths, archives, schedulers, and the
#: operating system refusing a file (missing, no permission, not a folder, ...).
USER_ERRORS: tuple[type[BaseException], ...] = (
    SceneError, ArchiveError, OutputError, ExecutionError, MissingExtraError, GranlogError,
    OSError,
)
#: Failures of the model or of the fits (exit 1).
MODEL_FAILURES: tuple[type[BaseException], ...] = (SolverError, FitError)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``granlog run: error: ... (see granlog run --help)``."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)",
              file=sys.stderr)
        raise SystemExit(2)


def one_line(text: object) -> str:
    """The text of a message on one line (line breaks become '; ')."""
    lines = [part.strip() for part in str(text).splitlines() if part.strip()]
    return "; ".join(lines) if lines else type(text).__name__


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (each command module adds its own options)."""
    parser = _Parser(
        prog="granlog",
        description="Peng-Ohta lattice model of granular compaction: simulate, fit, "
        "validate, benchmark.",
    )
    parser.add_argument("--version", action="version", version=f"granlog {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an error (also GRANLOG_DEBUG=1)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, modname in COMMANDS.items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the traceback of an error")
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def _report(prog: str, kind: str, exc: BaseException, debug: bool) -> None:
    if debug:
        traceback.print_exception(exc)
    message = one_line(exc)
    if isinstance(exc, OSError) and not isinstance(exc, GranlogError):
        # an OSError's own text names the file: "[Errno 2] No such file or directory: 'x'"
        where = f": {exc.filename}" if exc.filename else ""
        message = f"{exc.strerror or message}{where}"
    print(f"{prog}: {kind}: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (see the module notes)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a one-line argparse error
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    prog = f"granlog {args.command}"
    debug = bool(getattr(args, "debug", False)) or os.environ.get("GRANLOG_DEBUG") == "1"
    module: Any = args._module
    try:
        return int(module.main(args) or 0)
    except KeyboardInterrupt:
        if debug:
            traceback.print_exc()
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except MODEL_FAILURES as exc:
        _report(prog, "failed", exc, debug)
        return 1
    except USER_ERRORS as exc:
        _report(prog, "error", exc, debug)
        return 2
    except Exception as exc:  # noqa: BLE001 (the boundary: a bug is still one line)
        if debug:
            traceback.print_exception(exc)
        print(f"{prog}: internal error: {type(exc).__name__}: {one_line(exc)} (rerun with "
              "--debug for the traceback, and please report it)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
