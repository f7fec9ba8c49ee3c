"""The stress suite (granlog.studies.stress): stability bound, extremes, rounding, and
``granlog stress``."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

import granlog
from granlog import Scene, UnstableRunError, run, stability_bound
from granlog.cli import main as cli_main
from granlog.mobility import mobility
from granlog.studies import stress as S


# ----------------------------------------------------------------------------- bounds
@pytest.mark.parametrize("gamma", [0.1, 0.5, 1.0, 2.0, math.e, 3.0, 10.0])
def test_sharp_bound(gamma):
    assert S.sharp_bound(gamma, "exponential") == stability_bound(gamma, "exponential")
    assert S.worst_alpha(gamma, "exponential") == gamma
    # Fermi: min(1 / m(0), 1 / M) with m(0) = 1 / (1 + exp(-1/gamma)), never below granlog's
    a = S.worst_alpha(gamma, "fermi")
    M = a * float(mobility(a, gamma, "fermi"))
    grid = np.linspace(0, 1 + 60 * gamma, 200_001)
    assert M == pytest.approx(np.max(grid * mobility(grid, gamma, "fermi")), rel=1e-6)
    sharp = S.sharp_bound(gamma, "fermi")
    assert sharp == pytest.approx(min(1 + math.exp(-1 / gamma), 1 / M), rel=1e-12)
    # granlog enforces the sharp bound (computed there without worst_alpha)
    assert stability_bound(gamma, "fermi") == pytest.approx(sharp, rel=1e-9)


def test_fermi_bound_exceeds_one_at_moderate_gamma():
    assert S.sharp_bound(1.0, "fermi") == pytest.approx(1 + math.exp(-1.0), rel=1e-12)
    # granlog keeps a relative 1e-10 below 1/m(0) so that rounding cannot go negative
    assert stability_bound(1.0, "fermi") == pytest.approx(1 + math.exp(-1.0), rel=2e-10)
    assert stability_bound(1.0, "fermi") < 1 + math.exp(-1.0)
    assert stability_bound(1.0, "fermi") > 1.36


@pytest.mark.parametrize("law, gamma", [("exponential", 3.0), ("exponential", 10.0),
                                         ("fermi", 3.0), ("fermi", 10.0)])
def test_worst_packing_breaks_just_above_the_bound_at_step_1_site_1(law, gamma):
    """Upper side: rho(1) = 1 - eps over the wall, alpha* eps above: rho'(1) = 1 + eps (D M - 1)."""
    bound = S.sharp_bound(gamma, law)
    init = S.packing("worst", 0, 32, gamma, law)
    eps = 1 - init[0]
    one = S.twin_step(init, bound * 1.01, gamma, law)
    M = 1 / bound
    assert one[0] - 1 == pytest.approx(eps * (1.01 * bound * M - 1), rel=1e-9)
    with pytest.raises(UnstableRunError, match="step 1, site z = 1 ") as info:
        run(Scene(L=32, gamma=gamma, D=bound * (1 + 1e-6), mobility=law, initial=init,
                  check=False, t_max=100), progress=False)
    assert (info.value.seed, info.value.step, info.value.site) == (0, 1, 1)
    ds = run(Scene(L=32, gamma=gamma, D=bound, mobility=law, initial=init, check=False,
                   t_max=2000, profiles=True), progress=False)
    assert ds["rho"].values.max() <= 1 + 1e-15 and ds["rho"].values.min() >= 0


@pytest.mark.parametrize("law, gamma", [("exponential", 0.5), ("fermi", 1.0)])
def test_worst_packing_breaks_just_above_1_over_m0_at_site_5(law, gamma):
    """Lower side: rho(5) = 1e-4 over an empty site loses D m(1e-4) rho(5) > rho(5)."""
    m0 = float(mobility(0.0, gamma, law))
    init = S.packing("worst", 0, 32, gamma, law)
    with pytest.raises(UnstableRunError, match="step 1, site z = 5 "):
        run(Scene(L=32, gamma=gamma, D=1.001 / m0, mobility=law, initial=init, check=False,
                  t_max=10), progress=False)


def test_fermi_runs_stay_valid_between_granlog_bound_and_sharp_bound():
    """granlog's Fermi bound is safe but not sharp: D = 1.36 > 1 is safe at gamma = 1."""
    rows = np.stack([S.packing(p, s, 32, 1.0, "fermi") for p in S.PACKINGS for s in range(2)])
    res = S.classify(1.0, 1.36, "fermi", rows, 3000)
    assert res["valid"].all()
    assert np.all(res["mass_error"] <= S.MASS_TOL)
    assert not S.classify(1.0, 1.37, "fermi", rows, 3000)["valid"].all()


def test_classify_agrees_with_the_driver():
    cases = [("exponential", 5.0, 0.6), ("fermi", 0.3, 1.2), ("exponential", 1.0, 1.2)]
    for law, gamma, D in cases:
        rows = np.stack([S.packing("uniform", s, 24) for s in range(3)])
        res = S.classify(gamma, D, law, rows, 500)
        j = int(np.flatnonzero(~res["valid"])[0])
        with pytest.raises(UnstableRunError) as info:
            run(Scene(L=24, gamma=gamma, D=D, mobility=law, initial=rows, seeds=3, check=False,
                      times=[0, 500]), progress=False)
        assert (info.value.seed, info.value.step, info.value.site) == (
            j, int(res["first_step"][j]), int(res["site"][j]))
        # continued without the check, the guard keeps every excursion finite and the mass
        assert res["finite_after"].all()
        assert np.nanmax(res["mass_error_after"]) < 1e-12


def test_scan_quick_bound_is_safe_and_excursions_are_finite():
    scan = S.stability_scan(gammas=[0.2, 1.0, 4.0], Ds=[0.3, 0.9, 1.1, 1.6], L=12, seeds=1,
                            nsteps=200, crit_gammas=[1.0, 4.0], iterations=8)
    for law, res in scan["laws"].items():
        assert res["bound_is_safe"], law
        assert res["unsafe_below_bound"] == []
        assert res["excursions"] > 0 and res["excursions_nonfinite"] == 0
        v = np.array(res["valid"])
        assert v.shape == (3, 4, len(S.PACKINGS))
        assert np.all(v[:, 0, :] == 1)  # D = 0.3 is below every bound here
        assert np.all(v[:, 3, list(S.PACKINGS).index("worst")] == 0)  # D = 1.6: above every bound


# ----------------------------------------------------------------------------- twins
@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_numpy_twin_matches_the_kernel(law):
    scene = Scene(L=24, gamma=1.3, D=0.9, mobility=law, seeds=3, times=[0, 1, 50],
                  profiles=True)
    rho = run(scene, progress=False)["rho"].values
    r = rho[:, 0]
    np.testing.assert_allclose(S.twin_step(r, 0.9, 1.3, law), rho[:, 1], rtol=0, atol=2e-16)
    for _ in range(50):
        r = S.twin_step(r, 0.9, 1.3, law)
    np.testing.assert_allclose(r, rho[:, 2], rtol=0, atol=1e-14)


@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_longdouble_reference_agrees_with_mpmath(law):
    res = S.mpmath_check(law, 1.0, 1.0, 5, 150)
    assert res["longdouble_vs_mpmath"] < 1e-17  # ~2000 times closer than float64
    assert res["float64_vs_mpmath"] < 1e-13


def test_compensated_update_removes_the_mass_drift():
    rho0 = np.stack([np.random.default_rng(s).uniform(0, 1, 8) for s in range(2)])
    B0 = rho0.astype(np.longdouble).sum(axis=1)
    out = {}
    for comp in (False, True):
        hi, lo = rho0.copy(), np.zeros_like(rho0)
        S.twin_advance(hi, lo, 20_000, 1.0, 1.0, 0, comp)
        out[comp] = float(np.max(np.abs((hi.astype(np.longdouble) + lo).sum(axis=1) - B0) / B0))
    assert out[True] < 5e-17 < out[False] < 1e-13


# ----------------------------------------------------------------------------- extremes
@pytest.mark.parametrize("law", ["exponential", "fermi"])
@pytest.mark.parametrize("gamma", [0.1, 1.0, 10.0])
@pytest.mark.parametrize("top", [1, 7, 16, 7.25])
def test_step_profile_is_exactly_static(law, gamma, top):
    """Eq. (11): rho = 1 below B, 0 above (or a partial site on top) never moves."""
    L = 16
    init = np.clip(top - np.arange(L), 0.0, 1.0)
    ds = run(Scene(L=L, gamma=gamma, D=stability_bound(gamma, law), mobility=law,
                   initial=init, t_max=5000, n_times=5, profiles=True), progress=False)
    assert np.all(ds["rho"].values == init)
    B = init.sum()
    H = float(np.arange(1, L + 1) @ init)
    assert np.all(ds["density"].values == B * B / (2 * H))
    if top == int(top):
        assert ds["density"].values[0, 0] == pytest.approx(B / (B + 1), rel=1e-15)


@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_uniform_start_first_step_is_exact(law):
    c, L = 0.4, 32
    ds = run(Scene(L=L, mobility=law, low=c, high=c, times=[0, 1], profiles=True),
             progress=False)
    r1 = ds["rho"].values[0, 1]
    a = c / (1 - c)
    f = c * (math.exp(-a) if law == "exponential" else 1 / (1 + math.exp(a - 1)))
    assert np.all(r1[1:-1] == c)
    assert r1[0] == pytest.approx(c + f, abs=1e-16) and r1[-1] == pytest.approx(c - f, abs=1e-16)
    assert r1.sum() == pytest.approx(c * L, rel=1e-15)


@pytest.mark.parametrize("low", [1.0, 1 - 1e-3, 1 - 1e-2])
def test_close_packing_does_not_move(low):
    ds = run(Scene(L=32, low=low, high=1.0, seeds=2, t_max=5000, n_times=4, profiles=True),
             progress=False)
    rho = ds["rho"].values
    assert np.all(rho == rho[:, :1])  # every flux <= exp(-99): below half an ulp


def test_L2_one_step_formula():
    ds = run(Scene(L=2, seeds=3, times=[0, 1], profiles=True, D=0.7, gamma=1.5),
             progress=False)
    r0, r1 = ds["rho"].values[:, 0], ds["rho"].values[:, 1]
    F = r0[:, 1] * np.exp(-r0[:, 1] / (1 - r0[:, 0]) / 1.5)
    np.testing.assert_allclose(r1[:, 0], r0[:, 0] + 0.7 * F, rtol=0, atol=2e-16)
    np.testing.assert_allclose(r1[:, 1], r0[:, 1] - 0.7 * F, rtol=0, atol=2e-16)


@pytest.mark.parametrize("gamma", [1e-100, 1e-10, 1e-3, 1e3, 1e10, 1e100])
def test_gamma_extremes_exponential(gamma):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = run(Scene(L=16, gamma=gamma, D=stability_bound(gamma), seeds=2, t_max=2000,
                       n_times=5, profiles=True), progress=False)
    ok, inv = S.invariants(ds)
    assert ok, inv


def test_gamma_tiny_fermi_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run(Scene(L=16, gamma=1e-10, mobility="fermi", t_max=100), progress=False)


def test_gamma_outside_float64_range_is_refused():
    with pytest.raises(granlog.SceneError, match=r"gamma = 1e-120 is out of range: allowed > 0 "
                       r"and within \[1e-100, 1e\+100\]"):
        Scene(gamma=1e-120)


def test_large_lattice():
    ds = run(Scene(L=100_000, t_max=20, n_times=3), progress=False)
    ok, inv = S.invariants(ds)
    assert ok, inv


def test_ode_to_1e12():
    row = S.ode_extreme()
    assert row["status"] == "pass", row
    assert row["measured"]["t_reached"] >= 1e12 and row["measured"]["mass_error"] < 1e-10


# ----------------------------------------------------------------------------- runner
def test_granlog_stress_quick(tmp_path, capsys):
    out = tmp_path / "stress"
    code = cli_main(["stress", "--quick", "-o", str(out)])
    text = capsys.readouterr().out
    assert "report in" in text
    for name in ("stress.md", "stress.json", "stability_map.png", "stability_rounding.png",
                 "stability_mass_drift.png"):
        assert (out / name).stat().st_size > 0
    res = json.loads((out / "stress.json").read_text())
    assert code == (0 if res["ok"] else 1)
    md = (out / "stress.md").read_text()
    for section in ("## 1. Stability map", "## 2. Extremes", "## 3. Rounding",
                    "granlog stress --quick"):
        assert section in md
    for law in ("exponential", "fermi"):
        assert res["stability"]["laws"][law]["bound_is_safe"]
        assert res["rounding"]["laws"][law]["granlog"]["mass_error"][-1] < 1e-13
    assert [r for r in res["extremes"] if r["status"] != "pass"] == []
    assert res["wall_s"] < 120


@pytest.mark.slow
@pytest.mark.parametrize("law, gamma", [("exponential", 0.1), ("exponential", 10.0),
                                         ("fermi", 1.0), ("fermi", 10.0)])
def test_long_runs_at_the_bound_stay_valid(law, gamma):
    """1e6 steps at D = granlog's bound from random packings: valid, mass drift < 1e-10."""
    rows = np.stack([S.packing(p, s, 32, gamma, law)
                     for p in ("uniform", "loose", "dense", "close") for s in range(2)])
    res = S.classify(gamma, stability_bound(gamma, law), law, rows, 1_000_000)
    assert res["valid"].all()
    assert np.max(res["mass_error"]) < 1e-10
