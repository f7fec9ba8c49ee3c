"""benchmarks/levels.py runs (quick) and writes its table, JSON and plot.

No timing asserts: the goal (the hybrid map-accurate to 1e-6 at the last time, >= 10x
faster than the map) is measured by the benchmark. What is checked here is what does not
depend on the machine: every level ran, the hybrid is the map before its switch, and its
error after the switch shrinks as the switch moves later.
"""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("matplotlib")


def test_levels_benchmark_quick_writes_its_files(tmp_path):
    from granlog_benchmarks import BENCHMARKS
    from granlog_benchmarks.levels import main

    assert BENCHMARKS["levels"] == ".levels"
    res = main(tmp_path, quick=True)
    for name in ("levels.md", "levels.json", "levels.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    levels = {r["level"] for r in res["levels"]["rows"]}
    assert levels == {"map", "ode", "meanfield", "asymptotic", "hybrid"}
    for r in res["levels"]["rows"]:
        assert math.isfinite(r["wall_s"]) and r["wall_s"] > 0
    rows = res["hybrid"]["rows"]
    assert all(r["bitwise_before_switch"] for r in rows)
    errs = [r["error_after_switch"] for r in rows]
    assert errs == sorted(errs, reverse=True) and errs[-1] < 1e-6
    assert "load" in res["summary"]
    back = json.loads((tmp_path / "levels.json").read_text())
    assert back["hybrid"]["t_max"] == res["hybrid"]["t_max"]
    assert "granlog bench --only levels --quick" in (tmp_path / "levels.md").read_text()
