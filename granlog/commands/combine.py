"""``granlog combine A.nc B.nc [...] -o C.nc``: runs of one scene with other seeds, as one.

The runs must have the same scene except for ``seeds`` (and the same solver and output
times), and no seed twice; the result records every seed in ``seeds`` and
``scene_toml`` and the inputs' histories (:func:`granlog.combine_runs`). Archives of
granlog 0.1 are read too.
"""

from __future__ import annotations

import argparse

__all__ = ["HELP", "add_arguments", "main"]

HELP = "combine runs of one scene with different seeds into one archive"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The run archives and ``-o C.nc``."""
    p.add_argument("runs", nargs="+", metavar="RUN.nc", help="run archives (at least two)")
    p.add_argument("-o", "--output", required=True, metavar="C.nc",
                   help="the combined run archive (not one of the inputs)")


def main(args: argparse.Namespace) -> int:
    """Combine ``args.runs`` into ``args.output``."""
    from pathlib import Path

    from ..archive import to_netcdf
    from ..outputs import check_output
    from ..runs import combine_runs

    inputs = [Path(p) for p in args.runs]
    check_output(args.output, inputs=inputs, what="archive")
    ds = combine_runs(inputs, history="granlog combine " + " ".join(map(str, inputs)))
    path = to_netcdf(ds, args.output, inputs=inputs)
    print(f"wrote {path}: {ds.sizes['seed']} seed(s) from {len(inputs)} runs")
    return 0
