"""``granlog plot RUN.nc [FITS.nc ...] -o DIR``: the figures of ``granlog paper`` for any run.

``density.png`` (Fig. 2 style: rho(t), log time axis, fitted Eq. (1)); for runs with
profiles also ``profiles.png`` (Fig. 1 style) and ``profile-fits.png`` (Fig. 3 style).
Fit archives given (``granlog fit``) are used; missing fits are made on the fly.
"""

from __future__ import annotations

HELP = "draw the paper's figures (profiles, rho(t) with Eq. (1), profiles with Eq. (13))"


def add_arguments(p):
    p.add_argument("run", metavar="RUN.nc", help="run archive (granlog run)")
    p.add_argument("fits", metavar="FITS.nc", nargs="*",
                   help="fit archives of that run (Knight and/or profile fits)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("--seed", type=int, default=None, help="seed to draw (default: first)")
    p.add_argument("--times", type=float, nargs="+", default=None, metavar="T",
                   help="profile-fit times when no profile fits are given "
                        "(default: the last two output times)")


def main(args):
    from .. import fit_profile, open_archive
    from ..errors import ArchiveError, SceneError
    from ..plotting import plot_run

    try:
        ds = open_archive(args.run, kind="run")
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
        if profile is None and args.times is not None and "rho" in ds:
            profile = fit_profile(ds, times=args.times)
        if args.seed is not None and args.seed not in ds["seed"].values:
            raise SceneError(f"--seed {args.seed}: the run has seeds "
                             f"{', '.join(str(s) for s in ds['seed'].values)}")
        paths = plot_run(ds, args.output, knight=knight, profile=profile, seed=args.seed)
    except (FileNotFoundError, ArchiveError, ValueError) as exc:
        if isinstance(exc, SceneError):
            raise
        raise SceneError(str(exc)) from None
    for p in paths:
        print(f"wrote {p}")
    return 0
