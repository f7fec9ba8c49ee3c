"""fit_knight (Eq. (1)) over seeds: recovery, Dask, failures as data, windows, dims, archives."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import granlog
from granlog.fit import LAWS, FitError, Law, ensemble_summary, fit_knight, fit_relaxation
from granlog.fit.models import KnightModel, knight

TRUE = {"rho_inf": 0.989749, "delta_rho_inf": 0.150325, "G": 0.230741, "tau": 806.443}
PARAMS = list(TRUE)
TIMES = np.unique(np.concatenate([[0.0], np.round(np.geomspace(1.0, 1e6, 60))]))


def synthetic_run(n_seeds, *, sigma=5e-4, seed=0, times=TIMES, truth=TRUE):
    """A run-like Dataset whose density(seed, time) is Eq. (1) plus Gaussian noise."""
    times = np.unique(times)
    rng = np.random.default_rng(seed)
    clean = knight(times, **truth)
    dens = clean + rng.normal(0.0, sigma, (n_seeds, times.size))
    return xr.Dataset(
        {"density": (("seed", "time"), dens)},
        coords={"seed": np.arange(n_seeds), "time": times},
        attrs={"granlog_version": granlog.__version__, "granlog_kind": "run",
               "scene_toml": "synthetic", "history": "synthetic Eq. (1) + noise"},
    )


def same(a, b):
    """assert_identical up to the time stamp of the history attribute."""
    b = b.copy()
    b.attrs["history"] = a.attrs["history"]
    xr.testing.assert_identical(a, b)


def test_recovers_parameters_with_calibrated_errors():
    ds = synthetic_run(30, sigma=5e-4, seed=1)
    f = fit_knight(ds)
    assert f.attrs["granlog_kind"] == "fit_knight"
    assert list(f["param"].values) == PARAMS
    assert f["value"].dims == ("seed", "param") and f["correl"].dims == ("seed", "param", "param2")
    assert bool(f["success"].all())
    true = np.array(list(TRUE.values()))
    pulls = (f["value"].values - true) / f["stderr"].values
    assert np.all(np.abs(pulls) < 4.5)
    ratio = f["value"].std("seed", ddof=1).values / f["stderr"].median("seed").values
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    # companions: a noise-only redchi ~ sigma^2, a symmetric correlation matrix with 1 on the
    # diagonal, ndata = all times
    assert np.allclose(np.sqrt(f["redchi"].values), 5e-4, rtol=0.3)
    c = f["correl"].values
    assert np.allclose(c, np.swapaxes(c, 1, 2)) and np.all(np.diagonal(c, axis1=1, axis2=2) == 1)
    assert np.all(f["ndata"].values == ds.sizes["time"])
    assert np.all(f["nfev"].values > 0)
    assert "[[Variables]]" in str(f["report"].values[0])


@pytest.mark.parametrize("n_seeds, chunks", [(7, {"seed": 3, "time": 20}), (64, {"seed": 8})])
def test_eager_and_dask_chunked_are_identical(n_seeds, chunks):
    ds = synthetic_run(n_seeds, seed=2)
    eager = fit_knight(ds)
    lazy = fit_knight(ds.chunk(chunks))  # a chunked time axis is merged into one chunk
    assert lazy["value"].chunks is not None  # lazy until computed
    same(eager, lazy.compute())


def test_failures_are_data_and_the_rest_goes_on():
    ds = synthetic_run(5, seed=3)
    d = ds["density"].values.copy()
    d[1] = np.nan                 # a seed of NaNs
    d[2] = 0.9                    # a constant seed
    d[3, 10] = np.nan             # one NaN inside the window
    bad = ds.copy(data={"density": d})
    f = fit_knight(bad)
    assert f["success"].values.tolist() == [True, False, False, False, True]
    msg = f["message"].values
    assert "non-finite" in msg[1] and "constant" in msg[2] and "non-finite" in msg[3]
    assert np.all(np.isnan(f["value"].values[1:4])) and np.all(np.isnan(f["stderr"].values[1:4]))
    # the good seeds are exactly what they are without the bad ones
    good = fit_knight(ds.isel(seed=[0, 4]))
    np.testing.assert_array_equal(f["value"].values[[0, 4]], good["value"].values)
    np.testing.assert_array_equal(f["stderr"].values[[0, 4]], good["stderr"].values)
    with pytest.raises(FitError, match="3 of 5 fit"):
        fit_knight(bad, errors="raise")
    with pytest.raises(FitError, match="'seed': 1"):
        fit_knight(bad.chunk({"seed": 2}), errors="raise")
    assert fit_knight(ds, errors="raise")["success"].all()


def test_window_is_applied_and_recorded():
    ds = synthetic_run(2, seed=4)
    f = fit_knight(ds, 10.0, 1e5)
    inside = TIMES[(TIMES >= 10.0) & (TIMES <= 1e5)]
    assert f.attrs["t_min"] == inside.min() and f.attrs["t_max"] == inside.max()
    assert f.attrs["t_min_requested"] == 10.0 and f.attrs["t_max_requested"] == 1e5
    assert np.all(f["ndata"].values == np.unique(inside).size)
    assert np.all(f["t_first"].values == inside.min())
    assert np.all(f["t_last"].values == inside.max()) and inside.max() < 1e5
    fitted = np.array([float(t) for t in f.attrs["fit_times"].split()])
    np.testing.assert_array_equal(fitted, np.unique(inside))
    # too few points: 4 parameters need at least 5
    few = fit_knight(ds, 1e5, 2.5e5)
    assert not few["success"].any() and "too few points" in str(few["message"].values[0])


def test_extra_leading_dims_are_kept():
    truths = [TRUE, {**TRUE, "G": 0.5, "tau": 100.0}]
    members = [synthetic_run(3, seed=10 + k, truth=t) for k, t in enumerate(truths)]
    ds = xr.concat(members, dim=xr.DataArray([1.0, 1.8], dims="gamma", name="gamma"))
    ds = ds.transpose("gamma", "seed", "time")
    f = fit_knight(ds)
    assert f["value"].dims == ("gamma", "seed", "param")
    for k, member in enumerate(members):
        one = fit_knight(member)
        np.testing.assert_array_equal(f["value"].isel(gamma=k).values, one["value"].values)
    assert f["value"].sel(gamma=1.8, param="tau").values == pytest.approx(100.0, rel=0.2)
    lazy = fit_knight(ds.chunk({"gamma": 1, "seed": 2})).compute()
    same(f, lazy)


def test_archive_round_trip(tmp_path):
    f = fit_knight(synthetic_run(3, seed=5))
    path = granlog.to_netcdf(f, tmp_path / "fits.nc")
    back = granlog.open_archive(path, kind="fit_knight")
    xr.testing.assert_identical(f, back)


def test_ensemble_summary_statistics_and_mean_curve():
    ds = synthetic_run(6, seed=6)
    d = ds["density"].values.copy()
    d[5] = np.nan
    ds = ds.copy(data={"density": d})
    f = fit_knight(ds)
    s = ensemble_summary(f, ds)
    v = f["value"].values[:5]          # the 5 successful seeds
    np.testing.assert_allclose(s["mean_value"].values, v.mean(axis=0), rtol=1e-14)
    np.testing.assert_allclose(s["std_value"].values, v.std(axis=0, ddof=1), rtol=1e-12)
    np.testing.assert_allclose(s["sem_value"].values, v.std(axis=0, ddof=1) / np.sqrt(5),
                               rtol=1e-12)
    assert int(s["n_success"]) == 5 and int(s["n_fits"]) == 6
    # the fit of the seed-averaged curve = a fit of the mean density (NaN seed skipped)
    mean_curve = ds["density"].mean("seed")
    direct = KnightModel().fit(mean_curve.values, KnightModel().guess(mean_curve.values,
                               t=TIMES), t=TIMES)
    np.testing.assert_allclose(s["mean_curve_value"].values,
                               [direct.params[p].value for p in PARAMS], rtol=1e-6)
    assert bool(s["mean_curve_success"])


def test_a_new_relaxation_law_plugs_in():
    from lmfit.models import ExponentialModel

    class Exp(ExponentialModel):  # rho = amplitude * exp(-t / decay), as a stand-in
        def __init__(self):
            super().__init__(independent_vars=["x"])

    law = Law(name="test_exponential", kind="relaxation", model=Exp, equation="test",
              expression="A exp(-t/tau)")
    granlog.fit.register_law(law)
    try:
        ds = synthetic_run(2, seed=8)
        t = ds["time"].values
        ds["density"] = ds["density"].copy(data=np.broadcast_to(0.5 * np.exp(-t / 3e4),
                                                                (2, t.size)).copy())
        f = fit_relaxation(ds, "test_exponential")
        assert f.attrs["granlog_kind"] == "fit_test_exponential"
        assert f["value"].sel(param="decay").values == pytest.approx(3e4, rel=1e-6)
    finally:
        LAWS.pop("test_exponential")


def test_real_run_fits_and_the_paper_curve_describes_fig2_data():
    # the paper's Fig. 2 setting to t = 1e5 (one seed, ~1e8 site updates): the published
    # Eq. (1) describes the simulated rho(t) within the seed-to-seed scatter (~3e-3 at the
    # origin), far below the rise of rho (0.08)
    scene = granlog.Scene(L=1024, gamma=1.0, D=1.0, seeds=[0], origin="gap", t_max=1e5,
                          n_times=40)
    ds = granlog.run(scene, progress=False)
    dev = ds["density"].isel(seed=0).values - knight(ds["time"].values, **TRUE)
    assert np.abs(dev).max() < 5e-3
    assert ds["density"].values[0, -1] - ds["density"].values[0, 0] > 0.06
    f = fit_knight(ds)
    assert bool(f["success"].all())
    assert np.abs(ds["density"].values[0] - knight(ds["time"].values, **{
        p: float(f["value"].sel(seed=0, param=p)) for p in PARAMS})).max() < 1e-3
