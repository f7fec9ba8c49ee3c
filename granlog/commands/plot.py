"""``granlog plot RUN.nc [FITS.nc ...] -o DIR``: the figures of ``granlog paper`` for any run.

``density.png`` (Fig. 2 style: rho(t), log time axis, fitted Eq. (1)); for runs with
profiles also ``profiles.png`` (Fig. 1 style) and ``profile-fits.png`` (Fig. 3 style).
Fit archives given (``granlog fit``) are used; missing fits are made on the fly.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import xarray as xr

HELP = "draw the paper's figures (profiles, rho(t) with Eq. (1), profiles with Eq. (13))"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", metavar="RUN.nc", help="run archive (granlog run)")
    p.add_argument("fits", metavar="FITS.nc", nargs="*",
                   help="fit archives of that run (Knight and/or profile fits)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("--seed", type=int, default=None, help="seed to draw (default: first)")
    p.add_argument("--times", type=float, nargs="+", default=None, metavar="T",
                   help="profile-fit times when no profile fits are given "
                        "(default: the last two output times)")


def _check_fits_of_run(path: str, fits: xr.Dataset, ds: xr.Dataset) -> None:
    """The fits must come from this run: same scene, and seeds the run has."""
    from ..errors import SceneError

    src = fits.attrs.get("source_scene_toml")
    if src is not None and src != ds.attrs.get("scene_toml"):
        raise SceneError(f"{path}: these fits come from another run (its scene differs from "
                         "the run's); give the fits of this run (granlog fit RUN.nc)")
    if "seed" in fits.dims:
        extra = sorted(set(fits["seed"].values.tolist()) - set(ds["seed"].values.tolist()))
        if extra:
            raise SceneError(f"{path}: fits of seed(s) {extra} that the run does not have; "
                             "give the fits of this run")


def main(args: argparse.Namespace) -> int:

    from .. import fit_profile, open_archive
    from ..errors import SceneError
    from ..outputs import check_folder
    from ..plotting import plot_run

    inputs = [Path(args.run), *map(Path, args.fits)]
    for i, path in enumerate(inputs):
        if not path.exists():
            raise SceneError(f"{'run' if i == 0 else 'fit'} archive {path}: no such file")
    check_folder(args.output, inputs=inputs, create=False)  # refused before any work
    ds = open_archive(args.run, kind="run")
    dims = str(ds.attrs.get("sweep_dims", "")).strip()
    if dims:
        raise SceneError(f"{args.run}: a sweep archive (dims {dims}); granlog plot draws one "
                         "run: select a member in Python (ds.sel(...)) and plot it, or "
                         "compare members with granlog fit")
    if args.seed is not None and args.seed not in ds["seed"].values:
        raise SceneError(f"--seed {args.seed}: the run has seeds "
                         f"{', '.join(str(s) for s in ds['seed'].values)}")
    knight = profile = None
    for path in args.fits:
        f = open_archive(path)
        kind = f.attrs.get("granlog_kind")
        if kind == "fit_knight":
            knight = f
        elif kind == "fit_profile":
            profile = f
        else:
            raise SceneError(f"{path}: a {kind!r} archive, expected fit_knight or "
                             "fit_profile")
        _check_fits_of_run(path, f, ds)
    out = check_folder(args.output, inputs=inputs)  # every input checked: make the folder
    if profile is None and args.times is not None and "rho" in ds:
        profile = fit_profile(ds, times=args.times)
    paths = plot_run(ds, out, knight=knight, profile=profile, seed=args.seed)
    for p in paths:
        print(f"wrote {p}")
    return 0
