"""Tests of solver = "asymptotic": Eq. (30) and its Knight parameters (Eq. (1))."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import solve

from granlog import Scene, SceneError
from granlog.solvers.asymptotic import (
    asymptotic_constants,
    asymptotic_density,
    knight_parameters,
)
from granlog.solvers.meanfield import meanfield_density, meanfield_time

LAWS = ["exponential", "fermi"]


def test_constants_follow_eqs_24_and_28():
    c, d = asymptotic_constants(0.8, 500.0, 0.7, 1.5)
    assert c == pytest.approx(0.7 * math.exp(1 / 1.5) / 500.0, rel=1e-15)
    assert d == pytest.approx(1.5 * 0.2**2 * math.exp(1 / (1.5 * 0.2)), rel=1e-14)
    cf, df = asymptotic_constants(0.8, 500.0, 0.7, 1.5, "fermi", k=2.0)
    assert cf == pytest.approx(2 * c * math.exp(1 / 1.5), rel=1e-15)
    assert df == d


@pytest.mark.parametrize("law", LAWS)
def test_knight_mapping_reproduces_eq30(law):
    p = knight_parameters(0.85, 512.0, 1.0, 0.9, law)
    assert p["rho_inf"] == 1.0
    assert p["G"] == pytest.approx(1 / math.log(p["d"]))
    assert p["delta_rho_inf"] == pytest.approx(1 / (0.9 * math.log(p["d"])))
    assert p["tau"] == pytest.approx(p["d"] / p["c"])
    t = np.logspace(0, 12, 13)
    knight = p["rho_inf"] - p["delta_rho_inf"] / (1 + p["G"] * np.log(1 + t / p["tau"]))
    np.testing.assert_allclose(asymptotic_density(t, 0.85, 512.0, 1.0, 0.9, law), knight,
                               rtol=1e-14)
    # Eq. (30) is epsilon = 1 / (gamma ln(c t + d)), the truncated Eq. (29)
    eps = 1 / (0.9 * np.log(p["c"] * t + p["d"]))
    np.testing.assert_allclose(1 - knight, eps, rtol=1e-12)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("gamma", [0.5, 1.0, 1.5])
def test_approaches_meanfield_as_t_grows(law, gamma):
    """epsilon_asym / epsilon_mf - 1 = -(ln gamma + 2 ln epsilon) / ln(c t + d) + o(eps)."""
    a0, B, D = 0.8, 512.0, 1.0
    t = np.logspace(3, 15, 13)
    eps_mf = 1 - meanfield_density(t, a0, B, D, gamma, law)
    eps_as = 1 - asymptotic_density(t, a0, B, D, gamma, law)
    rel = eps_as / eps_mf - 1
    assert np.all(np.diff(rel) < 0)  # converges monotonically ...
    assert rel[-1] < 0.3  # ... but slowly (ln ln t / ln t)
    c, d = asymptotic_constants(a0, B, D, gamma, law)
    pred = -(math.log(gamma) + 2 * np.log(eps_mf)) / np.log(c * t + d)
    resid = np.abs(rel - pred) / eps_mf
    late = t >= 1e9
    assert np.all(resid[late] < 0.4)
    assert np.all(np.diff(resid[late]) < 0)


def test_d_below_one_rejected():
    # gamma = 3, a0 = 0.8: d = 3 * 0.04 * e^(5/3) = 0.63 < 1
    with pytest.raises(SceneError, match="d > 1"):
        knight_parameters(0.8, 512.0, 1.0, 3.0)
    with pytest.raises(SceneError, match="a0"):
        asymptotic_constants(1.0, 512.0, 1.0, 1.0)


def test_solver_result_and_validity():
    L = 64
    rho0 = np.random.default_rng(0).uniform(0, 1, (1, L))
    sc = Scene(L=L, solver="asymptotic")
    times = np.array([0.0, 1.0, 1e4, 1e10])
    res = solve("asymptotic", sc, rho0, times)
    B = rho0.sum()
    a0 = B / L
    expected = asymptotic_density(times, a0, B, 1.0, 1.0)
    vf = res.attrs["valid_from"]
    assert vf > 1.0  # from a0 ~ 0.5, Eq. (30) is negative at first
    ok = times > vf
    np.testing.assert_allclose(res.density[0, ok], expected[ok])
    assert np.all(np.isnan(res.density[0, ~ok])) and np.all(expected[~ok] <= 0)
    assert np.all(res.interface[0, ~ok] == 0)
    np.testing.assert_allclose(res.H[0, ok], B**2 / (2 * expected[ok]))
    np.testing.assert_array_equal(res.interface[0, ok], np.ceil(B / expected[ok]))
    assert res.attrs["knight_G"] == pytest.approx(knight_parameters(a0, B, 1.0, 1.0)["G"])
    assert res.rho_last is None


def test_gap_origin_uses_threshold_as_start():
    L = 64
    rho0 = np.random.default_rng(1).uniform(0, 1, (1, L))
    sc = Scene(L=L, solver="asymptotic", origin="gap", gap_threshold=0.85)
    times = np.array([0.0, 1e6])
    res = solve("asymptotic", sc, rho0, times)
    B = rho0.sum()
    np.testing.assert_allclose(res.density[0], asymptotic_density(times, 0.85, B, 1.0, 1.0))
    assert res.t_origin[0] == pytest.approx(meanfield_time(0.85, B / L, B, 1.0, 1.0))


def test_solver_reports_undefined_eq30():
    rho0 = np.full((1, 16), 0.5)
    sc = Scene(L=16, solver="asymptotic", gamma=3.0, origin="gap", D=0.5)
    with pytest.raises(SceneError, match="d > 1"):
        solve("asymptotic", sc, rho0, np.array([0.0, 1.0]))
