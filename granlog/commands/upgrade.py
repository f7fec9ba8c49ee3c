"""``granlog upgrade OLD.nc -o NEW.nc``: rewrite an archive in the current format.

Reads any granlog archive (granlog 0.1 wrote format 1, without ``granlog_format``),
brings it to the layout this version writes (:mod:`granlog.upgrade`) and writes it
atomically to ``NEW.nc``, never over its input; prints one line per change. The data
are copied unchanged.
"""

from __future__ import annotations

import argparse

__all__ = ["HELP", "add_arguments", "main"]

HELP = "rewrite an archive (e.g. one written by granlog 0.1) in the current format"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``OLD.nc`` and ``-o NEW.nc``."""
    p.add_argument("archive", metavar="OLD.nc", help="a granlog archive (any format)")
    p.add_argument("-o", "--output", required=True, metavar="NEW.nc",
                   help="the archive in the current format (not OLD.nc)")


def main(args: argparse.Namespace) -> int:
    """Upgrade ``args.archive`` into ``args.output``; print what changed."""
    from pathlib import Path

    from ..archive import read_archive, to_netcdf
    from ..cf import FORMAT
    from ..outputs import check_output
    from ..upgrade import archive_format

    old = Path(args.archive)
    check_output(args.output, inputs=[old], what="archive")
    ds, changes = read_archive(old)
    path = to_netcdf(ds, args.output, inputs=[old])
    if not changes:
        print(f"{old}: already archive format {archive_format(ds)}; copied to {path} "
              "unchanged")
        return 0
    print(f"{old}: upgraded to archive format {FORMAT}, written to {path}:")
    for line in changes:
        print(f"  {line}")
    return 0
