"""benchmarks/paper_job.py runs (quick) and writes its table, JSON and plot.

No timing asserts: the goal (``granlog paper`` <= 1.5 x its simulations) is measured by
the benchmark on a quiet machine. Slow (about a minute: the quick job twice, and the
commands as subprocesses): ``pytest -m slow tests/test_paper_bench.py``.
"""

from __future__ import annotations

import json

import pytest

pytest.importorskip("matplotlib")


@pytest.mark.slow
def test_paper_benchmark_quick_writes_its_files(tmp_path):
    from granlog_benchmarks import BENCHMARKS
    from granlog_benchmarks.paper_job import main

    assert BENCHMARKS["paper"] == ".paper_job"
    res = main(tmp_path, quick=True)
    for name in ("paper_job.md", "paper_job.json", "paper_job.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert res["ratio"] == pytest.approx(res["job_s"] / res["simulations_s"])
    assert res["job_s"] == min(res["job_all_s"]) and len(res["job_all_s"]) == res["repeats"]
    stages = [st["stage"] for st in res["stages"]]
    assert stages[0].startswith("Figs. 1-2") and stages[-1] == "report"
    tasks = {t["task"] for t in res["tasks"]}
    assert {"compare ranking", "compare figure", "archive fig2-run"} <= tasks
    cmd = res["commands"]
    assert cmd["ratio"] == pytest.approx(cmd["job_s"] / cmd["runs_s"])
    back = json.loads((tmp_path / "paper_job.json").read_text())
    assert back["commands"]["runs_s"] == pytest.approx(cmd["runs_s"])
    ser = res["serial"]  # the same graph on one process: CPU per task, and the floor
    rows = {t["task"]: t["seconds"] for t in ser["tasks"]}
    assert {"compare ranking", "compare figure", "figure 1"} <= set(rows)
    assert rows["all tasks"] == pytest.approx(sum(v for k, v in rows.items()
                                                  if k != "all tasks"))
    assert ser["graph_cpu_s"] == rows["all tasks"] == min(ser["graph_cpu_all_s"]) > 0
    fastest = res["stages"]
    outside = res["job_s"] - sum(st["seconds"] for st in fastest
                                 if st["stage"].startswith("fitting"))
    assert ser["floor"] == pytest.approx((outside + ser["graph_cpu_s"] / 2)
                                         / res["simulations_s"])
    md = (tmp_path / "paper_job.md").read_text()
    assert "As commands" in md and "| ratio |" in md and "floor" in md
