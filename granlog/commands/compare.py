"""``granlog compare RUN.nc -o DIR``: which law describes the run best?

Fits the Knight law Eq. (1) and its rivals (two exponentials, power law, stretched
exponential, Eq. (30), Eq. (28)) per seed over the last 1, 2, 4 and 6 decades of the
run (``--windows``), ranks them by AIC and BIC, and writes to DIR:

* ``compare.nc``: the :func:`granlog.compare_laws` result (reopens with
  :func:`granlog.open_archive`, kind ``compare``), when the run has at least
  ``MIN_TIMES`` output times;
* ``compare.md``: the verdict and the tables (Markdown);
* ``laws-relaxation.png``: the data with every fitted law, and the residuals on a log
  time axis, one column per window;
* when the run holds profiles: ``compare-profiles.nc`` and ``laws-profiles.png``,
  the step Eq. (14)+(13) against the Fermi-Dirac profile over the whole column.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

HELP = "compare Eq. (1) with rival relaxation and profile laws (AIC/BIC); table and plot"

#: Fewest output times for the relaxation comparison (a run with only a few profile
#: times, like the Fig. 3 scene, gets the profile comparison only).
MIN_TIMES = 12


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", metavar="RUN.nc", help="run archive (granlog run)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("--laws", nargs="+", default=None, metavar="LAW",
                   help="relaxation laws to compare (default: knight two_exp power "
                        "stretched asymptotic implicit)")
    p.add_argument("--windows", nargs="+", type=float, default=None, metavar="DECADES",
                   help="fit windows as numbers of decades ending at the last time "
                        "(default: 1 2 4 6)")
    p.add_argument("--times", nargs="+", type=float, default=None, metavar="T",
                   help="profile times to compare (default: the last; needs profiles)")
    p.add_argument("--asymptotic-gamma", default="run",
                   help="gamma of Eq. (30)/(28): 'run' (fixed at the run's, default), "
                        "'free', or a number")
    p.add_argument("--seed", type=int, default=0,
                   help="position of the seed drawn in the data panels (default 0)")
    p.add_argument("--no-plot", action="store_true", help="skip the figures")


def _gamma_option(text: str) -> str | float:
    if text in ("run", "free"):
        return text
    try:
        return float(text)
    except ValueError:
        from ..errors import SceneError

        raise SceneError(f"--asymptotic-gamma {text!r}: expected 'run', 'free' or a "
                         "number") from None


def run_compare(run_path: str | Path, out_dir: str | Path, *,
                laws: Sequence[str] | None = None, windows: Sequence[float] | None = None,
                times: Sequence[float] | None = None, asymptotic_gamma: str | float = "run",
                plot: bool = True, seed: int = 0, command: str | None = None
                ) -> tuple[Any, Any, list[Path]]:
    """Compare the laws on an archive and write the files; returns the written paths."""
    from pathlib import Path

    from .. import compare_laws, open_archive, to_netcdf
    from ..errors import SceneError
    from ..fit.compare_report import compare_table, parameter_table
    from ..fit.registry import get_law
    from ..outputs import check_folder, write_text
    from ..plotting import plot_compare, plot_compare_profiles

    if not Path(run_path).exists():
        raise SceneError(f"run archive {run_path}: no such file")
    check_folder(out_dir, inputs=[run_path], create=False)  # refused before any work
    ds = open_archive(run_path, kind="run")
    n_seeds = int(ds.sizes.get("seed", 1))
    if plot and not 0 <= seed < n_seeds:
        raise SceneError(f"--seed {seed}: the position of the seed to draw must be in "
                         f"[0, {n_seeds - 1}] (the run has {n_seeds} seeds)")
    for law in laws or ():
        get_law(law)  # an unknown law is refused before any work
    out = check_folder(out_dir, inputs=[run_path])
    source = str(Path(run_path).resolve())
    md = [f"# Which law? `{run_path}`\n",
          f"Command: `{command or f'granlog compare {run_path} -o {out_dir}'}`\n"]
    written = []
    res = None
    n_times = int(ds.sizes.get("time", 0))
    if n_times < MIN_TIMES:
        md.append(f"Relaxation laws not compared: the run has {n_times} output times "
                  f"(fewer than {MIN_TIMES}).\n")
    else:
        res = compare_laws(ds, laws=laws, window=windows, asymptotic_gamma=asymptotic_gamma)
        res.attrs["source_path"] = source
        written.append(to_netcdf(res, out / "compare.nc"))
        md += ["## Relaxation laws\n", "Verdict (AIC):\n"]
        md += [f"- {v}" for v in res.attrs["verdict_aic"].splitlines()]
        md += ["", "Verdict (BIC):\n"]
        md += [f"- {v}" for v in res.attrs["verdict_bic"].splitlines()]
        md += ["", compare_table(res), parameter_table(res)]
        if plot:
            fig = out / "laws-relaxation.png"
            plot_compare(res, ds, fig, seed=seed)
            written.append(fig)
            md.append(f"![relaxation laws]({fig.name})\n")
    prof = None
    if "rho" in ds:
        prof = compare_laws(ds, laws=["step", "fermi_dirac"], times=times)
        prof.attrs["source_path"] = source
        written.append(to_netcdf(prof, out / "compare-profiles.nc"))
        md += ["## Profile laws\n", f"Sites: {prof.attrs['site_rule']}.\n", "Verdict (AIC):\n"]
        md += [f"- {v}" for v in prof.attrs["verdict_aic"].splitlines()]
        md += ["", compare_table(prof), parameter_table(prof)]
        if plot:
            fig = out / "laws-profiles.png"
            plot_compare_profiles(prof, ds, fig, seed=seed)
            written.append(fig)
            md.append(f"![profile laws]({fig.name})\n")
    table = out / "compare.md"
    write_text(table, "\n".join(md), what="report")
    written.append(table)
    return res, prof, written


def main(args: argparse.Namespace) -> int:
    import shlex
    import sys


    res, prof, written = run_compare(
        args.run, args.output, laws=args.laws, windows=args.windows, times=args.times,
        asymptotic_gamma=_gamma_option(args.asymptotic_gamma), plot=not args.no_plot,
        seed=args.seed, command="granlog " + shlex.join(sys.argv[1:]))
    if res is not None:
        print(res.attrs["verdict_aic"])
    if prof is not None:
        print(prof.attrs["verdict_aic"])
    for path in written:
        print(f"wrote {path}")
    return 0
