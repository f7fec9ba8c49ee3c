"""fit_profile (Eq. (13)) over (seed, time): sites, recovery, Dask, failures, archive, Fig. 3."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import granlog
from granlog.fit import FitError, ensemble_summary, fit_profile
from granlog.fit.models import profile_law

TRUE = {"rho_1": 0.960768, "s": 5.35083e-4, "beta": 2.15145}
L = 700


def synthetic_profiles(interfaces, *, sigma=2e-4, seed=0, truth=TRUE, times=(10.0, 20.0)):
    """rho(seed, time, z): Eq. (13) + noise below the interface layer, a disturbed layer
    (b-2, b-1 far off the law, b partly filled, z = 1 off the law too), 0 above."""
    rng = np.random.default_rng(seed)
    z = np.arange(1, L + 1, dtype=np.float64)
    n, nt = len(interfaces), len(times)
    rho = np.zeros((n, nt, L))
    for i, b in enumerate(interfaces):
        for k in range(nt):
            r = profile_law(z, **truth) + rng.normal(0.0, sigma, L)
            r[0] += 0.01                   # wall boundary layer at z = 1
            r[b - 3] += 0.05               # site b - 2
            r[b - 2] -= 0.04               # site b - 1
            r[b - 1] = 0.3                 # the partly filled interface site b
            r[b:] = 0.0
            rho[i, k] = r
    iface = np.broadcast_to(np.asarray(interfaces)[:, None], (n, nt)).astype(np.int64)
    return xr.Dataset(
        {"rho": (("seed", "time", "z"), rho), "interface": (("seed", "time"), iface.copy())},
        coords={"seed": np.arange(n), "time": np.asarray(times, dtype=np.float64),
                "z": np.arange(1, L + 1)},
        attrs={"granlog_version": granlog.__version__, "granlog_kind": "run",
               "history": "synthetic Eq. (13) + noise"},
    )


def same(a, b):
    b = b.copy()
    b.attrs["history"] = a.attrs["history"]
    xr.testing.assert_identical(a, b)


def test_sites_fitted_are_2_to_b_minus_3():
    ds = synthetic_profiles([560, 540], sigma=0.0)
    f = fit_profile(ds)
    assert f["value"].dims == ("seed", "time", "param")
    assert f.attrs["granlog_kind"] == "fit_profile" and f.attrs["z_min"] == 2
    assert f["z_first"].values.tolist() == [[2, 2], [2, 2]]
    assert f["z_last"].values.tolist() == [[557, 557], [537, 537]]
    assert f["ndata"].values.tolist() == [[556, 556], [536, 536]]
    np.testing.assert_array_equal(f["interface"].values, ds["interface"].values)
    # noiseless: the disturbed sites are outside the fit, so the law is recovered exactly
    for k, v in TRUE.items():
        np.testing.assert_allclose(f["value"].sel(param=k).values, v, rtol=1e-6)
    # including the disturbed top or the wall site spoils it
    top = fit_profile(ds, top_exclude=1)
    assert np.abs(top["value"].sel(param="beta").values - TRUE["beta"]).max() > 1e-3
    wall = fit_profile(ds, z_min=1)
    assert np.abs(wall["value"].sel(param="rho_1").values - TRUE["rho_1"]).max() > 1e-4


def test_recovers_parameters_with_calibrated_errors():
    ds = synthetic_profiles([560] * 15, sigma=2e-4, seed=1)
    f = fit_profile(ds, times=[10.0, 20.0])
    assert bool(f["success"].all())
    true = np.array(list(TRUE.values()))
    v = f["value"].values.reshape(-1, 3)
    e = f["stderr"].values.reshape(-1, 3)
    assert np.all(np.abs((v - true) / e) < 4.5)
    ratio = v.std(axis=0, ddof=1) / np.median(e, axis=0)
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio


def test_eager_and_dask_chunked_are_identical():
    ds = synthetic_profiles([560, 550, 545], seed=2)
    eager = fit_profile(ds)
    lazy = fit_profile(ds.chunk({"seed": 2, "time": 1, "z": 100}))
    assert lazy["value"].chunks is not None
    same(eager, lazy.compute())


def test_failures_are_data():
    ds = synthetic_profiles([560, 560, 560, 560, 5], seed=3)
    rho = ds["rho"].values.copy()
    rho[1] = np.nan                                    # NaN seed
    rho[2, :, :557] = 0.95                             # constant particle phase
    z = np.arange(1, L + 1)
    rho[3, :, :557] = 0.9 + 1e-3 * np.log(z[:557]) ** 1.5   # increasing: s < 0 wanted
    bad = ds.copy(data={"rho": rho, "interface": ds["interface"].values})
    f = fit_profile(bad)
    ok = f["success"].values
    assert ok[:, 0].tolist() == [True, False, False, False, False]
    msg = f["message"].values
    assert "non-finite" in msg[1, 0] and "constant" in msg[2, 0]
    assert "bound" in msg[3, 0] and "too few points" in msg[4, 0]
    # no fit (NaN, constant, too few points): NaN values; s on its bound: lmfit converged,
    # its values are kept, flagged not identified
    assert np.all(np.isnan(f["value"].values[[1, 2, 4]]))
    assert np.all(np.isfinite(f["value"].values[3]))
    assert f["identified"].values[:, 0].tolist() == [True, False, False, False, False]
    assert msg[3, 0].startswith("not identified: ")
    good = fit_profile(ds.isel(seed=[0]))
    np.testing.assert_array_equal(f["value"].values[0], good["value"].values[0])
    with pytest.raises(FitError, match="8 of 10"):
        fit_profile(bad, errors="raise")


def test_bad_requests_raise():
    ds = synthetic_profiles([560])
    with pytest.raises(ValueError, match="not output times"):
        fit_profile(ds, times=[15.0])
    with pytest.raises(ValueError, match="profiles = true"):
        fit_profile(ds.drop_vars("rho"))
    with pytest.raises(ValueError, match="z_min"):
        fit_profile(ds, z_min=0)


def test_archive_round_trip_and_summary(tmp_path):
    ds = synthetic_profiles([560, 555, 550], seed=4)
    f = fit_profile(ds, times=[20.0])
    back = granlog.open_archive(granlog.to_netcdf(f, tmp_path / "p.nc"), kind="fit_profile")
    xr.testing.assert_identical(f, back)
    s = ensemble_summary(f, ds)
    assert s["mean_value"].dims == ("time", "param")
    np.testing.assert_allclose(s["mean_value"].values, f["value"].mean("seed").values,
                               rtol=1e-14)
    # the averaged profile is fitted below the lowest interface: sites 2 .. 550 - 3
    assert bool(s["mean_curve_success"].all())
    for k, v in TRUE.items():
        assert float(s["mean_curve_value"].sel(time=20.0, param=k)) == pytest.approx(v, rel=0.05)


def test_fig3_setting_lands_near_the_paper():
    # the paper's Fig. 3: L = 1024, gamma = 1.8, D = 1, profiles at t = 10240 and 102400
    # from the random start (2 seeds, ~2e8 site updates)
    scene = granlog.Scene(L=1024, gamma=1.8, D=1.0, seeds=2, times=[0.0, 10240.0, 102400.0],
                          profiles=True)
    ds = granlog.run(scene, progress=False)
    f = fit_profile(ds, times=[10240.0, 102400.0])
    assert bool(f["success"].all())
    paper = {10240.0: {"rho_1": 0.960768, "s": 5.35083e-4, "beta": 2.15145},
             102400.0: {"rho_1": 0.967761, "s": 5.99141e-4, "beta": 1.8166}}
    for t, ref in paper.items():
        m = f["value"].sel(time=t).mean("seed")
        assert float(m.sel(param="rho_1")) == pytest.approx(ref["rho_1"], abs=1e-3)
        assert float(m.sel(param="s")) == pytest.approx(ref["s"], rel=0.15)
        assert float(m.sel(param="beta")) == pytest.approx(ref["beta"], rel=0.05)
    # the profile flattens and rises with time (beta decreases, rho_1 increases)
    v = f["value"].mean("seed")
    assert float(v.sel(time=102400.0, param="beta")) < float(v.sel(time=10240.0, param="beta"))
    assert float(v.sel(time=102400.0, param="rho_1")) > float(v.sel(time=10240.0, param="rho_1"))
