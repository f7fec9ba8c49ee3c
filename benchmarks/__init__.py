"""granlog benchmarks: speed and accuracy measured as ratios within one run.

Installed as ``granlog_benchmarks`` (the folder ``benchmarks/`` of the repository).
Each benchmark module exposes ``main(out_dir, quick=False) -> dict`` and writes a
Markdown table, a JSON file and a PNG plot into ``out_dir``. ``granlog bench`` runs
them; ``python -m granlog_benchmarks`` does the same.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import time

from granlog.outputs import check_folder, write_text

__all__ = ["BENCHMARKS", "run_benchmarks"]

#: benchmark name -> module of this package, relative (each with ``main(out_dir, quick=False)``)
BENCHMARKS = {
    "map": ".map_throughput",
    "work-precision": ".work_precision",
    "sweep": ".scaling",
    "startup": ".startup",
    "fits": ".fits",
    "levels": ".levels",
    "paper": ".paper_job",
    "small-sweep": ".small_sweep",
    "calibration": ".calibration",
}


def run_benchmarks(out_dir, *, quick=False, only=None):
    """Run the benchmarks (all, or those named in ``only``) and write their outputs.

    Parameters
    ----------
    out_dir : str or Path
        Output folder; each benchmark writes into ``out_dir / name``, and
        ``out_dir / "summary.json"`` collects the results.
    quick : bool
        Small sizes (seconds, for CI).
    only : iterable of str, optional
        Names of :data:`BENCHMARKS` to run (default: all).

    Returns
    -------
    dict
        name -> result dict of the benchmark (or ``{"skipped": reason}`` for a module
        that is not part of this version).
    """
    out = check_folder(out_dir)  # before the work, by granlog's output policy
    results = {}
    for name, modname in BENCHMARKS.items():
        if only and name not in only:
            continue
        fullname = importlib.util.resolve_name(modname, __name__)
        try:
            mod = importlib.import_module(fullname)
        except ModuleNotFoundError as exc:
            if exc.name != fullname:
                raise
            results[name] = {"skipped": "not part of this version"}
            continue
        t0 = time.perf_counter()
        results[name] = mod.main(out / name, quick=quick)
        results[name]["wall_seconds"] = time.perf_counter() - t0
    write_text(out / "summary.json", json.dumps(results, indent=2, default=str),
               what="benchmark summary")
    return results
