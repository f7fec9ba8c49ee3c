"""solver = "hybrid": the map Eq. (10) until t_switch, then Eq. (9) from the map's state.

References: the map itself (bitwise before the switch), a plain-numpy twin of the map
(conftest) followed by scipy's LSODA on a numpy flux written here (after the switch),
the conserved mass, and the map run alone for ``auto``'s measured error.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import numpy_map_vec
from scipy.integrate import solve_ivp

import granlog
from granlog import Scene, SceneError
from granlog.solvers import get_solver
from granlog.solvers.base import Problem

LAWS = ["exponential", "fermi"]
OUT = ("density", "H", "interface", "gap")


def _flux(rho, gamma, law):
    """F(1..L+1) of Eq. (4)-(5), vectorised (rho(0) = 1 below the floor, F(L+1) = 0)."""
    below = np.concatenate(([1.0], rho[:-1]))
    s = 1.0 - below
    ok = (rho > 0) & (s > 0)
    with np.errstate(all="ignore"):
        a = np.where(ok, rho / np.where(ok, s, 1.0), 0.0)
        m = np.exp(-a / gamma) if law == "exponential" else 1.0 / (1.0 + np.exp((a - 1) / gamma))
    return np.concatenate((np.where(ok, rho * m, 0.0), [0.0]))


def _lsoda(y0, t0, times, pieces, law):
    """Eq. (9) from y0 at t0 to ``times`` (absolute) by LSODA; ``pieces``: [(t_from,
    gamma, D), ...] in force from t_from on (the first from -inf)."""
    out, y, t = [], np.array(y0, float), float(t0)
    bounds = [p[0] for p in pieces[1:]] + [np.inf]
    for (_, gamma, D), t_to in zip(pieces, bounds, strict=True):
        end = min(t_to, times[-1])
        if end <= t:
            continue
        want = [x for x in times if t < x <= end]

        def f(_t, r, gamma=gamma, D=D):
            F = _flux(r, gamma, law)
            return D * (F[1:] - F[:-1])

        sol = solve_ivp(f, (t, end), y, method="LSODA", t_eval=sorted({*want, end}),
                        rtol=1e-11, atol=1e-14, lband=1, uband=1)
        assert sol.success, sol.message
        got = dict(zip(sol.t, sol.y.T, strict=True))
        out.extend(got[x] for x in want)
        y, t = sol.y[:, -1], end
    return np.array(out)


def _density(rho, B):
    z = np.arange(1, rho.shape[-1] + 1)
    return B * B / (2.0 * (rho @ z))


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("origin", ["start", "gap"])
def test_before_the_switch_bitwise_the_map(law, origin):
    kw = dict(L=48, seeds=3, t_max=3000.0, n_times=25, mobility=law, origin=origin,
              profiles=True)
    m = granlog.run(Scene(**kw), progress=False)
    h = granlog.run(Scene(**kw, solver="hybrid", t_switch=400), progress=False)
    np.testing.assert_array_equal(h["time"].values, m["time"].values)
    before = m["time"].values <= 400
    assert before.sum() > 5 and (~before).sum() > 3
    for name in (*OUT, "rho"):
        np.testing.assert_array_equal(h[name].values[:, before], m[name].values[:, before],
                                      err_msg=name)
    if origin == "gap":
        np.testing.assert_array_equal(h["t_origin"].values, m["t_origin"].values)
    # a switch beyond the last output: the map itself, every variable
    full = granlog.run(Scene(**kw, solver="hybrid", t_switch=10_000), progress=False)
    for name in (*OUT, "rho", "rho_last", "t_last"):
        np.testing.assert_array_equal(full[name].values, m[name].values, err_msg=name)


@pytest.mark.parametrize("law", LAWS)
def test_after_the_switch_eq9_from_the_maps_state(law):
    """numpy twin of the map to t_switch, then scipy LSODA of Eq. (9) (independent)."""
    L, gamma, D, ts = 32, 1.2, 0.8, 300
    times = [0.0, 10.0, 100.0, 300.0, 450.0, 1000.0, 2500.0, 7000.0]
    rho0 = np.random.default_rng(5).uniform(0, 1, (1, L))
    s = Scene(L=L, gamma=gamma, D=D, mobility=law, initial=rho0[0], times=times,
              solver="hybrid", t_switch=ts, rtol=1e-10, atol=1e-14)
    h = granlog.run(s, progress=False)
    at_switch = numpy_map_vec(rho0[0], ts, gamma, D, law)
    ref = _lsoda(at_switch, ts, [t for t in times if t > ts], [(-np.inf, gamma, D)], law)
    B = rho0.sum()
    after = np.array(times) > ts
    np.testing.assert_allclose(h["density"].values[0, after], _density(ref, B), rtol=1e-8)
    np.testing.assert_allclose(h["rho_last"].values[0], ref[-1], atol=1e-8)
    # the mass is the map's: conserved through the switch to round-off
    assert abs(h["rho_last"].values.sum() - B) <= 1e-12 * B
    assert h.attrs["solver"] == "hybrid" and h.attrs["solver_t_switch"] == ts
    assert h.attrs["solver_site_updates"] == L * ts and h.attrs["solver_steps"] > 0


def test_schedule_across_the_switch():
    """Breakpoints before and after t_switch: the map's before, Eq. (9)'s after."""
    L, ts = 24, 200
    rho0 = np.random.default_rng(9).uniform(0, 1, L)
    sched = [{"t": 100, "gamma": 0.7}, {"t": 600, "gamma": 1.4, "D": 0.6}]
    times = [0.0, 50.0, 150.0, 200.0, 500.0, 800.0, 3000.0]
    s = Scene(L=L, initial=rho0, times=times, schedule=sched, solver="hybrid", t_switch=ts,
              rtol=1e-10, atol=1e-14)
    h = granlog.run(s, progress=False)
    m = granlog.run(s.replace(solver="map"), progress=False)
    before = np.array(times) <= ts
    for name in OUT:
        np.testing.assert_array_equal(h[name].values[:, before], m[name].values[:, before])
    state = numpy_map_vec(numpy_map_vec(rho0, 100, 1.0, 1.0), 100, 0.7, 1.0)
    ref = _lsoda(state, ts, [t for t in times if t > ts], [(-np.inf, 0.7, 1.0),
                                                           (600.0, 1.4, 0.6)], "exponential")
    np.testing.assert_allclose(h["density"].values[0, ~before], _density(ref, rho0.sum()),
                               rtol=1e-8)
    np.testing.assert_array_equal(h["gamma_in_force"].values, m["gamma_in_force"].values)


def test_start_from_continues_the_map_then_switches(tmp_path):
    kw = dict(L=40, seeds=2, n_times=20)
    times = [0, 300, 1000, 1200, 1500, 2000, 2100, 3000, 5000]
    granlog.to_netcdf(granlog.run(Scene(**kw, t_max=1000.0), progress=False),
                      tmp_path / "a.nc")
    whole = granlog.run(Scene(**kw, times=times), progress=False)
    cont = granlog.run(Scene(**kw, times=times, solver="hybrid", t_switch=2000,
                             start_from=str(tmp_path / "a.nc")), progress=False)
    t = cont["time"].values
    on_map = t <= 2000
    assert on_map.sum() >= 2 and (~on_map).sum() >= 2
    ref = whole.sel(time=t[on_map])
    for name in OUT:
        np.testing.assert_array_equal(cont[name].values[:, on_map], ref[name].values,
                                      err_msg=name)
    assert np.max(np.abs(cont["density"].values[:, ~on_map]
                         - whole.sel(time=t[~on_map])["density"].values)) < 1e-5
    # an ode archive ends between steps: the map cannot continue it, the ode can
    granlog.to_netcdf(granlog.run(Scene(**kw, t_max=999.5, solver="ode"), progress=False),
                      tmp_path / "o.nc")
    with pytest.raises(SceneError, match=r"not a whole step; solver = 'hybrid' runs the map"):
        granlog.run(Scene(**kw, t_max=5000.0, solver="hybrid", t_switch=2000,
                          start_from=str(tmp_path / "o.nc")), progress=False)
    ode_only = granlog.run(Scene(**kw, t_max=5000.0, solver="hybrid", t_switch=0,
                                 start_from=str(tmp_path / "o.nc")), progress=False)
    plain = granlog.run(Scene(**kw, t_max=5000.0, solver="ode", times=ode_only["time"].values,
                              start_from=str(tmp_path / "o.nc")), progress=False)
    np.testing.assert_array_equal(ode_only["density"].values, plain["density"].values)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(t_switch=1.5), r"t_switch = 1.5: .* must be an integer"),
        (dict(t_switch=-1), r"t_switch = -1.* allowed \[0"),
        (dict(t_switch="x"), r"t_switch"),
        (dict(times=[0, 1.5, 20000]), r"times = .* must be integers \(solver = 'hybrid'"),
        (dict(t_max=99.5, t_switch=1000), r"t_max = 99.5: .* integer"),
        (dict(schedule=[{"t": 10.5, "gamma": 2.0}]), r"schedule\[0\].t = 10.5: .* integers"),
        (dict(D=2.0, gamma=3.0), r"above the stability bound of the map"),
    ],
)
def test_bad_input_refused_with_one_line(kw, message):
    with pytest.raises(SceneError, match=message) as info:
        Scene(L=16, solver="hybrid", **kw)
    assert "\n" not in str(info.value)


def test_fractional_times_after_the_switch_are_fine():
    s = Scene(L=16, solver="hybrid", t_switch=10, times=[0, 5, 12.5, 99.25], t_max=99.25)
    ds = granlog.run(s, progress=False)
    assert np.all(np.isfinite(ds["density"].values))
    p = Problem.from_scene(s, np.full((1, 16), 0.5), [0.0, 2.5]).with_options(t_switch=3.5)
    with pytest.raises(SceneError, match="t_switch = 3.5"):
        get_solver("hybrid").solve(p)


def test_auto_against_the_map_picks_the_hybrid_honestly():
    kw = dict(L=64, seeds=3, t_max=20000.0, n_times=20, origin="gap")
    s = Scene(**kw, solver="auto", target_reference="map", target_error=1e-5)
    ds = granlog.run(s, progress=False)
    assert ds.attrs["solver_picked"] == "hybrid"
    ts = ds.attrs["solver_picked_t_switch"]
    m = granlog.run(Scene(**kw), progress=False)
    # the recorded estimate is the measured distance to the map on the first two seeds
    d = np.abs(ds["density"].values - m["density"].values)
    assert ds.attrs["solver_error_estimate"] == pytest.approx(d[:2].max(), rel=0, abs=0)
    assert d[:2].max() <= 1e-5 and "map" in ds.attrs["solver_error_reference"]
    # and it is the hybrid at that t_switch, bit for bit
    h = granlog.run(Scene(**kw, solver="hybrid", t_switch=ts), progress=False)
    np.testing.assert_array_equal(ds["density"].values, h["density"].values)
    # an unreachable target for the hybrid ends at the map itself (error 0)
    exact = granlog.run(s.replace(target_error=1e-15, seeds=1), progress=False)
    assert exact.attrs["solver_picked"] == "map"
    np.testing.assert_array_equal(exact["density"].values, m["density"].values[:1])
