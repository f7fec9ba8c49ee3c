"""benchmarks/_report.py: the machine record (load, CPU time stolen by the hypervisor)."""

from __future__ import annotations

import pytest

from granlog_benchmarks import _report


def test_steal_and_idle_are_fractions_of_the_cpu_time_between_the_two_calls(monkeypatch):
    counters = iter([
        [100, 0, 50, 1000, 10, 0, 5, 200, 0, 0],   # user nice system idle iowait irq softirq steal
        [400, 0, 150, 1300, 20, 0, 15, 500, 0, 0],
    ])
    monkeypatch.setattr(_report, "_cpu_counters", lambda: next(counters))
    start = _report.load()
    m = _report.record(start)
    d = [300, 0, 100, 300, 10, 0, 10, 300]
    assert m["steal"] == pytest.approx(300 / sum(d))
    assert m["idle"] == pytest.approx(310 / sum(d))
    assert f"steal): {100 * 300 / sum(d):.0f} %" in _report.describe(m)
    assert len(m["load_start"]) == len(m["load_end"]) == 3


def test_without_counters_the_record_has_no_steal(monkeypatch):
    monkeypatch.setattr(_report, "_cpu_counters", lambda: None)
    m = _report.record(_report.load())
    assert "steal" not in m and "steal" not in _report.describe(m)
    assert m["cores"] >= 1


def test_conditions_name_the_load_and_the_steal_when_recorded():
    m = {"load_start": [0.7, 1.0, 1.2], "load_end": [1.4, 1.1, 1.2], "steal": 0.144}
    assert _report.conditions(m) == "load 0.7 -> 1.4, steal 14 %"
    del m["steal"]
    assert _report.conditions(m) == "load 0.7 -> 1.4"
