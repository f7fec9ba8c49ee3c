"""The laws Eq. (1) and Eq. (13) as functions and lmfit Models: values, hints, guess, recovery."""

from __future__ import annotations

import numpy as np
import pytest

from granlog.fit.core import fit_slice
from granlog.fit.models import BETA_MAX, KnightModel, ProfileModel, knight, profile_law

# the paper's published fits (Fig. 2 and Fig. 3 at t = 10240), used as "true" parameters
KNIGHT = {"rho_inf": 0.989749, "delta_rho_inf": 0.150325, "G": 0.230741, "tau": 806.443}
PROFILE = {"rho_1": 0.960768, "s": 5.35083e-4, "beta": 2.15145}
T = np.concatenate([[0.0], np.geomspace(1.0, 1e6, 60)])
Z = np.arange(2, 558, dtype=np.float64)


def test_knight_closed_form_values():
    p = KNIGHT
    # t = 0: ln 1 = 0, so rho(0) = rho_inf - delta_rho_inf
    assert knight(0.0, **p) == pytest.approx(0.989749 - 0.150325, rel=1e-15)
    # t = tau (e - 1): ln(1 + t / tau) = 1, so rho = rho_inf - delta / (1 + G)
    t1 = 806.443 * (np.e - 1.0)
    assert knight(t1, **p) == pytest.approx(0.989749 - 0.150325 / 1.230741, rel=1e-13)
    # monotone approach to rho_inf from below
    r = knight(np.geomspace(1.0, 1e15, 200), **p)
    assert np.all(np.diff(r) > 0) and np.all(r < p["rho_inf"])


def test_profile_closed_form_values():
    p = PROFILE
    assert profile_law(1.0, **p) == p["rho_1"]  # ln 1 = 0
    assert profile_law(np.e, **p) == pytest.approx(0.960768 - 5.35083e-4, rel=1e-14)
    assert profile_law(np.e**2, **p) == pytest.approx(0.960768 - 5.35083e-4 * 2**2.15145,
                                                      rel=1e-13)


def test_hints_keep_the_laws_defined():
    kp = KnightModel().make_params()
    assert kp["G"].min == 0.0 and kp["tau"].min > 0.0
    # at the edges of the allowed region the law is finite for every t >= 0
    t = np.concatenate([[0.0], np.geomspace(1e-6, 1e15, 100)])
    for G in (kp["G"].min, 1e6):
        for tau in (kp["tau"].min, 1e9):
            assert np.all(np.isfinite(knight(t, 0.99, 0.15, G, tau)))
    pp = ProfileModel().make_params()
    assert pp["s"].min == 0.0 and pp["beta"].min == 0.0 and np.isfinite(pp["beta"].max)
    z = np.arange(1, 10**8, 10**6, dtype=np.float64)
    assert np.all(np.isfinite(profile_law(z, 0.96, 1e-3, BETA_MAX)))


@pytest.mark.parametrize("true, t", [
    (KNIGHT, T),
    ({"rho_inf": 0.7, "delta_rho_inf": 0.3, "G": 2.0, "tau": 5.0},
     np.concatenate([[0.0], np.geomspace(0.1, 1e4, 40)])),
])
def test_knight_guess_then_fit_recovers_noiseless_data(true, t):
    y = knight(t, **true)
    m = KnightModel()
    g = m.guess(y, t=t)
    # the guess is a rough start, in the right basin (no hand-tuned values)
    assert g["tau"].value == pytest.approx(true["tau"], rel=2.0)
    r = m.fit(y, g, t=t)
    for k, v in true.items():
        assert r.params[k].value == pytest.approx(v, rel=1e-5), k


@pytest.mark.parametrize("true", [PROFILE, {"rho_1": 0.9, "s": 0.01, "beta": 0.7}])
def test_profile_guess_then_fit_recovers_noiseless_data(true):
    y = profile_law(Z, **true)
    m = ProfileModel()
    g = m.guess(y, z=Z)
    assert g["beta"].value == pytest.approx(true["beta"], rel=0.5)
    r = m.fit(y, g, z=Z)
    for k, v in true.items():
        assert r.params[k].value == pytest.approx(v, rel=1e-5), k


def _draws(model, x, truth, sigma, n, seed):
    rng = np.random.default_rng(seed)
    f = knight if isinstance(model, KnightModel) else profile_law
    clean = f(x, **truth)
    fits = [fit_slice(model, x, clean + rng.normal(0.0, sigma, x.size)) for _ in range(n)]
    assert all(r.success for r in fits), [r.message for r in fits if not r.success]
    return np.array([r.value for r in fits]), np.array([r.stderr for r in fits])


@pytest.mark.parametrize("model, x, truth, sigma", [
    (KnightModel(), T, KNIGHT, 5e-4),
    (ProfileModel(), Z, PROFILE, 2e-4),
])
def test_noisy_recovery_and_calibrated_stderr(model, x, truth, sigma):
    vals, errs = _draws(model, x, truth, sigma, n=40, seed=7)
    true = np.array(list(truth.values()))
    # each draw: within 4.5 standard errors of the truth
    pulls = (vals - true) / errs
    assert np.all(np.abs(pulls) < 4.5), np.abs(pulls).max(axis=0)
    # standard errors within a factor 2 of the scatter over noise draws
    ratio = vals.std(axis=0, ddof=1) / np.median(errs, axis=0)
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    # and unbiased at the level of the scatter
    assert np.all(np.abs(vals.mean(axis=0) - true) < 4 * vals.std(axis=0) / np.sqrt(40) + 1e-12)


def test_fit_slice_flags_a_bound():
    # a profile that increases upwards needs s < 0: s ends on its bound 0 -> not identified
    y = 0.9 + 1e-3 * np.log(Z) ** 1.5
    r = fit_slice(ProfileModel(), Z, y)
    assert not r.success and not r.identified
    assert r.message.startswith("not identified: ") and "s = " in r.message
    assert "is on its bound 0" in r.message
    # lmfit converged: its values are kept (s at 0 within the tolerance), flagged
    assert np.all(np.isfinite(r.value)) and abs(r.value[1]) <= 1e-8
    assert "[[Model]]" in r.report  # lmfit's report of the attempt is kept
