"""Schedules of gamma and D (scene field ``schedule``) on the map, the ode and the mean field.

References are independent of granlog: a plain-numpy twin of the map Eq. (10) switching
its parameters at the breakpoints, scipy's solve_ivp of Eq. (9) and of Eq. (23) restarted
at each breakpoint, exact invariants, and the plain run (a schedule that changes nothing
is bitwise the plain run).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _digest import digest_dataset
from conftest import numpy_flux, numpy_map_vec
from scipy.integrate import solve_ivp

import granlog
from granlog import Scene, SceneError, UnstableRunError
from granlog.engine import run_scene
from granlog.solvers.base import Problem, get_solver

SCHED = [{"t": 37.0, "gamma": 0.5}, {"t": 60.0, "gamma": 2.0, "D": 0.7}]


def _start(L, seed):
    return np.random.default_rng(seed).uniform(0.0, 1.0, L)


def _in_force(t, gamma, D, schedule):
    """gamma, D in force at absolute time t (entries with entry t <= t), by hand."""
    for e in schedule:
        if e["t"] <= t:
            gamma, D = e.get("gamma", gamma), e.get("D", D)
    return gamma, D


# --------------------------------------------------------------------- the map
def _twin_map(rho, t_abs, steps, gamma, D, schedule, law="exponential"):
    """The numpy twin, one step at a time with the values in force at its start."""
    for k in range(steps):
        g, d = _in_force(t_abs + k, gamma, D, schedule)
        rho = numpy_map_vec(rho, 1, g, d, law)
    return rho


def _twin_gap_origin(rho, gamma, D, schedule, thr, threshold=1e-6):
    """First step t >= 1 with gap(t - 1) < thr <= gap(t), by hand."""

    def gap_of(r):
        occ = np.flatnonzero(r > threshold)
        b = occ[-1] + 1 if occ.size else 0
        above = r[b] if b < r.size else 0.0
        return (r[b - 1] - above) if b else 0.0

    prev = gap_of(rho)
    t = 0
    while True:
        rho = _twin_map(rho, t, 1, gamma, D, schedule)
        t += 1
        g = gap_of(rho)
        if prev < thr <= g:
            return t, rho
        prev = g
        assert t < 100_000


@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_map_matches_the_numpy_twin_across_breakpoints(law):
    L, times = 48, [0, 10, 36, 37, 38, 59, 60, 61, 150]
    sched = [{"t": 0.0, "D": 0.8}, *SCHED, {"t": 100.0, "gamma": 1.3}]
    s = Scene(L=L, seeds=[0, 3], times=times, gamma=1.0, D=0.9, mobility=law,
              schedule=sched, profiles=True)
    ds = run_scene(s)
    for i, seed in enumerate([0, 3]):
        rho, t = _start(L, seed), 0
        for k, tk in enumerate(times):
            rho = _twin_map(rho, t, tk - t, 1.0, 0.9, sched, law)
            t = tk
            np.testing.assert_allclose(ds["rho"].values[i, k], rho, rtol=0, atol=1e-12)


def test_map_gap_origin_on_each_seeds_clock():
    """origin = "gap": the breakpoints are absolute, each seed switches on its own clock
    (during the origin search too), and the dataset records them on its time axis."""
    L = 48
    sched = [{"t": 50.0, "gamma": 0.7}, {"t": 240.0, "gamma": 1.6, "D": 0.6}]
    s = Scene(L=L, seeds=[0, 1, 2], times=[0, 5, 40, 200, 400], origin="gap",
              gap_threshold=0.8, schedule=sched, profiles=True)
    ds = run_scene(s)
    for i, seed in enumerate([0, 1, 2]):
        t0, rho = _twin_gap_origin(_start(L, seed), 1.0, 1.0, sched, 0.8)
        assert ds["t_origin"].values[i] == t0
        np.testing.assert_array_equal(ds["schedule_time"].values[i], [50.0 - t0, 240.0 - t0])
        done = 0
        for k, tk in enumerate(ds["time"].values.astype(int)):
            rho = _twin_map(rho, t0 + done, tk - done, 1.0, 1.0, sched)
            done = tk
            np.testing.assert_allclose(ds["rho"].values[i, k], rho, rtol=0, atol=1e-12)
            g, d = _in_force(t0 + tk, 1.0, 1.0, sched)
            assert ds["gamma_in_force"].values[i, k] == g
            assert ds["D_in_force"].values[i, k] == d
    assert ds["gamma_in_force"].dims == ("seed", "time")
    assert len(set(ds["t_origin"].values)) > 1  # the clocks really differ


def test_map_bounded_calls_split_across_breakpoints_bitwise(monkeypatch):
    """Calls of bounded work cut through segments anywhere: the same steps, bit for bit."""
    from granlog.solvers import map as map_mod

    s = Scene(L=64, seeds=3, t_max=3000, n_times=7, schedule=[
        {"t": 333.0, "gamma": 0.6}, {"t": 1001.0, "gamma": 1.7, "D": 0.5},
        {"t": 1002.0, "D": 0.9}])
    one = run_scene(s)
    monkeypatch.setattr(map_mod, "SITE_UPDATES_PER_CALL", 64 * 2 * 17)  # 17-step calls
    many = run_scene(s)
    assert digest_dataset(one) == digest_dataset(many)


def test_map_continued_run_keeps_the_absolute_breakpoints(tmp_path):
    sched = [{"t": 30.0, "gamma": 0.5}, {"t": 90.0, "gamma": 2.0, "D": 0.6}]
    whole = run_scene(Scene(L=40, seeds=2, times=[0, 50, 120], schedule=sched))
    first = run_scene(Scene(L=40, seeds=2, times=[0, 50], schedule=sched))
    path = granlog.to_netcdf(first, tmp_path / "first.nc")
    rest = run_scene(Scene(L=40, times=[0, 50, 120], schedule=sched, start_from=str(path)))
    np.testing.assert_array_equal(rest["rho_last"].values, whole["rho_last"].values)
    np.testing.assert_array_equal(rest["gamma_in_force"].values, [2.0])
    np.testing.assert_array_equal(rest["D_in_force"].values, [0.6])


# --------------------------------------------------------------------- invariants
@pytest.mark.parametrize("solver", ["map", "ode"])
def test_mass_conserved_and_H_non_increasing_across_breakpoints(solver):
    sched = [{"t": 20.0, "gamma": 0.4}, {"t": 45.0, "gamma": 2.5, "D": 0.5},
             {"t": 80.0, "gamma": 0.9, "D": 1.0}]
    times = list(range(0, 121))
    s = Scene(L=48, seeds=2, times=times, solver=solver, schedule=sched, profiles=True,
              rtol=1e-9)
    ds = run_scene(s)
    rho = ds["rho"].values
    B = ds["mass"].values
    np.testing.assert_allclose(rho.sum(axis=-1), B[:, None] * np.ones(len(times)),
                               rtol=1e-12, atol=0)
    H = ds["H"].values
    assert np.all(np.diff(H, axis=1) <= 1e-12 * H[:, 1:])
    assert np.all((rho >= -1e-9) & (rho <= 1 + 1e-9))


# --------------------------------------------------------------------- the ode
def _ivp_piecewise(y0, times, gamma, D, schedule, law="exponential"):
    """solve_ivp of Eq. (9) restarted at each breakpoint with the values in force."""
    bps = [e["t"] for e in schedule if 0 < e["t"] < times[-1]]
    edges = [0.0, *bps, float(times[-1])]
    out = np.empty((len(times), y0.size))
    y = np.array(y0, dtype=float)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        g, d = _in_force(a, gamma, D, schedule)

        def f(_, yy, g=g, d=d):
            F = numpy_flux(yy, g, law)
            return d * (F[1:] - F[:-1])

        inside = [k for k, t in enumerate(times) if a <= t <= b]
        ev = sorted({*(times[k] for k in inside), b})
        r = solve_ivp(f, (a, b), y, method="LSODA", t_eval=ev, rtol=1e-12, atol=1e-15,
                      lband=1, uband=1)
        assert r.success, r.message
        at = dict(zip(ev, r.y.T, strict=True))
        out[inside] = [at[times[k]] for k in inside]
        y = r.y[:, -1]  # the state reached at the breakpoint b
    return out


@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_ode_matches_solve_ivp_with_piecewise_rates(law):
    L = 32
    sched = [{"t": 3.5, "gamma": 0.5}, {"t": 17.25, "gamma": 2.0, "D": 0.4},
             {"t": 120.0, "D": 1.5}]
    times = [0.0, 1.0, 3.5, 10.0, 17.25, 17.5, 60.0, 200.0]
    y0 = _start(L, 4)
    s = Scene(L=L, initial=y0, times=times, solver="ode", mobility=law, gamma=1.0, D=1.0,
              schedule=sched, rtol=1e-10, atol=1e-14, profiles=True)
    ds = run_scene(s)
    ref = _ivp_piecewise(y0, times, 1.0, 1.0, sched, law)
    B = y0.sum()
    dens = B**2 / (2 * (ref * np.arange(1, L + 1)).sum(axis=1))
    np.testing.assert_allclose(ds["density"].values[0], dens, rtol=0, atol=1e-7)
    np.testing.assert_allclose(ds["rho"].values[0], ref, rtol=0, atol=1e-6)


def test_ode_lands_on_each_breakpoint():
    """The right-hand side jumps at a breakpoint: a step across it would smear the kink;
    RODAS4 lands there, so the result equals two runs, the second from the first's state."""
    L, y0 = 32, _start(32, 2)
    kw = dict(L=L, solver="ode", rtol=1e-10, atol=1e-14)
    sched = [{"t": 7.3, "gamma": 0.45, "D": 0.6}]
    both = run_scene(Scene(initial=y0, times=[0.0, 30.0], schedule=sched, **kw))
    a = run_scene(Scene(initial=y0, times=[0.0, 7.3], **kw))
    b = get_solver("ode").solve(Problem.from_scene(
        Scene(gamma=0.45, D=0.6, times=[0.0, 30.0 - 7.3], **kw), a["rho_last"].values,
        [0.0, 30.0 - 7.3], t_start=[7.3]))
    np.testing.assert_allclose(both["rho_last"].values, b.rho_last, rtol=0, atol=1e-12)


# --------------------------------------------------------------------- the mean field
@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_meanfield_matches_solve_ivp_of_eq23_with_piecewise_rates(law):
    L, k = 64, 1.0
    sched = [{"t": 40.0, "gamma": 0.5}, {"t": 300.0, "gamma": 2.0, "D": 0.5},
             {"t": 2000.0, "gamma": 0.8}]
    times = np.array([0.0, 10.0, 40.0, 41.0, 299.0, 300.0, 1000.0, 5000.0])
    y0 = _start(L, 1)
    s = Scene(L=L, initial=y0, times=times.tolist(), solver="meanfield", mobility=law,
              schedule=sched)
    ds = run_scene(s)
    B = y0.sum()
    b0 = np.flatnonzero(y0 > s.interface_threshold)[-1] + 1
    a = [B / b0]
    edges = [0.0, 40.0, 300.0, 2000.0, 5000.0]
    out = {0.0: a[0]}
    y = a[0]
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        g, D = _in_force(lo, 1.0, 1.0, sched)

        def m(al, g=g):
            return np.exp(-al / g) if law == "exponential" else 1 / (1 + np.exp((al - 1) / g))

        def f(_, x, g=g, D=D, m=m):
            return k * D / B * x**2 * m(x / (1 - x))

        ev = sorted({*(t for t in times if lo < t <= hi), hi})
        r = solve_ivp(f, (lo, hi), [y], method="LSODA", t_eval=ev, rtol=1e-12, atol=1e-15)
        assert r.success
        out.update(zip(ev, r.y[0], strict=True))
        y = float(r.y[0, -1])  # the density reached at the breakpoint hi
    ref = np.array([out[t] for t in times])
    np.testing.assert_allclose(ds["density"].values[0], ref, rtol=0, atol=1e-7)


def test_meanfield_gap_origin_follows_the_schedule():
    y0 = np.full(64, 0.45)
    sched = [{"t": 5.0, "gamma": 0.4}]
    ds = run_scene(Scene(L=64, initial=y0, times=[0.0, 10.0], solver="meanfield",
                         origin="gap", gap_threshold=0.6, schedule=sched))
    plain_fast = run_scene(Scene(L=64, initial=y0, times=[0.0, 10.0], solver="meanfield",
                                 origin="gap", gap_threshold=0.6))
    t0 = float(ds["t_origin"].values[0])
    assert t0 > 5.0 and t0 > float(plain_fast["t_origin"].values[0])  # slower after t = 5
    np.testing.assert_allclose(ds["density"].values[0, 0], 0.6, rtol=1e-12)


# --------------------------------------------------------------------- bitwise no-op
@pytest.mark.parametrize("solver, origin", [("map", "start"), ("map", "gap"),
                                            ("ode", "start"), ("ode", "gap"),
                                            ("meanfield", "start")])
def test_a_schedule_that_changes_nothing_is_bitwise_the_plain_run(solver, origin):
    kw = dict(L=48, seeds=2, gamma=0.9, D=0.8, solver=solver, origin=origin,
              gap_threshold=0.8 if solver == "map" else 0.5, t_max=400, n_times=12,
              initial="uniform" if origin == "start" or solver == "map"
              else np.full(48, 0.3))
    plain = run_scene(Scene(**kw))
    noop = run_scene(Scene(schedule=[{"t": 0.0, "gamma": 0.9}, {"t": 17.0, "D": 0.8},
                                     {"t": 100.0, "gamma": 0.9, "D": 0.8}], **kw))
    d_plain, d_noop = digest_dataset(plain), digest_dataset(noop)
    assert {k: d_noop[k] for k in d_plain} == d_plain
    assert set(d_noop) - set(d_plain) == {"gamma_in_force", "D_in_force", "schedule_t",
                                          "schedule_gamma", "schedule_D", "schedule_time"}


# --------------------------------------------------------------------- values in force
@pytest.mark.parametrize("solver", ["map", "ode", "meanfield"])
def test_values_in_force_just_before_at_and_after_a_breakpoint(solver):
    sched = [{"t": 50.0, "gamma": 0.6}, {"t": 80.0, "D": 0.5}]
    s = Scene(L=32, times=[0, 49, 50, 51, 79, 80, 81], gamma=1.2, D=0.9, solver=solver,
              schedule=sched)
    ds = run_scene(s)
    np.testing.assert_array_equal(ds["gamma_in_force"].values,
                                  [1.2, 1.2, 0.6, 0.6, 0.6, 0.6, 0.6])
    np.testing.assert_array_equal(ds["D_in_force"].values,
                                  [0.9, 0.9, 0.9, 0.9, 0.9, 0.5, 0.5])
    assert ds["gamma_in_force"].dims == ("time",)
    np.testing.assert_array_equal(ds["schedule_t"].values, [50.0, 80.0])
    np.testing.assert_array_equal(ds["schedule_gamma"].values, [0.6, 0.6])
    np.testing.assert_array_equal(ds["schedule_D"].values, [0.9, 0.5])
    np.testing.assert_array_equal(ds["schedule_time"].values, [50.0, 80.0])


def test_map_step_uses_the_values_in_force_at_its_start():
    """The step from 49 to 50 is the old gamma; the step from 50 to 51 the new one."""
    y0 = _start(32, 0)
    ds = run_scene(Scene(L=32, initial=y0, times=[0, 50, 51], gamma=1.2,
                         schedule=[{"t": 50.0, "gamma": 0.6}], profiles=True))
    r50 = numpy_map_vec(y0, 50, 1.2, 1.0)
    np.testing.assert_allclose(ds["rho"].values[0, 1], r50, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ds["rho"].values[0, 2], numpy_map_vec(r50, 1, 0.6, 1.0),
                               rtol=0, atol=1e-12)


# --------------------------------------------------------------------- the scene
def test_toml_round_trip_and_to_dict(tmp_path):
    text = """gamma = 1.0
t_max = 30000.0

[[schedule]]
t = 5000.0
gamma = 0.5

[[schedule]]
t = 20000
gamma = 1.5
D = 0.8
"""
    s = Scene.from_toml(text)
    assert s.schedule == [{"t": 5000.0, "gamma": 0.5}, {"t": 20000.0, "gamma": 1.5, "D": 0.8}]
    assert s.to_dict()["schedule"] == s.schedule and s.to_dict()["schedule"] is not s.schedule
    assert "[[schedule]]" in s.to_toml()
    assert Scene.from_toml(s.to_toml()) == s
    p = tmp_path / "s.toml"
    s.to_toml(p)
    assert Scene.from_toml(p) == s
    py = Scene(gamma=1.0, t_max=3e4, schedule=[{"t": 5000.0, "gamma": 0.5},
                                                {"t": 20000.0, "gamma": 1.5, "D": 0.8}])
    assert py == s
    assert Scene(schedule=[]).schedule is None
    assert Scene(schedule=[]) == Scene()
    assert s.replace(L=64).schedule == s.schedule


def test_the_dataset_records_the_schedule_exactly():
    s = Scene(L=32, t_max=100, n_times=5, schedule=[{"t": 10.0, "gamma": 1.0 / 3.0},
                                                    {"t": 55.0, "D": 0.1 + 0.2}])
    ds = run_scene(s)
    back = Scene.from_toml(ds.attrs["scene_toml"])
    assert back == s and back.schedule[0]["gamma"] == 1.0 / 3.0
    assert "schedule" in ds.attrs


BAD = [
    (dict(schedule=5), r"schedule = 5 is not a list of entries \{t, gamma and/or D\}"),
    (dict(schedule={"t": 1, "gamma": 1}), r"schedule = .* is not a list of entries"),
    (dict(schedule=[3]), r"schedule\[0\] = 3 is not a table"),
    (dict(schedule=[{"gamma": 1.0}]), r"schedule\[0\] = .* has no t"),
    (dict(schedule=[{"t": 5}]), r"schedule\[0\] \(t = 5.0\) sets neither gamma nor D"),
    (dict(schedule=[{"t": 1, "gamma": 1, "d": 2}]),
     r"schedule\[0\]: unknown key\(s\) 'd'; allowed keys are t, gamma, D"),
    (dict(schedule=[{"t": -1.0, "gamma": 1}]),
     r"schedule\[0\].t = -1.0 is out of range: allowed \[0.0, 1e\+15\]"),
    (dict(schedule=[{"t": math.nan, "gamma": 1}]), r"schedule\[0\].t = nan is not finite"),
    (dict(schedule=[{"t": "5", "gamma": 1}]), r"schedule\[0\].t = '5' is not a real number"),
    (dict(schedule=[{"t": True, "gamma": 1}]), r"schedule\[0\].t = True is not a real"),
    (dict(schedule=[{"t": 2.5, "gamma": 1}]),
     r"schedule\[0\].t = 2.5: the map counts whole steps, so breakpoints must be integers"),
    (dict(schedule=[{"t": 5, "gamma": 1}, {"t": 5, "D": 0.5}]),
     r"schedule\[1\].t = 5.0 is not after schedule\[0\].t = 5.0: allowed t > 5.0"),
    (dict(schedule=[{"t": 5, "gamma": 0.0}]),
     r"schedule\[0\].gamma = 0.0 is out of range: allowed > 0"),
    (dict(schedule=[{"t": 5, "gamma": 1e-300}]),
     r"schedule\[0\].gamma = 1e-300 is out of range: allowed > 0 and within \[1e-100"),
    (dict(schedule=[{"t": 5, "D": -1.0}]), r"schedule\[0\].D = -1.0 is out of range"),
    (dict(schedule=[{"t": 5, "gamma": 3.0}]),
     r"schedule\[0\]: D = 1.0 in force from t = 5.0 with gamma = 3.0 is above the stability "
     r"bound of the map .* allowed 0 < D <= 0.906094"),
    (dict(schedule=[{"t": 5, "gamma": 0.5}, {"t": 9, "D": 1.2}]),
     r"schedule\[1\]: D = 1.2 in force from t = 9.0 with gamma = 0.5 is above"),
    (dict(solver="asymptotic", schedule=[{"t": 5, "gamma": 1.5}]),
     r"schedule with solver = 'asymptotic': .* no meaning under a schedule; use solver = "
     r"'meanfield'"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD, ids=[str(b[1])[:40] for b in BAD])
def test_bad_schedules_one_line_naming_entry_key_value_range(kwargs, match):
    with pytest.raises(SceneError, match=match) as info:
        Scene(**kwargs)
    assert "\n" not in str(info.value)


def test_bad_schedule_in_a_toml_file_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[[schedule]]\nt = 5\ngama = 0.5\n")
    with pytest.raises(SceneError, match=r"bad.toml: schedule\[0\]: unknown key\(s\) 'gama'"):
        Scene.from_toml(p)


def test_what_other_solvers_accept():
    # the ode and the mean field take any real breakpoint and are not held to the bound
    Scene(solver="ode", schedule=[{"t": 2.5, "gamma": 3.0}])
    Scene(solver="meanfield", schedule=[{"t": 2.5, "gamma": 3.0}])
    Scene(schedule=[{"t": 5, "gamma": 3.0}], check=False)
    with pytest.raises(SceneError, match="not sweepable|cannot be swept|not one of"):
        Scene(sweep={"schedule": [1, 2]})


def test_asymptotic_solver_refuses_a_schedule_given_directly():
    s = Scene(L=32, solver="meanfield", schedule=[{"t": 5.0, "gamma": 1.5}])
    problem = Problem.from_scene(s, _start(32, 0)[None], [0.0, 10.0])
    with pytest.raises(SceneError, match="'asymptotic' with a schedule"):
        get_solver("asymptotic").solve(problem)


def test_check_false_run_past_the_bound_names_the_values_in_force():
    s = Scene(L=64, times=[0, 400], gamma=1.0, D=1.0, check=False,
              schedule=[{"t": 10.0, "gamma": 6.0, "D": 3.0}])
    with pytest.raises(UnstableRunError, match=r"gamma = 6.0, D = 3.0 \(in force by the "
                                               r"schedule\)") as info:
        run_scene(s)
    assert info.value.step > 10


# --------------------------------------------------------------------- auto and sweeps
def test_auto_picks_a_solver_that_supports_the_schedule():
    from granlog.solvers.auto import pick_solver

    for target in np.logspace(-12, -1.01, 30):
        try:
            entry = pick_solver(float(target))
        except SceneError:
            continue
        assert entry["solver"] != "asymptotic"
    for target in (1e-3, 0.09):
        ds = run_scene(Scene(L=32, t_max=100.0, n_times=5, solver="auto",
                             target_error=target, schedule=[{"t": 10.0, "gamma": 0.5}]))
        assert ds.attrs["solver_picked"] in ("ode", "meanfield")
        assert ds["gamma_in_force"].values[-1] == 0.5


def test_sweep_members_carry_the_schedule_and_its_bound():
    s = Scene(L=32, seeds=2, t_max=200, n_times=6, sweep={"gamma": [0.5, 1.0, 4.0]},
              schedule=[{"t": 50.0, "D": 0.9}, {"t": 100.0, "gamma": 1.0}], D=0.5)
    reasons = [m.reason for m in s.members]
    assert reasons[0] == "" and reasons[1] == ""
    assert "schedule[0]: D = 0.9 in force from t = 50.0 with gamma = 4.0" in reasons[2]
    ds = granlog.run(s)
    assert ds["gamma_in_force"].dims == ("gamma", "time")
    t = ds["time"].values
    np.testing.assert_array_equal(ds["gamma_in_force"].sel(gamma=0.5).values,
                                  np.where(t >= 100.0, 1.0, 0.5))
    np.testing.assert_array_equal(ds["D_in_force"].sel(gamma=0.5).values,
                                  np.where(t >= 50.0, 0.9, 0.5))
    assert list(ds["status"].values) == ["ok", "ok", "failed"]


def test_ode_gap_origin_records_the_breakpoints_on_each_seeds_axis():
    sched = [{"t": 40.0, "gamma": 0.6}, {"t": 300.0, "gamma": 1.8, "D": 0.7}]
    s = Scene(L=32, seeds=2, times=[0.0, 10.0, 100.0, 400.0], solver="ode", origin="gap",
              gap_threshold=0.8, schedule=sched)
    ds = run_scene(s)
    t0 = ds["t_origin"].values
    np.testing.assert_allclose(ds["schedule_time"].values, np.array([[40.0, 300.0]]) - t0[:, None])
    for i in range(2):
        for k, t in enumerate(ds["time"].values):
            g, d = _in_force(t0[i] + t, 1.0, 1.0, sched)
            assert ds["gamma_in_force"].values[i, k] == g
            assert ds["D_in_force"].values[i, k] == d
