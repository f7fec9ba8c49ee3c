"""The ``granlog`` command line: one sub-command per module in :mod:`granlog.commands`.

Each command module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``main(args) -> int``; module-level imports there stay light so that ``--help`` is fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

__all__ = ["main", "COMMANDS"]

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
}


def build_parser():
    from ._version import __version__

    parser = argparse.ArgumentParser(
        prog="granlog",
        description="Peng-Ohta lattice model of granular compaction: simulate, fit, "
        "validate, benchmark.",
    )
    parser.add_argument("--version", action="version", version=f"granlog {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, modname in COMMANDS.items():
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
            continue
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    from .errors import ArchiveError, ExecutionError, OutputError, SceneError

    try:
        return int(args._module.main(args) or 0)
    except (SceneError, ArchiveError, OutputError, ExecutionError, FileNotFoundError) as exc:
        print(f"granlog {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"granlog {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
