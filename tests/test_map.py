"""The map solver, Eq. (10), through granlog.run: twin, invariants, origin, resume."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from conftest import numpy_map, numpy_map_vec

import granlog
from granlog import Scene


@pytest.mark.parametrize("law", ["exponential", "fermi"])
@pytest.mark.parametrize("case", range(3))
def test_profiles_match_numpy_twin(law, case):
    rng = np.random.default_rng(100 + case)
    gamma = float(rng.uniform(0.4, 3.0))
    D = float(rng.uniform(0.1, 1.0)) * granlog.stability_bound(gamma, law)
    L = int(rng.integers(8, 40))
    low = float(rng.uniform(0, 0.5))
    high = float(rng.uniform(low, 1.0))
    steps = 3000
    s = Scene(
        L=L,
        gamma=gamma,
        D=D,
        mobility=law,
        low=low,
        high=high,
        seeds=[case, 7],
        times=[0, 17, steps],
        profiles=True,
    )
    ds = granlog.run(s, progress=False)
    for j, seed in enumerate(s.seed_list):
        rho0 = np.random.default_rng(seed).uniform(low, high, L)
        np.testing.assert_array_equal(ds.rho.values[j, 0], rho0)
        ref17 = numpy_map(rho0, 17, gamma, D, law)
        np.testing.assert_allclose(ds.rho.values[j, 1], ref17, rtol=1e-12, atol=1e-14)
        ref = numpy_map_vec(rho0, steps, gamma, D, law)
        np.testing.assert_allclose(ds.rho.values[j, 2], ref, rtol=1e-12, atol=1e-13)


def test_invariants_mass_H_bounds():
    # 1e6 site-steps: L = 200, 5000 steps
    s = Scene(L=200, seeds=3, t_max=5000, n_times=40, profiles=True)
    ds = granlog.run(s, progress=False)
    rho = ds.rho.values
    mass = rho.sum(axis=-1)
    np.testing.assert_allclose(
        mass, np.broadcast_to(ds.mass.values[:, None], mass.shape), rtol=1e-12
    )
    assert np.all(np.diff(ds.H.values, axis=1) <= 1e-9 * ds.H.values[:, 1:])
    assert rho.min() >= 0.0 and rho.max() <= 1.0 + 1e-12
    z = np.arange(1, 201)
    np.testing.assert_allclose(ds.H.values, (rho * z).sum(-1), rtol=1e-12)
    np.testing.assert_allclose(
        ds.density.values, ds.mass.values[:, None] ** 2 / (2 * ds.H.values), rtol=1e-14
    )


def test_H_decrease_equals_total_interior_flux():
    # H(t+1) - H(t) = -D sum_{z=2..L} F(z)   (exact identity of the map)
    from conftest import numpy_flux

    s = Scene(L=30, gamma=1.3, D=0.7, seeds=[4], times=[0, 1], profiles=True)
    ds = granlog.run(s, progress=False)
    F = numpy_flux(ds.rho.values[0, 0], 1.3, "exponential")
    dH = ds.H.values[0, 1] - ds.H.values[0, 0]
    np.testing.assert_allclose(dH, -0.7 * F[1:-1].sum(), rtol=1e-12)


def test_observables_match_profiles():
    s = Scene(L=64, seeds=2, t_max=2000, n_times=10, profiles=True)
    ds = granlog.run(s, progress=False)
    rho = ds.rho.values
    thr = s.interface_threshold
    for j in range(2):
        for k in range(ds.sizes["time"]):
            occ = np.nonzero(rho[j, k] > thr)[0]
            b = occ[-1] + 1 if occ.size else 0
            assert ds.interface.values[j, k] == b
            above = rho[j, k, b] if b < 64 else 0.0
            assert ds.gap.values[j, k] == pytest.approx(rho[j, k, b - 1] - above)


def test_step_profile_is_static():
    # Eq. (11): rho = 1 below B, 0 above: an exact static solution
    L = 50
    step = np.where(np.arange(1, L + 1) <= 20, 1.0, 0.0)
    ds = granlog.run(Scene(L=L, initial=step, times=[0, 10, 1000], profiles=True), progress=False)
    for k in range(3):
        np.testing.assert_array_equal(ds.rho.values[0, k], step)


def test_gap_origin_near_paper():
    # Paper Fig. 1(b): the gap reaches ~0.8 at t = 1136 for L = 1024, gamma = D = 1.
    s = Scene(L=1024, seeds=4, origin="gap", times=[0, 1])
    ds = granlog.run(s, progress=False)
    t0 = ds.t_origin.values
    assert np.all((t0 > 900) & (t0 < 1400)), t0
    assert np.all(ds.gap.values[:, 0] >= 0.8)
    # density at the origin: ~0.84 (issue 2's done-when)
    assert np.all(np.abs(ds.density.values[:, 0] - 0.84) < 0.01)


def test_gap_origin_is_first_upcrossing():
    L = 256
    s = Scene(L=L, seeds=[3], origin="gap", times=[0], profiles=True)
    ds = granlog.run(s, progress=False)
    t0 = int(ds.t_origin.values[0])
    rho = np.random.default_rng(3).uniform(0, 1, L)
    gaps = []
    for _ in range(t0 + 1):
        occ = np.nonzero(rho > 1e-6)[0]
        b = occ[-1]
        gaps.append(rho[b] - (rho[b + 1] if b + 1 < L else 0.0))
        rho = numpy_map_vec(rho, 1, 1.0, 1.0)
    gaps = np.array(gaps)
    up = np.nonzero((gaps[:-1] < 0.8) & (gaps[1:] >= 0.8))[0]
    assert up[0] + 1 == t0
    np.testing.assert_allclose(
        ds.rho.values[0, 0],
        numpy_map_vec(np.random.default_rng(3).uniform(0, 1, L), t0, 1.0, 1.0),
        rtol=1e-12,
        atol=1e-14,
    )


def test_seed_batches_are_independent():
    a = granlog.run(Scene(L=40, seeds=[1, 2, 3], t_max=500), progress=False)
    b = granlog.run(Scene(L=40, seeds=[2], t_max=500), progress=False)
    np.testing.assert_array_equal(a.density.sel(seed=[2]).values, b.density.values)


def test_resume_from_archive_is_bitwise(tmp_path):
    first = Scene(L=48, seeds=[0, 9], t_max=300, n_times=8)
    ds1 = granlog.run(first, progress=False)
    granlog.to_netcdf(ds1, tmp_path / "a.nc")
    cont = Scene(L=48, seeds=[0, 9], t_max=5000, n_times=20, start_from=str(tmp_path / "a.nc"))
    ds2 = granlog.run(cont, progress=False)
    whole = granlog.run(Scene(L=48, seeds=[0, 9], t_max=5000, n_times=20), progress=False)
    assert ds2.time.values[0] > 300
    np.testing.assert_array_equal(ds2.rho_last.values, whole.rho_last.values)
    np.testing.assert_array_equal(ds2.density.values, whole.density.sel(time=ds2.time).values)
    xr.testing.assert_equal(ds2.t_last, whole.t_last)


def test_unstable_run_reports_seed_step_site():
    s = Scene(L=64, gamma=3.0, D=1.6, seeds=[5], t_max=2000, check=False)
    with pytest.raises(granlog.UnstableRunError, match=r"seed 5 at step \d+, site z = \d+") as e:
        granlog.run(s, progress=False)
    assert e.value.step > 0 and 1 <= e.value.site <= 64


def test_profiles_only_when_asked():
    ds = granlog.run(Scene(L=32, t_max=100), progress=False)
    assert "rho" not in ds
    assert "rho_last" in ds


def test_other_solvers_not_implemented_or_working():
    for name in ("ode", "meanfield", "asymptotic"):
        try:
            ds = granlog.run(Scene(L=32, t_max=100, solver=name), progress=False)
        except NotImplementedError as exc:
            assert name in str(exc)
        else:
            assert ds.attrs["solver"] in (name, "auto")


@pytest.mark.parametrize("gamma", [0.5, 1.0625, 2.0])
@pytest.mark.parametrize("scale", [1e-100, 1e-3, 1.0])
def test_fermi_at_its_bound_never_goes_negative(gamma, scale):
    # D > 1 for the Fermi law: at D = 1/m(0) exactly, rho - D F rounds to -1 ulp
    # (found by hypothesis); the enforced bound keeps rho >= 0 exactly.
    D = granlog.stability_bound(gamma, "fermi")
    s = Scene(L=6, gamma=gamma, D=D, mobility="fermi", low=0.0, high=scale, seeds=8,
              t_max=50, n_times=10, profiles=True)
    ds = granlog.run(s, progress=False)
    assert ds.rho.values.min() >= 0.0


def test_fermi_exactly_at_one_over_m0_can_round_negative():
    # the reason for the margin: without it the same start goes below 0 by an ulp
    gamma = 1.0625
    D = 1.0 + np.exp(-1.0 / gamma)
    s = Scene(L=2, gamma=gamma, D=D, mobility="fermi", low=0.0, high=1e-100, seeds=64,
              times=[0, 1], profiles=True, check=False)
    ds = granlog.run(s, progress=False)
    assert ds.rho.values.min() < 0.0


def _run_digest(scene, track, monkeypatch):
    from _digest import digest_dataset

    from granlog.kernels import map as K

    monkeypatch.setattr(K, "TRACK_TOP", track)
    return digest_dataset(granlog.run(scene, progress=False))


@pytest.mark.parametrize("law", ["exponential", "fermi"])
@pytest.mark.parametrize("case", range(4))
def test_top_tracking_gives_the_full_column_numbers_bitwise(law, case, monkeypatch):
    # granlog.run with the kernels updating the occupied part of the column only
    # (TRACK_TOP, the default) against the full column of granlog 0.1, on random scenes
    rng = np.random.default_rng(500 + case + (10 if law == "fermi" else 0))
    gamma = float(rng.uniform(0.3, 3.0))
    D = float(rng.uniform(0.2, 1.0)) * granlog.stability_bound(gamma, law)
    L = int(rng.integers(16, 160))
    n = int(rng.integers(1, 4))
    initial = "uniform"
    if case % 2:                                 # empty tops, holes, denormals
        initial = rng.uniform(0.0, 1.0, (n, L))
        for j in range(n):
            initial[j, L - int(rng.integers(0, L // 2)):] = 0.0
            a = int(rng.integers(0, L // 2))
            initial[j, a:a + 5] = 0.0
            initial[j, rng.integers(0, L, 4)] = [5e-324, 1e-310, 1e-300, 1.0]
    s = Scene(L=L, gamma=gamma, D=D, mobility=law, initial=initial, seeds=n,
              t_max=float(rng.integers(100, 20_000)), n_times=12, profiles=True,
              origin="gap" if case >= 2 else "start", gap_threshold=0.5,
              origin_max=50_000, check=bool(case % 3))
    new = _run_digest(s, True, monkeypatch)
    old = _run_digest(s, False, monkeypatch)
    assert new == old
