"""benchmarks/fits.py runs (quick) and writes its table, JSON and plot.

No timing asserts: the speed goals (compare_laws per fit <= 6 x fit_knight per seed,
2 worker processes >= 1.8 x one) are measured by the benchmark, on a quiet machine.
"""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("distributed")
pytest.importorskip("matplotlib")


def test_fits_benchmark_quick_writes_its_files(tmp_path):
    from granlog_benchmarks import BENCHMARKS
    from granlog_benchmarks.fits import main

    assert BENCHMARKS["fits"] == ".fits"
    res = main(tmp_path, quick=True)
    for name in ("fits.md", "fits.json", "fits.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    costs, procs = res["costs"], res["processes"]
    for ratio in (costs["ratio_compare_to_knight"], costs["speedup_projection"],
                  procs["speedup"]):
        assert math.isfinite(ratio) and ratio > 0
    assert costs["same_winners_plain"]
    assert procs["best"][1]["success"] == procs["best"][2]["success"] == procs["seeds"]
    assert procs["quarter"]["seeds"] == procs["seeds"] // 4
    assert "compare_laws" in res["summary"] and "load" in res["summary"]
    back = json.loads((tmp_path / "fits.json").read_text())
    assert back["processes"]["chunk"] == procs["chunk"]
    md = (tmp_path / "fits.md").read_text()
    assert "| `compare_laws` |" in md and "Speed-up 1 -> 2 workers" in md


def test_fit_knight_on_worker_processes_is_the_eager_fit(tmp_path):
    """Chunks of an archive fitted on 2 processes: the Model pickles, the numbers match."""
    import xarray as xr

    import granlog
    from granlog_benchmarks.fits import synthetic_archive

    path = synthetic_archive(tmp_path / "synth.nc", 24, n_times=40)
    eager = granlog.fit_knight(granlog.open_archive(path))
    ds = granlog.open_archive(path, chunks={"seed": 8})
    lazy = granlog.fit_knight(ds)
    assert lazy["value"].chunks is not None
    fits = lazy.compute(scheduler="processes", num_workers=2)
    ds.close()
    fits.attrs["history"] = eager.attrs["history"]
    xr.testing.assert_identical(eager, fits)
    assert bool(eager["success"].all())
