"""``granlog scenes``: the bundled scenes, one per line (``granlog run NAME -o RUN.nc``)."""

from __future__ import annotations

import argparse

__all__ = ["HELP", "add_arguments", "main"]

HELP = "list the bundled scenes (run one with: granlog run NAME -o RUN.nc)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--paths``: print each scene's file too."""
    p.add_argument("--paths", action="store_true", help="print the file of each scene too")


def main(args: argparse.Namespace) -> int:
    """Print ``NAME  description`` per bundled scene."""
    from .. import scenes

    width = max(len(n) for n in scenes.names())
    for name in scenes.names():
        line = f"{name:<{width}}  {scenes.describe(name)}"
        if args.paths:
            line += f"  ({scenes.path(name)})"
        print(line)
    return 0
