"""The paper study: simulate, archive, fit and plot Figs. 1-3 of Peng & Ohta, write a report.

:func:`reproduce_paper` (what ``granlog paper`` and ``make demo`` run) simulates the two
settings of the paper with the map Eq. (10):

* Figs. 1 and 2: L = 1024, gamma = 1, D = 1, uniform initial densities on [0, 1], the
  clock started per seed when the interface gap first reaches 0.8 (the paper's
  t = 1136), to t = 1e6 after the origin; profiles kept for Fig. 1.
* Fig. 3: L = 1024, gamma = 1.8, D = 1, profiles at t = 10240 and t = 102400 counted
  from the random initial configuration (the caption says "starting from a random
  initial configuration", so there is no gap origin here).

It fits Eq. (1) per seed to rho(t) and Eq. (13) per seed to the particle-phase
profiles, compares Eq. (1) with its rival laws (:func:`granlog.fit.compare.compare_laws`)
on the Fig. 2 run, writes the archives, three PNG figures in the paper's style, the
comparison figure and ``report.md``: the fitted parameters with their errors next to
the published ones.

Sampling of Fig. 2. The paper does not say at which times rho(t) was sampled for its
fit. The run keeps two sets of output times: 60 log-spaced times (for the figure on a
log time axis) and 101 equally spaced times, every t_max / 100 from the origin. The
equally spaced set reproduces the published parameters far better (see
docs/paper.md), so it is the headline fit; the others are shown as the sensitivity
of the fit to sampling and window.
"""

from __future__ import annotations

import os
import time as _time
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import dask
import numpy as np
import xarray as xr
from dask import delayed

from .._checks import check_int
from .._version import __version__
from ..api import run
from ..archive import to_netcdf
from ..errors import SceneError
from ..fit.compare import compare_tasks
from ..fit.compare_report import compare_report_section
from ..fit.knight import fit_knight
from ..fit.profile import fit_profile
from ..fit.report import format_value, text_report
from ..fit.summary import ensemble_summary
from ..outputs import check_folder, write_text
from ..plotting import (
    plot_compare,
    plot_density,
    plot_profile_fits,
    plot_profiles,
    preload,
)
from ..processes import compute_on_processes
from ..progress import status
from ..scene import Scene, log_times

__all__ = [
    "PAPER_FIG2",
    "PAPER_FIG3",
    "PAPER_ORIGIN",
    "PaperSetup",
    "paper_setup",
    "reproduce_paper",
    "knight_variants",
    "profile_variants",
]

#: Published fit of Fig. 2 (Eq. (1)), L = 1024, gamma = 1, D = 1.
PAPER_FIG2: dict[str, float] = {"rho_inf": 0.989749, "delta_rho_inf": 0.150325,
                                "G": 0.230741, "tau": 806.443}
#: Published fits of Fig. 3 (Eq. (13)), gamma = 1.8, at t = 10240 and 102400 from the start.
PAPER_FIG3: dict[float, dict[str, float]] = {
    10240.0: {"rho_1": 0.960768, "s": 5.35083e-4, "beta": 2.15145},
    102400.0: {"rho_1": 0.967761, "s": 5.99141e-4, "beta": 1.8166},
}
#: The origin of the paper's Fig. 1(b): the gap reaches 0.8 at t = 1136.
PAPER_ORIGIN = 1136.0

#: ``{label: (fits, summary)}`` of several fits of one run.
Variants = dict[Any, tuple[xr.Dataset, xr.Dataset]]


@dataclass
class PaperSetup:
    """The two scenes of the reproduction and how Fig. 2 is sampled.

    Attributes
    ----------
    fig2, fig3 : Scene
        The scenes of Figs. 1-2 and of Fig. 3, with their output times.
    log_times, linear_times : numpy.ndarray
        The two samplings of Fig. 2 (both are output times of ``fig2``).
    fig3_times : tuple of float
        The profile times of Fig. 3 (from the start).
    quick : bool
        The small setting of ``--quick``.
    reference3 : dict
        The published Fig. 3 fits at ``fig3_times`` (empty in quick mode).
    """

    fig2: Scene
    fig3: Scene
    log_times: np.ndarray
    linear_times: np.ndarray
    fig3_times: tuple[float, ...]
    quick: bool = False
    reference3: dict[float, dict[str, float]] = field(default_factory=dict)


def paper_setup(*, quick: bool = False, seeds: int = 4) -> PaperSetup:
    """The scenes of the paper's settings (``quick``: L = 256, short times, for tests).

    Parameters
    ----------
    quick : bool
        Small lattice and short runs (seconds): the same pipeline, not the paper's
        numbers.
    seeds : int
        Seeds per setting.

    Returns
    -------
    PaperSetup
    """
    base = files("granlog") / "scenes"
    fig2 = Scene.from_toml(str(base / "paper_fig2.toml"))
    fig3 = Scene.from_toml(str(base / "paper_fig3.toml"))
    if quick:
        fig2 = fig2.replace(L=256, t_max=2e4, n_times=30)
        fig3 = fig3.replace(L=256)
        t3 = (1024.0, 10240.0)
    else:
        t3 = (10240.0, 102400.0)
    lg = log_times(fig2.t_max, fig2.n_times)
    lin = np.linspace(0.0, fig2.t_max, 101).round()
    times = np.unique(np.concatenate([lg, lin]))
    fig2 = fig2.replace(seeds=seeds, times=times.tolist(), profiles=True)
    fig3 = fig3.replace(seeds=seeds, times=[0.0, *t3], profiles=True)
    ref3 = {} if quick else dict(PAPER_FIG3)
    return PaperSetup(fig2=fig2, fig3=fig3, log_times=lg, linear_times=lin, fig3_times=t3,
                      quick=quick, reference3=ref3)


def knight_variants(ds: xr.Dataset, setup: PaperSetup) -> Variants:
    """Knight fits of one run under several samplings and windows.

    Parameters
    ----------
    ds : xarray.Dataset
        The Fig. 2 run of ``setup``.
    setup : PaperSetup

    Returns
    -------
    dict
        ``label -> (fits, summary)``; the first entry is the headline fit (equally
        spaced times from the origin to t_max), the second the log-spaced one.
    """
    t_max = float(setup.fig2.t_max)
    lg = ds.sel(time=setup.log_times)
    lin = ds.sel(time=setup.linear_times)
    step = float(setup.linear_times[1] - setup.linear_times[0])
    variants = {
        f"equally spaced, every {step:g}, t = 0 .. {t_max:g}": (lin, None, None),
        f"log-spaced ({lg.sizes['time']} times), t = 0 .. {t_max:g}": (lg, None, None),
        f"log-spaced, t = {t_max / 1000:g} .. {t_max:g}": (lg, t_max / 1000, None),
        f"log-spaced, t = 0 .. {t_max / 10:g}": (lg, None, t_max / 10),
    }
    out = {}
    for label, (sub, lo, hi) in variants.items():
        fits = fit_knight(sub, lo, hi)
        fits.attrs["sampling"] = label
        out[label] = (fits, ensemble_summary(fits, sub))
    return out


def profile_variants(ds: xr.Dataset, times: tuple[float, ...] | list[float],
                     z_mins: tuple[int, ...] = (2, 1, 3, 5), *,
                     known: dict[int, xr.Dataset] | None = None) -> Variants:
    """Profile fits of one run with several lowest sites ``z_min`` (top_exclude = 3).

    Eq. (13) does not describe the few sites next to the wall, so the fitted s and
    beta depend on where the fit starts.

    Parameters
    ----------
    ds : xarray.Dataset
        A run with profiles (the Fig. 3 run).
    times : sequence of float
        Profile times to fit.
    z_mins : tuple of int
        Lowest sites fitted, one fit each (the first is the default rule).
    known : dict, optional
        ``z_min -> fits`` already made with ``fit_profile(ds, times=times, z_min=...)``
        (e.g. the headline fits, z_min = 2), used instead of fitting again.

    Returns
    -------
    dict
        ``z_min -> (fits, summary)``.
    """
    known = dict(known or {})
    for z0, given in known.items():
        if z0 not in z_mins:
            raise SceneError(f"known: fits for z_min = {z0!r}, which is not one of z_mins = "
                             f"{tuple(z_mins)}")
        made = (given.attrs.get("z_min") if isinstance(given, xr.Dataset) else None,
                list(given["time"].values) if isinstance(given, xr.Dataset) else None)
        if made != (z0, [float(t) for t in times]):
            raise SceneError(f"known[{z0!r}]: not fit_profile(ds, times={list(times)}, "
                             f"z_min={z0}) (z_min {made[0]!r}, times {made[1]!r}); pass "
                             "the fits made with those arguments")
    out = {}
    for z0 in z_mins:
        fits = known.get(z0)
        if fits is None:
            fits = fit_profile(ds, times=list(times), z_min=z0)
        out[z0] = (fits, ensemble_summary(fits))
    return out


def _workers(workers: int | None = None) -> int:
    """Processes for the fits and figures: ``workers``, or the cores this process may use
    (at most 2) when None."""
    if workers is not None:
        return check_int("workers", workers, lo=1)
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(2, cores))


def _compute(tasks: list[Any], workers: int) -> list[Any]:
    """Compute dask.delayed ``tasks`` on ``workers`` processes (forked on Linux, so that
    the workers start with granlog loaded; Ctrl-C left to this process), or in this
    process."""
    if workers <= 1:
        return list(dask.compute(*tasks, scheduler="synchronous"))
    return compute_on_processes(tasks, workers, chunksize=1)  # one task at a time: the
    # fits vary 20x


def _knight_job(ds2: xr.Dataset, setup: PaperSetup, source: str, path: Path,
                path_log: Path) -> Variants:
    """:func:`knight_variants`; the first two (equally spaced, log-spaced) archived."""
    variants = knight_variants(ds2, setup)
    for (fits, _), where in zip(variants.values(), (path, path_log), strict=False):
        fits.attrs["source_path"] = source
        to_netcdf(fits, where)
    return variants


def _profile_job(ds3: xr.Dataset, times: tuple[float, ...], source: str, path: Path
                 ) -> tuple[xr.Dataset, xr.Dataset]:
    """The headline Eq. (13) fits of the Fig. 3 run (archived) and their summary."""
    prof = fit_profile(ds3, times=list(times))
    prof.attrs["source_path"] = source
    psum = ensemble_summary(prof, ds3)
    to_netcdf(prof, path)
    return prof, psum


def _compare_job(finish: Any, results: list[Any], source: str, path: Path, run: xr.Dataset,
                 figure: str) -> tuple[xr.Dataset, str]:
    """The law comparison from its fits, archived, and its section of the report."""
    cmp2 = finish(results)
    cmp2.attrs["source_path"] = source
    to_netcdf(cmp2, path)
    return cmp2, compare_report_section(run, result=cmp2, figure=figure)


def _profile_variants_job(ds3: xr.Dataset, times: tuple[float, ...],
                          prof: tuple[xr.Dataset, xr.Dataset]) -> Variants:
    """:func:`profile_variants`, the default rule's fits (z_min = 2) taken from ``prof``."""
    return profile_variants(ds3, times, known={2: prof[0]})


def _draw_compare(cmp: tuple[xr.Dataset, str], ds: xr.Dataset, path: Path) -> None:
    plot_compare(cmp[0], ds, path)


def _together(*parts: Any) -> tuple[Any, ...]:
    """The results of the job's tasks, as one (the graph's single output)."""
    return parts


def _draw(plot: Any, *args: Any, **kwargs: Any) -> None:
    """Draw one figure into its file (in whichever process runs the task)."""
    plot(*args, **kwargs)


def _draw_fig2(ds2: xr.Dataset, variants: Variants, times: np.ndarray, path: Path,
               reference: dict[str, Any] | None) -> None:
    knight, _ = next(iter(variants.values()))
    plot_density(ds2, knight, times=times, path=path, reference=reference)


def _draw_fig3(ds3: xr.Dataset, prof: tuple[xr.Dataset, xr.Dataset], path: Path,
               reference: dict[float, dict[str, float]] | None) -> None:
    plot_profile_fits(ds3, prof[0], path=path, reference=reference)


def _fits_ok(fits: xr.Dataset) -> str:
    """``"n/N"`` successful fits, and how many converged without identifying their
    parameters (``identified = False``: left out of the means, like any failure)."""
    ok = fits["success"]
    cell = f"{int(ok.sum())}/{ok.size}"
    kept = (~ok & fits["value"].notnull().all("param")).sum()
    if int(kept):
        cell += f" ({int(kept)} not identified)"
    return cell


def _profile_variants_table(variants: Variants, ref: dict[float, dict[str, float]]) -> str:
    lines = ["| t | sites | rho_1 | s | beta | fits ok |", "|---|---|---|---|---|---|"]
    first = next(iter(variants.values()))[0]
    for t in first["time"].values:
        if float(t) in ref:
            r = ref[float(t)]
            lines.append(f"| {t:g} | **paper** | {r['rho_1']:.6g} | {r['s']:.6g} | "
                         f"{r['beta']:.6g} | |")
        for fits, summ in variants.values():
            cells = [format_value(float(summ["mean_value"].sel(time=t, param=p)),
                                  float(summ["sem_value"].sel(time=t, param=p)))
                     for p in ("rho_1", "s", "beta")]
            lines.append(f"| {t:g} | {fits.attrs['site_rule']} | " + " | ".join(cells)
                         + f" | {_fits_ok(fits.sel(time=t))} |")
    return "\n".join(lines)


def _rel(a: float, b: float) -> float:
    return (a - b) / abs(b) if b else np.nan


def _fig2_table(fits: xr.Dataset, summary: xr.Dataset, ref: dict[str, float]) -> str:
    v0 = fits.isel(seed=0)
    flag0 = "" if bool(v0["success"]) else " (not a success: see fits.txt)"
    lines = [
        f"| parameter | paper | mean ± sem over {int(summary['n_fits'])} seeds | seed std | "
        "fit of the seed-averaged curve | seed "
        f"{int(fits['seed'][0])} ± stderr | mean vs paper |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, p in enumerate(summary["param"].values):
        p = str(p)
        m, s = float(summary["mean_value"][k]), float(summary["sem_value"][k])
        lines.append(
            f"| {p} | {ref[p]:.6g} | {format_value(m, s)} | "
            f"{float(summary['std_value'][k]):.3g} | "
            f"{format_value(float(summary['mean_curve_value'][k]), float(summary['mean_curve_stderr'][k]))} | "  # noqa: E501
            f"{format_value(float(v0['value'][k]), float(v0['stderr'][k]))}{flag0} | "
            f"{100 * _rel(m, ref[p]):+.2f} % |")
    return "\n".join(lines)


def _variants_table(variants: Variants, ref: dict[str, float]) -> str:
    params = list(ref)
    lines = ["| sampling and window | " + " | ".join(params) + " | fits ok |",
             "|---|" + "---|" * (len(params) + 1)]
    lines.append("| **paper** | " + " | ".join(f"{ref[p]:.6g}" for p in params) + " | |")
    for label, (fits, summ) in variants.items():
        cells = [format_value(float(summ["mean_value"].sel(param=p)),
                              float(summ["sem_value"].sel(param=p))) for p in params]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {_fits_ok(fits)} |")
    return "\n".join(lines)


def _fig3_table(fits: xr.Dataset, summary: xr.Dataset,
                ref: dict[float, dict[str, float]]) -> str:
    lines = [f"| t (from the start) | parameter | paper | mean ± sem over "
             f"{int(summary['n_fits'])} seeds | seed std | fit of the seed-averaged profile | "
             "mean vs paper |",
             "|---|---|---|---|---|---|---|"]
    for t in fits["time"].values:
        for p in summary["param"].values:
            p = str(p)
            m = float(summary["mean_value"].sel(time=t, param=p))
            s = float(summary["sem_value"].sel(time=t, param=p))
            r = ref.get(float(t), {}).get(p)
            mc = format_value(float(summary["mean_curve_value"].sel(time=t, param=p)),
                              float(summary["mean_curve_stderr"].sel(time=t, param=p)))
            paper = "–" if r is None else f"{r:.6g}"
            diff = "–" if r is None else f"{100 * _rel(m, r):+.2f} %"
            lines.append(f"| {t:g} | {p} | {paper} | {format_value(m, s)} | "
                         f"{float(summary['std_value'].sel(time=t, param=p)):.3g} | {mc} | "
                         f"{diff} |")
    return "\n".join(lines)


def reproduce_paper(out_dir: str | Path, *, quick: bool = False, seeds: int = 4,
                    progress: bool | None = True, workers: int | None = None
                    ) -> dict[str, Any]:
    """Reproduce Figs. 1-3 of the paper: simulate, archive, fit, compare, plot, report.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created): ``fig2-run.nc``, ``fig3-run.nc`` (runs),
        ``fig2-knight.nc`` (Eq. (1), equally spaced times), ``fig2-knight-log.nc``
        (log-spaced times), ``fig3-profile.nc`` (Eq. (13)), ``fig2-compare.nc`` (Eq. (1)
        against its rival laws), ``fig1-profiles.png``, ``fig2-density.png``,
        ``fig3-profiles.png``, ``laws-fig2.png``, ``fits.txt`` and ``report.md``.
    quick : bool
        Small lattice and short runs (seconds), for tests.
    seeds : int
        Seeds per setting (default 4).
    progress : bool, optional
        Progress bars for the runs and one status line per stage on stderr
        (:mod:`granlog.progress`; None: when stderr is a terminal).
    workers : int, optional
        Processes for the fits and figures after the simulations (dask's processes
        scheduler; 1: all in this process, one task after the other). Default: the cores
        this process may use, at most 2. The results do not depend on it.

    Returns
    -------
    dict
        ``paths`` (name -> Path), the fit datasets and summaries (``knight``,
        ``knight_summary``, ``variants``, ``profile``, ``profile_summary``,
        ``profile_variants``), and ``seconds``.
    """
    t0 = _time.perf_counter()
    workers = _workers(workers)
    out = Path(out_dir)
    out = check_folder(out)
    setup = paper_setup(quick=quick, seeds=seeds)

    def say(msg: str) -> None:
        status(f"[granlog paper {_time.perf_counter() - t0:6.1f} s] {msg}", progress)

    paths: dict[str, Path] = {}
    s2 = setup.fig2
    say(f"Figs. 1-2: map Eq. (10), L = {s2.L}, gamma = {s2.gamma}, D = {s2.D}, "
        f"{s2.n_seeds} seeds, origin at gap {s2.gap_threshold}, t = 0 .. {s2.t_max:g}")
    ds2 = run(s2, progress=progress)
    paths["fig2-run"] = out / "fig2-run.nc"  # archived by a task of the graph below
    s3 = setup.fig3
    say(f"Fig. 3: map Eq. (10), L = {s3.L}, gamma = {s3.gamma}, D = {s3.D}, "
        f"{s3.n_seeds} seeds, profiles at t = {', '.join(f'{t:g}' for t in setup.fig3_times)}"
        " from the start")
    ds3 = run(s3, progress=progress)
    paths["fig3-run"] = out / "fig3-run.nc"

    say(f"fitting Eq. (1) and Eq. (13), comparing Eq. (1) with rival laws "
        f"(granlog.compare_laws), figures: {workers} process{'es' if workers > 1 else ''}")
    lg2 = ds2.sel(time=setup.log_times)
    paths["fig1"] = out / "fig1-profiles.png"
    paths["fig2"] = out / "fig2-density.png"
    paths["fig3"] = out / "fig3-profiles.png"
    paths["laws"] = out / "laws-fig2.png"
    ref2 = None if quick else {**PAPER_FIG2, "label": "Eq. (1), paper's parameters"}
    # Eq. (1) against its rivals on the Fig. 2 run (log-spaced times), one task per
    # (law, window); the fits of Eq. (1) and (13) and the figures are tasks next to them
    ctasks = compare_tasks(lg2, restarts=1)
    src2, src3 = str(paths["fig2-run"].resolve()), str(paths["fig3-run"].resolve())
    names = ("fig2-knight", "fig2-knight-log", "fig3-profile", "fig2-compare")
    paths.update({n: out / f"{n}.nc" for n in names})
    # the task names are what a dask profiler shows (benchmarks/paper_job.py)
    variants_t = delayed(_knight_job)(ds2, setup, src2, paths["fig2-knight"],
                                      paths["fig2-knight-log"],
                                      dask_key_name="Eq. (1) fits and variants")
    prof_t = delayed(_profile_job)(ds3, setup.fig3_times, src3, paths["fig3-profile"],
                                   dask_key_name="Eq. (13) fits")
    pvariants_t = delayed(_profile_variants_job)(ds3, setup.fig3_times, prof_t,
                                                 dask_key_name="Eq. (13) variants")
    runs_t = [delayed(to_netcdf)(ds, paths[name], dask_key_name=f"archive {name}")
              for name, ds in (("fig2-run", ds2), ("fig3-run", ds3))]
    fits_t = [delayed(call, pure=False)(dask_key_name=f"compare fit: {label}")
              for call, label in zip(ctasks.calls, ctasks.labels, strict=True)]
    cmp_t = delayed(_compare_job)(ctasks.finish, fits_t, src2, paths["fig2-compare"], lg2,
                                  "laws-fig2.png", dask_key_name="compare ranking")
    drawn = [
        delayed(_draw)(plot_profiles, ds2, path=paths["fig1"], dask_key_name="figure 1"),
        delayed(_draw_fig2)(ds2, variants_t, setup.log_times, paths["fig2"], ref2,
                            dask_key_name="figure 2"),
        delayed(_draw_fig3)(ds3, prof_t, paths["fig3"], setup.reference3 or None,
                            dask_key_name="figure 3"),
        delayed(_draw_compare)(cmp_t, lg2, paths["laws"], dask_key_name="compare figure"),
        *runs_t,
    ]
    if workers > 1:
        preload()  # the forked workers start with matplotlib loaded
    # one output joining everything: dask's ordering then starts with the longest chain
    # (the comparison's fits, its ranking, its figure) and fills in with the rest, instead
    # of leaving that chain to run alone at the end
    job = delayed(_together)(variants_t, prof_t, pvariants_t, cmp_t, *drawn,
                             dask_key_name="paper job")
    variants, (prof, psum), pvariants, (cmp2, cmp_section), *_ = _compute([job], workers)[0]

    say("report")
    knight, ksum = next(iter(variants.values()))

    paths["fits"] = out / "fits.txt"
    write_text(paths["fits"], text_report(knight, ksum) + "\n\n" + text_report(prof, psum),
               what="report")
    seconds = _time.perf_counter() - t0
    paths["report"] = out / "report.md"
    write_text(paths["report"], _report(setup, ds2, ds3, knight, ksum, variants, prof, psum,
                                        pvariants, seconds, __version__)
               + "\n" + cmp_section,
               what="report")
    say(f"done: {out}/report.md")
    return {"paths": paths, "knight": knight, "knight_summary": ksum, "variants": variants,
            "profile": prof, "profile_summary": psum, "profile_variants": pvariants,
            "seconds": seconds}


def _report(setup: PaperSetup, ds2: xr.Dataset, ds3: xr.Dataset, knight: xr.Dataset,
            ksum: xr.Dataset, variants: Variants, prof: xr.Dataset, psum: xr.Dataset,
            pvariants: Variants, seconds: float, version: str) -> str:
    s2, s3 = setup.fig2, setup.fig3
    t_or = ds2["t_origin"].values
    rho0 = ds2["density"].sel(time=0.0).values
    paper_rho0 = PAPER_FIG2["rho_inf"] - PAPER_FIG2["delta_rho_inf"]
    quick = ("\n\n**Quick mode** (small lattice, short runs): the pipeline, not the paper's "
             "numbers; compare with the paper only without --quick.") if setup.quick else ""
    step = setup.linear_times[1] - setup.linear_times[0]
    lines = [
        "# Reproduction of Peng & Ohta, logarithmic density relaxation",
        "",
        f"Made by `granlog paper` (granlog {version}) in {seconds:.0f} s.{quick}",
        "",
        "## Settings",
        "",
        f"* Figs. 1-2: map Eq. (10), L = {s2.L}, gamma = {s2.gamma}, D = {s2.D}, exponential "
        f"mobility, uniform initial densities on [{s2.low}, {s2.high}] "
        f"(`numpy.random.default_rng(seed).uniform`), seeds "
        f"{', '.join(str(s) for s in s2.seed_list)}; clock started per seed when the "
        f"interface gap first reaches {s2.gap_threshold}; t = 0 .. {s2.t_max:g} after the "
        "origin.",
        f"* Fig. 3: the same with gamma = {s3.gamma}, profiles at t = "
        f"{', '.join(f'{t:g}' for t in setup.fig3_times)} counted from the initial state.",
        f"* Gap origin: t = {', '.join(f'{t:g}' for t in t_or)} (paper: {PAPER_ORIGIN:g} for "
        f"its one configuration); rho at the origin {', '.join(f'{r:.4f}' for r in rho0)} "
        f"(paper's fit at t = 0: {paper_rho0:.4f}).",
        "",
        "## Fig. 2: Eq. (1) fitted to rho(t)",
        "",
        f"Fitted at {knight.attrs['n_times']} equally spaced times (every {step:g}) from the "
        f"origin to t = {knight.attrs['t_max']:g}; unweighted least squares (lmfit). "
        "Errors: sem = standard error of the mean over seeds (std / sqrt(n)); the lmfit "
        "standard error of one seed (covariance scaled by the reduced chi-square) measures "
        "the misfit of a deterministic curve, not noise.",
        "",
        _fig2_table(knight, ksum, PAPER_FIG2),
        "",
        "Sensitivity to sampling and fit window (mean ± sem over seeds, same runs):",
        "",
        _variants_table(variants, PAPER_FIG2),
        "",
        "![Fig. 2](fig2-density.png)",
        "",
        "## Fig. 3: Eq. (13) fitted to the particle-phase profiles",
        "",
        f"Sites fitted: {prof.attrs['site_rule']} (z = 1 is the wall's boundary layer; the "
        "interface site and the two below it carry the moving interface; see "
        "docs/fitting.md).",
        "",
        _fig3_table(prof, psum, PAPER_FIG3 if not setup.quick else {}),
        "",
        "Sensitivity to the lowest site fitted (mean ± sem over seeds, same runs; Eq. (13) "
        "does not describe the few sites next to the wall):",
        "",
        _profile_variants_table(pvariants, setup.reference3),
        "",
        "![Fig. 3](fig3-profiles.png)",
        "",
        "## Fig. 1: profiles at three times",
        "",
        "(a) the random initial state, (b) the origin (gap 0.8), (c) t_max after the origin "
        f"(absolute time {t_or[0] + float(ds2['time'][-1]):g} for seed "
        f"{int(ds2['seed'][0])}; the paper shows t = 1024000).",
        "",
        "![Fig. 1](fig1-profiles.png)",
        "",
        "## Archives",
        "",
        "* `fig2-run.nc`, `fig3-run.nc`: the runs (`granlog.open_archive`);",
        "* `fig2-knight.nc` (equally spaced times), `fig2-knight-log.nc` (log-spaced): "
        "Eq. (1) fits; `fig3-profile.nc`: Eq. (13) fits;",
        "* `fits.txt`: tables and lmfit's report of every fit.",
        "",
    ]
    return "\n".join(lines)
