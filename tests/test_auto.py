"""Tests of solver = "auto": the cheapest solver meeting target_error."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import solve

import granlog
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


# --------------------------------------------------------------------- honest errors
def _eq9_reference(scene):
    """Eq. (9) by scipy's Radau at a tight tolerance, from granlog's NumPy flux (no kernel)."""
    from scipy.integrate import solve_ivp

    from granlog.initial import initial_profiles
    from granlog.mobility import flux

    rho0 = initial_profiles(scene)
    times = scene.output_times()
    out = []
    for y0 in rho0:
        def rhs(t, y):
            F = flux(np.clip(y, 0.0, 1.0), scene.gamma, scene.mobility)
            return scene.D * (F[1:] - F[:-1])

        sol = solve_ivp(rhs, (0.0, times[-1]), y0, method="Radau", t_eval=times,
                        rtol=1e-11, atol=1e-14)
        assert sol.success, sol.message
        z = np.arange(1, scene.L + 1)
        B = y0.sum()
        out.append(B * B / (2.0 * (z @ sol.y)))
    return np.array(out)


@pytest.mark.parametrize("kw", [
    dict(gamma=3.0), dict(mobility="fermi"), dict(gamma=0.3, D=0.5),
])
def test_auto_meets_its_target_where_the_table_is_wrong(kw):
    import granlog

    sc = Scene(L=32, seeds=2, solver="auto", target_error=1e-6, t_max=1e5, n_times=16, **kw)
    ds = granlog.run(sc, progress=False)
    ref = _eq9_reference(sc)
    err = float(np.max(np.abs(ds["density"].values - ref)))
    assert err <= 1e-6, (err, ds.attrs["solver_attempts"])
    # what it reports is what it measured, and the measure is right within a factor
    est = ds.attrs["solver_error_estimate"]
    assert est <= 1e-6
    assert err <= 10 * est + 1e-9, (err, est)
    assert "ode(rtol=" in ds.attrs["solver_error_reference"]


def test_auto_tightens_until_the_estimate_meets_the_target(monkeypatch):
    monkeypatch.setattr(auto, "load_table", lambda path=None: TABLE)
    L = 24
    rho0 = np.random.default_rng(0).uniform(0, 1, (1, L))
    times = np.array([0.0, 10.0, 1e3])
    sc = Scene(L=L, solver="auto", target_error=1e-9)
    res = solve("auto", sc, rho0, times)
    assert res.attrs["solver_picked"] == "ode" and res.attrs["error_estimate"] <= 1e-9
    assert res.attrs["picked_rtol"] <= 1e-6  # the table's start, or tighter
    # a closed-form start that misses its target (its error here: 0.069) gives way to
    # the ode
    sc = Scene(L=L, solver="auto", target_error=0.05)
    res = solve("auto", sc, rho0, np.array([0.0, 10.0, 1e3, 1e5, 1e7]))
    assert res.attrs["error_estimate"] <= 0.05 and res.attrs["solver_picked"] == "ode"
    assert res.attrs["attempts"].startswith("meanfield: estimated error 0.06")


def test_auto_fails_clearly_when_it_cannot_meet_the_target(monkeypatch):
    monkeypatch.setattr(auto, "MAX_ATTEMPTS", 1)
    monkeypatch.setattr(auto, "load_table", lambda path=None: TABLE)
    rho0 = np.random.default_rng(0).uniform(0, 1, (1, 24))
    sc = Scene(L=24, solver="auto", target_error=0.05)
    with pytest.raises(granlog.SolverFailure, match="could not meet target_error = 0.05: "
                       "meanfield: estimated error"):
        solve("auto", sc, rho0, np.array([0.0, 10.0, 1e3, 1e5, 1e7]))
