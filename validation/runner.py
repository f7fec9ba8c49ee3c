"""Run the validation suite and write its report; the exit code says whether it passed.

``python -m granlog_validation [--quick] [-o DIR]`` and ``granlog validate [--quick]
[-o DIR]`` both call :func:`main`; the options are those of
:func:`granlog.commands.validate.add_arguments` (defined once, there).
"""

from __future__ import annotations

import argparse
import os
import time as _time
from pathlib import Path

import numpy as np

# the options are defined once, by the command (building its parser imports nothing of
# this package): ``granlog validate`` and ``python -m granlog_validation`` cannot drift apart
from granlog.commands.validate import add_arguments
from granlog.outputs import check_folder

from .config import FULL, QUICK
from .results import Check, Section, Table

__all__ = ["run_suite", "main", "add_arguments", "MASS_TOL", "HELP"]

HELP = ("validate granlog against an independent FiPy solve, a tight scipy solve of "
        "Eq. (9), the continuum limit, the mean field and Eq. (30)")

#: Asserted: relative mass drift of every solve made by the suite itself.
MASS_TOL = 1e-10


def _mass_section(sections):
    sec = Section(key="mass", title="Mass conservation in every solve")
    rows = []
    for s in sections:
        for name, c in s.curves.items():
            if c.mass is None or np.all(~np.isfinite(c.mass)):
                continue  # mean field / asymptotics: the mass is a parameter there
            drift = c.mass_drift()
            own = not name.startswith("granlog")
            rows.append([s.key, name, f"{drift:.2g}", "yes" if own else "granlog's"])
            if own:
                sec.checks.append(Check(name=f"mass drift: {s.key} / {name}", value=drift,
                                        tolerance=f"<= {MASS_TOL:g}",
                                        passed=bool(drift <= MASS_TOL),
                                        note="max_t |B(t) - B(0)| / B(0)"))
    sec.tables.append(Table(title="max_t |B(t) - B(0)| / B(0)",
                            headers=["study", "solve", "relative mass drift",
                                     "asserted <= 1e-10"], rows=rows,
                            note="granlog's map is asserted in the lattice study against "
                                 "its own documented bound."))
    return sec


def run_suite(cfg, outdir, *, plots=True, log=print):
    """Run every study for ``cfg`` and write the report into ``outdir``.

    Returns
    -------
    (list of Section, bool)
        The sections and whether every asserted check passed.
    """
    os.environ.setdefault("FIPY_SOLVERS", "scipy")
    from .compare import run_comparison  # noqa: PLC0415 (keeps --help light)
    from .report import write_report  # noqa: PLC0415
    from .study_continuum import run_continuum_study  # noqa: PLC0415
    from .study_fipy import run_fipy_study  # noqa: PLC0415

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    t0 = _time.perf_counter()
    sections = []
    log(f"validation ({cfg.name}): FiPy dz = 1 against Eq. (9) ...")
    s1 = run_fipy_study(cfg)
    sections.append(s1)
    log(f"  {s1.seconds:.1f} s; lattice scene L = {cfg.L}: all levels ...")
    s2 = run_comparison(cfg, s1)
    sections.append(s2)
    log(f"  {s2.seconds:.1f} s; continuum limit ...")
    s3 = run_continuum_study(cfg)
    sections.append(s3)
    log(f"  {s3.seconds:.1f} s; report ...")
    sections.append(_mass_section([s1, s2, s3]))
    elapsed = _time.perf_counter() - t0
    ok = all(c.passed for s in sections for c in s.checks)
    write_report(cfg, sections, outdir, elapsed=elapsed, passed=ok, plots=plots)
    log(f"validation ({cfg.name}): {'PASSED' if ok else 'FAILED'} in {elapsed:.0f} s; "
        f"report {outdir / 'report.md'}")
    return sections, ok


def main(args=None):
    """Entry point; ``args`` is an argparse namespace or a list of strings.

    Returns
    -------
    int
        0 when every asserted agreement holds, 1 otherwise.
    """
    if args is None or isinstance(args, list | tuple):
        parser = argparse.ArgumentParser(prog="python -m granlog_validation", description=HELP)
        add_arguments(parser)
        args = parser.parse_args(args)
    check_folder(args.output)  # before an hour of computing, not after
    cfg = QUICK if args.quick else FULL
    _, ok = run_suite(cfg, args.output, plots=not getattr(args, "no_plots", False))
    return 0 if ok else 1
