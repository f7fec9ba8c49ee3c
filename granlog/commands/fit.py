"""``granlog fit RUN.nc -o FITS.nc [--report FITS.txt]``: fits of Eq. (1) and Eq. (13).

Knight fits (Eq. (1)) of ``density(time)`` per seed go to ``FITS.nc``; when the run
holds profiles, the profile fits (Eq. (13)) go to ``FITS_profile.nc`` beside it (or
``--profile-output``). Both reopen with :func:`granlog.open_archive` and record the
run they came from (``source_path``, ``source_history``, ``source_scene_toml``).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

HELP = "fit Eq. (1) (and Eq. (13) when the run has profiles) per seed; write FITS.nc"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", metavar="RUN.nc", help="run archive (granlog run)")
    p.add_argument("-o", "--output", required=True, metavar="FITS.nc",
                   help="archive of the Knight fits to write (NetCDF)")
    p.add_argument("--report", metavar="FITS.txt", default=None,
                   help="also write a text report: tables with standard errors, ensemble "
                        "summary, lmfit's report of every fit")
    p.add_argument("--t-min", type=float, default=None, help="fit window: first time")
    p.add_argument("--t-max", type=float, default=None, help="fit window: last time")
    p.add_argument("--profile-output", metavar="PATH", default=None,
                   help="archive of the profile fits (default: OUTPUT with _profile)")
    p.add_argument("--times", type=float, nargs="+", default=None, metavar="T",
                   help="output times of the profile fits (default: every time > 0)")
    p.add_argument("--no-profile", action="store_true", help="skip the profile fits")
    p.add_argument("--strict", action="store_true",
                   help="exit with status 1 when any fit failed (failures are recorded "
                        "either way)")


def profile_path(output: str | Path) -> Path:
    """Default path of the profile fits next to ``output``: ``FITS.nc -> FITS_profile.nc``."""
    from pathlib import Path

    out = Path(output)
    return out.with_name(f"{out.stem}_profile{out.suffix or '.nc'}")


def fit_archive(run_path: str | Path, *, t_min: float | None = None,
                t_max: float | None = None, times: Sequence[float] | None = None,
                profile: bool = True) -> tuple[Any, Any, Any, Any]:
    """Fit a run archive: ``(knight, knight_summary, profile_or_None, profile_summary)``.

    The fits record ``source_path`` (the archive as given) besides the run's history
    and scene.
    """
    from pathlib import Path

    import numpy as np

    from .. import ensemble_summary, fit_knight, fit_profile, open_archive

    ds = open_archive(run_path, kind="run")
    source = str(Path(run_path).resolve())
    knight = fit_knight(ds, t_min, t_max)
    knight.attrs["source_path"] = source
    ksum = ensemble_summary(knight, ds) if "seed" in knight.dims else None
    prof = psum = None
    if profile and "rho" in ds:
        chosen = (ds["time"].values[ds["time"].values > 0] if times is None
                  else np.atleast_1d(np.asarray(times, dtype=np.float64)))
        prof = fit_profile(ds, times=chosen)
        prof.attrs["source_path"] = source
        psum = ensemble_summary(prof, ds) if "seed" in prof.dims else None
    return knight, ksum, prof, psum


def main(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from ..archive import open_archive, to_netcdf
    from ..fit.report import fit_table, text_report
    from ..outputs import check_output, write_text

    # every output is checked before any work: writable, a regular file, not an input
    run_path = Path(args.run)
    check_output(args.output, inputs=[run_path], what="fit archive")
    ds = open_archive(run_path, kind="run")
    fits_profiles = not args.no_profile and "rho" in ds
    ppath = None
    if fits_profiles:
        ppath = Path(args.profile_output) if args.profile_output else profile_path(args.output)
        check_output(ppath, inputs=[run_path, args.output], what="profile-fit archive")
    if args.report:
        check_output(args.report, inputs=[run_path, args.output, ppath], what="report")
    knight, ksum, prof, psum = fit_archive(
        args.run, t_min=args.t_min, t_max=args.t_max, times=args.times,
        profile=fits_profiles)
    to_netcdf(knight, args.output, inputs=[run_path])
    n_ok, n = int(knight["success"].sum()), knight["success"].size
    print(f"wrote {args.output}: Knight fits (Eq. (1)), {n_ok} of {n} succeeded, "
          f"window t = {knight.attrs['t_min']:g} .. {knight.attrs['t_max']:g}")
    print(fit_table(knight))
    text = text_report(knight, ksum)
    failed = n_ok < n
    if prof is not None and ppath is not None:
        to_netcdf(prof, ppath, inputs=[run_path])
        p_ok, pn = int(prof["success"].sum()), prof["success"].size
        failed |= p_ok < pn
        print(f"wrote {ppath}: profile fits (Eq. (13)), {p_ok} of {pn} succeeded, sites "
              f"{prof.attrs['site_rule']}")
        text += "\n\n" + text_report(prof, psum)
    if args.report:
        write_text(args.report, text, what="report")
        print(f"wrote {args.report}")
    if failed:
        print("some fits failed: see 'success' and 'message' in the archive", file=sys.stderr)
    return 1 if (failed and args.strict) else 0
