"""Mobility laws, the guarded flux and the stability bound."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import numpy_flux

from granlog import flux, mobility, stability_bound


@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_flux_matches_twin_and_walls(law):
    rho = np.random.default_rng(1).uniform(0, 1, 50)
    F = flux(rho, 1.4, law)
    np.testing.assert_allclose(F, numpy_flux(rho, 1.4, law), rtol=1e-15)
    assert F[0] == 0 and F[-1] == 0  # rho(0) = 1 and the top wall


def test_guards_give_zero_not_nan():
    rho = np.array([0.3, 1.0, 0.5, 0.0, 0.7, 1.0 + 1e-16, 0.2])
    with np.errstate(all="raise"):
        F = flux(rho, 0.7)
    assert np.all(np.isfinite(F))
    assert F[2] == 0.0  # below is full: 1 - rho(z-1) = 0
    assert F[3] == 0.0  # empty site
    assert F[6] == 0.0  # below slightly above 1 by rounding


def test_fermi_formula():
    a = np.array([0.0, 0.5, 1.0, 3.0, 300.0])
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        tiny = mobility(np.array([0.0, 5.0]), 1e-4, "fermi")  # |x| >> 709: no overflow
    np.testing.assert_array_equal(tiny, [1.0, 0.0])
    np.testing.assert_allclose(mobility(a, 0.5, "fermi"), 1 / (1 + np.exp((a - 1) / 0.5)),
                               rtol=1e-15)


@pytest.mark.parametrize("gamma", [0.2, 1.0, math.e, 3.0, 10.0])
def test_exponential_bound_is_min_1_e_over_gamma(gamma):
    assert stability_bound(gamma) == pytest.approx(min(1.0, math.e / gamma), rel=1e-15)


@pytest.mark.parametrize("gamma", [0.5, 3.0, 10.0])
def test_fermi_bound_is_sup_of_k_m(gamma):
    k = np.linspace(0, 100 * gamma + 10, 400001)
    M = np.max(k * mobility(k, gamma, "fermi"))
    m0 = 1.0 / (1.0 + np.exp(-1.0 / gamma))
    assert stability_bound(gamma, "fermi") == pytest.approx(min(1.0 / m0, 1.0 / M), rel=1e-6)
