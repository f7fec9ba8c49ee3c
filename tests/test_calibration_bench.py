"""benchmarks/calibration.py runs (quick) and writes its table, JSON and plot.

No timing asserts: the goal (under 30 s on 2 cores for the full setting) is measured by
the benchmark itself.
"""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("matplotlib")


def test_calibration_benchmark_quick_writes_its_files(tmp_path):
    from granlog_benchmarks import BENCHMARKS
    from granlog_benchmarks.calibration import TRUTH, main

    assert BENCHMARKS["calibration"] == ".calibration"
    res = main(tmp_path, quick=True)
    for name in ("calibration.md", "calibration.json", "calibration.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert res["evaluations"] >= res["nfev"] > 0
    assert math.isfinite(res["seconds_per_evaluation"]) and res["seconds_per_evaluation"] > 0
    assert res["success"], res["message"]
    for p, (v, e) in res["values"].items():
        assert abs(v - TRUTH[p]) <= 4 * e, (p, v, e)
    back = json.loads((tmp_path / "calibration.json").read_text())
    assert back["evaluations"] == res["evaluations"]
    assert "| time per evaluation |" in (tmp_path / "calibration.md").read_text()
