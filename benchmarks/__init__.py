"""granlog benchmarks: speed and accuracy measured as ratios within one run.

Each benchmark module exposes ``main(out_dir, quick=False) -> dict`` and writes a
Markdown table, a JSON file and a PNG plot into ``out_dir``. ``granlog bench`` runs
them; ``python -m benchmarks`` does the same.
"""

from __future__ import annotations

import importlib
import json
import time
from pathlib import Path

__all__ = ["BENCHMARKS", "run_benchmarks"]

#: benchmark name -> module (each with ``main(out_dir, quick=False)``)
BENCHMARKS = {
    "map": "benchmarks.map_throughput",
    "work-precision": "benchmarks.work_precision",
    "sweep": "benchmarks.scaling",
    "fits": "benchmarks.fits",
}


def run_benchmarks(out_dir, *, quick=False, only=None):
    """Run the benchmarks (all, or those named in ``only``) and write their outputs.

    Returns a dict name -> result dict (or ``{"skipped": reason}``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name, modname in BENCHMARKS.items():
        if only and name not in only:
            continue
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
            results[name] = {"skipped": "not part of this version"}
            continue
        t0 = time.perf_counter()
        results[name] = mod.main(out / name, quick=quick)
        results[name]["wall_seconds"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(results, indent=2, default=str))
    return results
