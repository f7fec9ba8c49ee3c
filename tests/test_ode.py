"""Tests of solver = "ode": Eq. (9) by RODAS4 with the analytic tridiagonal Jacobian."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import solve
from scipy.integrate import solve_ivp

from granlog import Scene, SceneError, SolverFailure
from granlog.kernels import ode as K
from granlog.mobility import flux
from granlog.observables import center_of_mass, gap, interface, mean_density
from granlog.solvers import ode as ode_mod

LAWS = ["exponential", "fermi"]


def _profiles(L, seeds, low=0.0, high=1.0):
    return np.array([np.random.default_rng(s).uniform(low, high, L) for s in seeds])


def _scipy_reference(y0, times, D, gamma, law, rtol=1e-11, atol=1e-14):
    """Plain, independent reference: numpy flux of granlog.mobility, ODEPACK's LSODA
    (scipy) with its own finite-difference banded Jacobian."""

    def f(t, y):
        F = flux(y, gamma, law)
        return D * (F[1:] - F[:-1])

    r = solve_ivp(f, (0.0, times[-1]), y0, method="LSODA", t_eval=times, rtol=rtol,
                  atol=atol, lband=1, uband=1)
    assert r.success, r.message
    return r.y.T


# --------------------------------------------------------------------- kernels
@pytest.mark.parametrize("law", LAWS)
def test_rhs_matches_numpy_flux(law):
    rng = np.random.default_rng(1)
    y = rng.uniform(0, 1, 40)
    y[[3, 17]] = 0.0  # guard: empty site
    y[9] = 1.0  # guard: full site below site 10
    y[25] = -1e-12  # guard: tiny negative
    F = np.zeros(41)
    f = np.zeros(40)
    K.rhs(y, 0.7, 1 / 1.3, K.LAW_CODES[law], F, f)
    Fn = flux(y, 1.3, law)
    np.testing.assert_allclose(F, Fn, rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(f, 0.7 * (Fn[1:] - Fn[:-1]), rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("gamma", [0.5, 1.0, 3.0])
def test_jacobian_matches_finite_differences(law, gamma):
    L = 30
    rng = np.random.default_rng(2)
    y = rng.uniform(0.05, 0.95, L)
    D = 1.3
    jac = np.zeros((4, L))
    F, P, Q = np.zeros(L + 1), np.zeros(L + 1), np.zeros(L + 1)
    K.rhs_jac(y, D, 1 / gamma, K.LAW_CODES[law], F, P, Q, jac[3], jac[0], jac[1, : L - 1],
              jac[2, : L - 1])
    J = np.diag(jac[0]) + np.diag(jac[1, : L - 1], -1) + np.diag(jac[2, : L - 1], 1)
    Jn = np.zeros((L, L))
    e = 1e-6
    for j in range(L):
        yp, ym = y.copy(), y.copy()
        yp[j] += e
        ym[j] -= e
        fp, fm = flux(yp, gamma, law), flux(ym, gamma, law)
        Jn[:, j] = D * ((fp[1:] - fp[:-1]) - (fm[1:] - fm[:-1])) / (2 * e)
    np.testing.assert_allclose(J, Jn, atol=1e-8)
    # the fluxes telescope: every column sums to zero (mass conservation)
    np.testing.assert_allclose(J.sum(axis=0), 0.0, atol=1e-14)
    np.testing.assert_allclose(jac[3], D * (F[1:] - F[:-1]), rtol=0, atol=0)


@pytest.mark.parametrize("dominance", [10.0, 0.0])
def test_tridiagonal_lu_matches_dense_solve(dominance):
    n = 57
    rng = np.random.default_rng(3)
    dl = rng.standard_normal(n - 1)
    d = rng.standard_normal(n) + dominance
    du = rng.standard_normal(n - 1)
    A = np.diag(d) + np.diag(dl, -1) + np.diag(du, 1)
    b = rng.standard_normal(n)
    fac = [dl.copy(), d.copy(), du.copy(), np.zeros(n - 2), np.zeros(n, np.int64)]
    info, npiv = K.gt_factor(*fac)
    assert info == 0
    if dominance == 0.0:
        assert npiv > 0  # the pivoting branch is exercised
    else:
        assert npiv == 0
    x = b.copy()
    K.gt_solve(fac[0], fac[1], fac[2], fac[3], fac[4], npiv, x)
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)


def test_tridiagonal_lu_reports_singular():
    d = np.array([1.0, 0.0, 1.0])
    dl = np.array([0.0, 0.0])
    du = np.array([0.0, 0.0])
    info, _ = K.gt_factor(dl, d, du, np.zeros(1), np.zeros(3, np.int64))
    assert info == 2


# --------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("law, D", [("exponential", 1.0), ("fermi", 1.7)])
def test_ode_matches_independent_scipy_reference_early_times(law, D):
    L, gamma = 40, 0.8
    y0 = _profiles(L, [5])
    times = np.array([0.0, 0.5, 3.0, 20.0, 150.0, 600.0])
    sc = Scene(L=L, gamma=gamma, D=D, mobility=law, solver="ode", rtol=1e-9, atol=1e-13)
    res = solve("ode", sc, y0, times)
    ref = _scipy_reference(y0[0], times, D, gamma, law)
    B = y0[0].sum()
    dens_ref = mean_density(B, center_of_mass(ref))
    np.testing.assert_allclose(res.density[0], dens_ref, rtol=0, atol=5e-9)
    np.testing.assert_allclose(res.rho_last[0], ref[-1], rtol=0, atol=5e-7)
    assert np.array_equal(res.interface[0], interface(ref, sc.interface_threshold))


@pytest.mark.parametrize("law", LAWS)
def test_error_decreases_with_rtol(law):
    L = 48
    y0 = _profiles(L, [7])
    times = np.array([0.0, 10.0, 1e3, 1e5])
    base = Scene(L=L, mobility=law, solver="ode")
    ref = solve("ode", base.replace(rtol=1e-12, atol=1e-15), y0, times).density
    errs = []
    for rtol in (1e-4, 1e-6, 1e-8):
        d = solve("ode", base.replace(rtol=rtol, atol=rtol * 1e-4), y0, times).density
        errs.append(np.abs(d - ref).max())
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-9


def test_map_converges_to_ode_at_first_order_in_D():
    """The map Eq. (10) is forward Euler with dt = D (in units of D t) of Eq. (9)."""
    pytest.importorskip("granlog.solvers.map")
    y0 = _profiles(32, [3])
    diffs = []
    for D in (0.25, 0.125):
        times = np.array([0.0, 50 / D, 200 / D])
        sc = Scene(L=32, D=D, solver="map", seeds=[3])
        dm = solve("map", sc, y0, times).density
        do = solve("ode", sc.replace(solver="ode", rtol=1e-10, atol=1e-14), y0, times).density
        diffs.append(np.abs(dm - do)[0, 1:])
    ratio = diffs[0] / diffs[1]
    assert np.all((ratio > 1.8) & (ratio < 2.4)), ratio


def test_ode_close_to_map_at_late_times():
    """Map (dt = 1) and Eq. (9) part in the transient and meet again as ~1/t."""
    pytest.importorskip("granlog.solvers.map")
    y0 = _profiles(64, [0])
    times = np.array([0.0, 1e3, 1e5, 1e6])
    sc = Scene(L=64, solver="map", seeds=[0])
    dm = solve("map", sc, y0, times).density[0]
    do = solve("ode", sc.replace(solver="ode", rtol=1e-9, atol=1e-13), y0, times).density[0]
    diff = np.abs(dm - do)
    assert diff[1] > 1e-4  # the transient differs (Euler with dt = 1 is not exact)
    assert diff[2] < 1e-4
    assert diff[3] < 1e-5
    assert diff[3] < diff[2] / 5


# --------------------------------------------------------------------- invariants
@pytest.mark.parametrize("law", LAWS)
def test_mass_conserved_and_H_nonincreasing(law):
    L = 96
    y0 = _profiles(L, [0, 1])
    sc = Scene(L=L, mobility=law, solver="ode", seeds=2, rtol=1e-6, atol=1e-10, t_max=1e9,
               n_times=40)
    times = sc.output_times()
    res = solve("ode", sc, y0, times)
    np.testing.assert_allclose(res.rho_last.sum(axis=1), y0.sum(axis=1), rtol=1e-12)
    assert res.attrs["max_mass_drift"] < 1e-12
    # dH/dt = -D sum F <= 0
    dH = np.diff(res.H, axis=1)
    assert np.all(dH <= 1e-9 * res.H[:, 1:])
    assert np.all(np.diff(res.density, axis=1) >= -1e-12)
    assert res.rho_last.min() >= 0.0 and res.rho_last.max() <= 1.0
    # observables follow the numpy reductions of the final state
    np.testing.assert_allclose(res.H[:, -1], center_of_mass(res.rho_last), rtol=1e-14)
    b = interface(res.rho_last, sc.interface_threshold)
    assert np.array_equal(res.interface[:, -1], b)
    np.testing.assert_allclose(res.gap[:, -1], gap(res.rho_last, b))
    assert res.density.shape == (2, times.size) and res.interface.dtype == np.int64
    assert np.array_equal(res.t_last, [times[-1]] * 2)
    assert res.attrs["steps"] > 0 and "RODAS4" in res.attrs["method"]


def test_profiles_are_stored_when_asked():
    y0 = _profiles(20, [0])
    sc = Scene(L=20, solver="ode", profiles=True, rtol=1e-6, atol=1e-10)
    times = np.array([0.0, 1.0, 10.0])
    res = solve("ode", sc, y0, times)
    assert res.rho.shape == (1, 3, 20)
    np.testing.assert_array_equal(res.rho[0, 0], y0[0])
    np.testing.assert_array_equal(res.rho[0, -1], res.rho_last[0])


def test_progress_counts_model_time():
    y0 = _profiles(16, [0, 1])
    sc = Scene(L=16, solver="ode", seeds=2, rtol=1e-5, atol=1e-9)
    got = []
    times = np.array([0.0, 2.0, 10.0])
    solve("ode", sc, y0, times, progress=got.append)
    assert sum(got) == pytest.approx(10.0)


def test_t_start_shifts_the_clock():
    y0 = _profiles(16, [0])
    sc = Scene(L=16, solver="ode", rtol=1e-8, atol=1e-12)
    a = solve("ode", sc, y0, np.array([0.0, 5.0]))
    b = solve("ode", sc, y0, np.array([0.0, 5.0]), t_start=np.array([100.0]))
    np.testing.assert_allclose(a.density, b.density, atol=1e-12)
    assert b.t_last[0] == 105.0


# --------------------------------------------------------------------- gap origin
def test_gap_origin_is_the_first_upcrossing():
    L = 32
    y0 = _profiles(L, [4])
    sc = Scene(L=L, solver="ode", origin="gap", rtol=1e-9, atol=1e-13)
    res = solve("ode", sc, y0, np.array([0.0, 1.0]))
    t0 = res.t_origin[0]
    assert t0 > 0 and res.attrs["t_origin_method"].startswith("bisection")
    assert res.gap[0, 0] >= sc.gap_threshold
    # independently: scan the gap on a fine grid from the start
    grid = np.concatenate([np.arange(0.0, t0, 0.25), [t0 * (1 - 1e-7), t0 * (1 + 1e-9)]])
    scan = solve("ode", sc.replace(origin="start"), y0, grid)
    g = scan.gap[0]
    up = np.flatnonzero((g[:-1] < sc.gap_threshold) & (g[1:] >= sc.gap_threshold))
    assert up.size >= 1
    assert up[0] == grid.size - 2  # the first upcrossing on the grid is the located one


def test_gap_origin_not_reached_raises():
    y0 = _profiles(16, [0])
    sc = Scene(L=16, solver="ode", origin="gap", origin_max=2.0, rtol=1e-6, atol=1e-10)
    with pytest.raises(SolverFailure, match="origin_max") as info:
        solve("ode", sc, y0, np.array([0.0, 1.0]))
    assert info.value.time == pytest.approx(2.0)


# --------------------------------------------------------------------- bad input, failure
def test_unresolvable_times_rejected():
    y0 = _profiles(8, [0])
    sc = Scene(L=8, solver="ode")
    with pytest.raises(SceneError, match="float64"):
        solve("ode", sc, y0, np.array([0.0, 1e15, 1e15 + 0.125]))


@pytest.mark.parametrize(
    "rho0, match",
    [(np.full((1, 7), 0.5), "shape"), (np.full((1, 8), 1.5), r"\[0, 1\]")],
)
def test_bad_initial_profiles_rejected(rho0, match):
    with pytest.raises(SceneError, match=match):
        solve("ode", Scene(L=8, solver="ode"), rho0, np.array([0.0, 1.0]))


@pytest.mark.parametrize("field, value", [("rtol", 0.0), ("rtol", 0.2), ("atol", -1.0)])
def test_scene_rejects_bad_tolerances(field, value):
    with pytest.raises(SceneError, match=field):
        Scene(solver="ode", **{field: value})


def test_step_budget_exhausted_raises_with_time(monkeypatch):
    monkeypatch.setattr(ode_mod, "MAX_STEPS", 25)
    y0 = _profiles(16, [0])
    sc = Scene(L=16, solver="ode", rtol=1e-10, atol=1e-14)
    with pytest.raises(SolverFailure, match="too many steps") as info:
        solve("ode", sc, y0, np.array([0.0, 1e6]))
    assert 0 < info.value.time < 1e6


# --------------------------------------------------------------------- long runs
@pytest.mark.slow
@pytest.mark.parametrize("L", [1024, 8192])
@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("gamma", [0.5, 1.0, 3.0])
def test_reaches_1e12(L, law, gamma):
    y0 = _profiles(L, [0])
    sc = Scene(L=L, gamma=gamma, mobility=law, solver="ode", t_max=1e12, n_times=25,
               rtol=1e-4, atol=1e-8)
    res = solve("ode", sc, y0, sc.output_times())
    assert res.t_last[0] == 1e12
    assert res.attrs["max_mass_drift"] < 1e-10
    assert 0.0 <= res.rho_last.min() and res.rho_last.max() <= 1.0
    assert np.all(np.diff(res.density[0]) >= -1e-12)
    assert 0.9 < res.density[0, -1] < 1.0
    # no step-size collapse (a drained site near the end can shorten the step for a while)
    assert res.attrs["h_over_t_last"] > 1e-5
    assert res.attrs["singular"] == 0 and res.attrs["nonfinite"] == 0


# --------------------------------------------------------------------- end to end
@pytest.mark.parametrize("solver", ["ode", "meanfield", "asymptotic", "auto"])
def test_run_builds_the_dataset(solver):
    import granlog

    sc = Scene(L=32, solver=solver, seeds=2, t_max=1e5, n_times=6, origin="gap",
               target_error=1e-6)
    ds = granlog.run(sc, progress=False)
    assert ds.sizes["seed"] == 2 and ds.sizes["time"] == 7
    assert {"density", "H", "interface", "gap", "mass", "t_origin"} <= set(ds.data_vars)
    assert np.all(np.isfinite(ds["density"].values))
    assert np.all(np.diff(ds["density"].values, axis=1) >= -1e-12)
    if solver == "auto":
        assert ds.attrs["solver_picked"] == "ode"
    assert ("rho_last" in ds) == (solver in ("ode", "auto"))
