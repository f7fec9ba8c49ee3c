"""Tests of solver = "auto": the cheapest solver meeting target_error."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import solve

from granlog import ExecutionError, Scene, SceneError
from granlog.solvers import auto

TABLE = {
    "config": {"L": 1024, "gamma": 1.0, "D": 1.0, "mobility": "exponential", "t_max": 1e8},
    "entries": [
        {"solver": "ode", "label": "ode rtol=1e-4", "rtol": 1e-4, "atol": 1e-8,
         "error": 2e-8, "seconds": 0.2, "status": "ok"},
        {"solver": "ode", "label": "ode rtol=1e-6", "rtol": 1e-6, "atol": 1e-10,
         "error": 1e-10, "seconds": 0.5, "status": "ok"},
        {"solver": "ode", "label": "ode rtol=1e-3", "rtol": 1e-3, "atol": 1e-7,
         "error": None, "seconds": None, "status": "failed"},
        {"solver": "scipy-bdf", "label": "bdf", "rtol": 1e-4, "atol": 1e-8,
         "error": 1e-12, "seconds": 0.001, "status": "ok"},
        {"solver": "map", "label": "map", "error": 3e-3, "seconds": 0.0001, "status": "ok"},
        {"solver": "meanfield", "label": "meanfield", "error": 0.05, "seconds": 1e-3,
         "status": "ok"},
        {"solver": "asymptotic", "label": "asymptotic", "error": None, "seconds": 1e-4,
         "status": "failed"},
    ],
}


@pytest.mark.parametrize(
    "target, solver, rtol",
    [(1e-9, "ode", 1e-6), (1e-7, "ode", 1e-4), (0.06, "meanfield", None),
     (0.01, "ode", 1e-4)],
)
def test_picks_cheapest_meeting_target(target, solver, rtol):
    e = auto.pick_solver(target, table=TABLE)
    assert e["solver"] == solver
    if rtol is not None:
        assert e["rtol"] == rtol


def test_peers_and_map_never_picked():
    # scipy BDF and the map are cheaper and (for BDF) more accurate in this table
    for target in (1e-11, 1e-2):
        try:
            e = auto.pick_solver(target, table=TABLE)
        except SceneError:
            continue
        assert e["solver"] in auto.CANDIDATES


def test_profiles_restrict_to_ode():
    assert auto.pick_solver(0.06, profiles=True, table=TABLE)["solver"] == "ode"


def test_unreachable_target_names_target_and_best():
    with pytest.raises(SceneError, match=r"target_error = 1e-11.*best is 1e-10"):
        auto.pick_solver(1e-11, table=TABLE)


def test_solve_auto_runs_the_pick_and_records_it(monkeypatch):
    monkeypatch.setattr(auto, "load_table", lambda path=None: TABLE)
    L = 24
    rho0 = np.random.default_rng(0).uniform(0, 1, (1, L))
    times = np.array([0.0, 10.0, 1e3])
    sc = Scene(L=L, solver="auto", target_error=1e-7)
    res = solve("auto", sc, rho0, times)
    assert res.attrs["solver_picked"] == "ode"
    assert res.attrs["picked_rtol"] == 1e-4 and res.attrs["atol"] == 1e-8
    assert res.attrs["target_error"] == 1e-7
    assert "L = 1024" in res.attrs["work_precision_config"]
    sc = Scene(L=L, solver="auto", target_error=0.08)
    res = solve("auto", sc, rho0, times)
    assert res.attrs["solver_picked"] == "meanfield" and res.rho_last is None


def test_shipped_table_is_usable():
    table = auto.load_table()
    assert {"config", "entries"} <= set(table)
    ode = [e for e in table["entries"] if e["solver"] == "ode" and e["status"] == "ok"]
    assert len(ode) >= 3
    assert all(math.isfinite(e["error"]) and e["seconds"] > 0 for e in ode)
    # the default target is reachable, and a tighter target picks a tighter rtol
    loose = auto.pick_solver(1e-5, table=table)
    floor = max(min(e["error"] for e in ode), table["reference"]["agreement"])
    tight = auto.pick_solver(floor * 1.01, table=table)
    assert tight["solver"] == "ode" and tight["seconds"] >= loose["seconds"]


def test_missing_table_is_a_clear_error(tmp_path):
    with pytest.raises(ExecutionError, match="work-precision table"):
        auto.load_table(tmp_path / "none.json")


def test_errors_floored_at_reference_agreement():
    table = dict(TABLE, reference={"agreement": 1e-9})
    assert auto.pick_solver(1e-9, table=table)["rtol"] == 1e-6  # error 1e-10, floored
    with pytest.raises(SceneError, match="reference uncertainty"):
        auto.pick_solver(5e-10, table=table)
