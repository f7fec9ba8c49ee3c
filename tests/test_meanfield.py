"""Tests of solver = "meanfield": Eq. (23), B da/dt = k D a^2 m(a / (1 - a))."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import solve
from scipy.integrate import quad, solve_ivp

from granlog import Scene, SceneError, SolverFailure
from granlog.mobility import mobility
from granlog.solvers.meanfield import (
    block_observables,
    initial_bulk_density,
    meanfield_density,
    meanfield_time,
    phi,
)

LAWS = ["exponential", "fermi"]


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("gamma", [0.5, 1.0, 3.0])
def test_phi_is_an_antiderivative(law, gamma):
    u = np.array([0.3, 1.0, 4.0, 20.0, 60.0])
    h = 1e-5 * u
    dphi = (phi(u + h, gamma, law) - phi(u - h, gamma, law)) / (2 * h)
    expected = 1.0 / (u**2 * mobility(u, gamma, law))
    np.testing.assert_allclose(dphi, expected, rtol=1e-6)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("gamma, k", [(0.5, 1.0), (1.0, 2.0), (3.0, 1.0)])
def test_closed_form_time_matches_quadrature(law, gamma, k):
    B, D, a0 = 300.0, 0.7, 0.45
    u0 = a0 / (1 - a0)
    for a in (0.6, 0.85, 0.95):
        u = a / (1 - a)
        q, _ = quad(lambda s: 1.0 / (s * s * float(mobility(s, gamma, law))), u0, u,
                    epsabs=0, epsrel=1e-13, limit=400)
        t = meanfield_time(a, a0, B, D, gamma, law, k)
        assert t == pytest.approx(B / (k * D) * q, rel=1e-11)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("gamma, k", [(0.5, 2.0), (1.0, 1.0), (3.0, 1.0)])
def test_density_matches_direct_integration_of_eq23(law, gamma, k):
    B, D, a0 = 512.0, 1.0, 0.5
    t = np.logspace(-1, 12, 27)
    a = meanfield_density(t, a0, B, D, gamma, law, k)

    def f(_, y):
        return [k * D * y[0] ** 2 * float(mobility(y[0] / (1 - y[0]), gamma, law)) / B]

    r = solve_ivp(f, (0, t[-1]), [a0], method="LSODA", t_eval=t, rtol=1e-12, atol=1e-14)
    assert r.success
    np.testing.assert_allclose(a, r.y[0], rtol=0, atol=2e-10)
    assert np.all(np.diff(a) > 0) and a[-1] < 1


def test_density_inverts_time():
    a = meanfield_density(np.array([0.0, 1e4, 1e9]), 0.55, 400.0, 1.0, 1.2, "fermi", 1.5)
    assert a[0] == 0.55
    back = meanfield_time(a[1:], 0.55, 400.0, 1.0, 1.2, "fermi", 1.5)
    np.testing.assert_allclose(back, [1e4, 1e9], rtol=1e-10)


def test_prefactor_speeds_up_time():
    # t scales as 1 / k
    a1 = meanfield_density(np.array([2e6]), 0.5, 512.0, 1.0, 1.0, k=1.0)
    a2 = meanfield_density(np.array([1e6]), 0.5, 512.0, 1.0, 1.0, k=2.0)
    assert a1 == pytest.approx(a2, abs=1e-13)


def test_packed_block_is_stationary():
    assert np.all(meanfield_density(np.array([0.0, 1e9]), 1.0, 10.0, 1.0, 1.0) == 1.0)


def test_initial_bulk_density_is_mass_over_interface():
    rho = np.zeros((2, 10))
    rho[0, :4] = [0.9, 0.8, 0.7, 0.6]
    rho[1, :6] = 0.5
    rho[1, 6] = 1e-9  # below the interface threshold
    a0, B, b0 = initial_bulk_density(rho, 1e-6)
    np.testing.assert_array_equal(b0, [4, 6])
    np.testing.assert_allclose(a0, [3.0 / 4, (3.0 + 1e-9) / 6])
    with pytest.raises(SceneError, match="empty"):
        initial_bulk_density(np.zeros((1, 5)), 1e-6)


def test_block_observables_mapping():
    d, H, b, g = block_observables(np.array([0.5, 0.8, 1.0]), np.array(40.0))
    np.testing.assert_allclose(d, [0.5, 0.8, 1.0])
    np.testing.assert_allclose(40.0**2 / (2 * H), d)  # density = B^2 / (2 H) = a
    np.testing.assert_array_equal(b, [80, 50, 40])  # ceil(B / a), exact blocks kept
    np.testing.assert_allclose(g, d)


def test_solver_result():
    L = 64
    rho0 = np.array([np.random.default_rng(s).uniform(0, 1, L) for s in (0, 1)])
    sc = Scene(L=L, solver="meanfield", seeds=2, gamma=1.3, mobility="fermi",
               meanfield_prefactor=2.0)
    times = np.array([0.0, 1.0, 1e3, 1e8])
    got = []
    res = solve("meanfield", sc, rho0, times, progress=got.append)
    B = rho0.sum(axis=1)
    a0 = B / L  # every uniform start occupies the top site
    for j in range(2):
        np.testing.assert_allclose(
            res.density[j], meanfield_density(times, a0[j], B[j], 1.0, 1.3, "fermi", 2.0)
        )
    np.testing.assert_allclose(res.density, B[:, None] ** 2 / (2 * res.H))
    np.testing.assert_array_equal(res.interface[:, 0], [L, L])
    np.testing.assert_allclose(res.gap, res.density)
    assert res.rho_last is None and res.t_origin is None
    np.testing.assert_array_equal(res.mass, B)
    assert sum(got) == pytest.approx(1e8)
    assert np.array_equal(res.t_last, [1e8, 1e8])


def test_gap_origin_starts_at_threshold():
    L = 64
    rho0 = np.random.default_rng(0).uniform(0, 1, (1, L))
    sc = Scene(L=L, solver="meanfield", origin="gap", gap_threshold=0.8)
    res = solve("meanfield", sc, rho0, np.array([0.0, 10.0]), t_start=np.array([5.0]))
    assert res.density[0, 0] == pytest.approx(0.8, abs=1e-14)
    B = rho0.sum()
    t_cross = meanfield_time(0.8, B / L, B, 1.0, 1.0)
    assert res.t_origin[0] == pytest.approx(5.0 + t_cross)
    assert res.t_last[0] == pytest.approx(5.0 + t_cross + 10.0)


def test_gap_origin_failures():
    rho0 = np.full((1, 8), 0.9)
    with pytest.raises(SolverFailure, match="already"):
        solve("meanfield", Scene(L=8, solver="meanfield", origin="gap"), rho0, np.array([0.0]))
    rho0 = np.full((1, 8), 0.2)
    sc = Scene(L=8, solver="meanfield", origin="gap", origin_max=10.0)
    with pytest.raises(SolverFailure, match="origin_max"):
        solve("meanfield", sc, rho0, np.array([0.0]))


def test_profiles_rejected():
    with pytest.raises(SceneError, match="profiles"):
        Scene(solver="meanfield", profiles=True)


@pytest.mark.parametrize("a0", [0.0, 1.2, math.nan])
def test_bad_a0_rejected(a0):
    with pytest.raises(SceneError, match="a0"):
        meanfield_density(np.array([1.0]), a0, 10.0, 1.0, 1.0)
