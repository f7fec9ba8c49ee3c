"""granlog.model_result: an archived fit as an lmfit ModelResult, checked against lmfit.

Each rebuilt result is compared with a direct lmfit fit of the same slice, made here
from the run's data: values, standard errors, correlations, chi-square, the fit report,
conf_interval and eval_uncertainty.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import xarray as xr
from test_fit_knight import PARAMS, synthetic_run
from test_fit_profile import synthetic_profiles

import granlog
from granlog.fit.interop import fitted_data
from granlog.fit.models import KnightModel, ProfileModel


@pytest.fixture(scope="module")
def archived(tmp_path_factory):
    """A run archive and the archive of its Knight fits over t >= 1 (``source_path`` set)."""
    folder = tmp_path_factory.mktemp("mr")
    run = synthetic_run(3, sigma=4e-4, seed=31)
    for name in ("H", "interface", "gap"):  # what a run archive must hold
        run[name] = xr.zeros_like(run["density"])
    run["mass"] = xr.zeros_like(run["seed"], dtype=np.float64)
    run_path = granlog.to_netcdf(run, folder / "RUN.nc")
    run = granlog.open_archive(run_path)
    fits_path = granlog.to_netcdf(granlog.fit_knight(run, 1.0), folder / "FITS.nc")
    return run_path, fits_path


def _direct(model, x, y, xname):
    return model.fit(y, model.guess(y, **{xname: x}), **{xname: x})


def _same_as(res, direct, names):
    for p in names:
        assert res.params[p].value == direct.params[p].value, p
        assert res.params[p].stderr == pytest.approx(direct.params[p].stderr, rel=1e-12), p
        for q in names:
            if q != p:
                assert res.params[p].correl[q] == pytest.approx(direct.params[p].correl[q],
                                                                rel=1e-12, abs=1e-15)
    assert res.chisqr == direct.chisqr and res.redchi == direct.redchi
    assert res.ndata == direct.ndata and res.nvarys == direct.nvarys
    np.testing.assert_allclose(res.covar, direct.covar, rtol=1e-10, atol=0.0)
    np.testing.assert_array_equal(res.best_fit, direct.best_fit)
    np.testing.assert_array_equal(res.residual, direct.residual)


@pytest.mark.parametrize("seed", [0, 2])
def test_knight_fit_matches_a_direct_lmfit_fit(archived, seed):
    run_path, fits_path = archived
    fits = granlog.open_archive(fits_path, kind="fit_knight")
    res = granlog.model_result(fits, seed=seed)  # the run from source_path
    run = granlog.open_archive(run_path)
    t = run["time"].values
    keep = t >= 1.0
    direct = _direct(KnightModel(), t[keep], run["density"].values[seed, keep], "t")
    _same_as(res, direct, PARAMS)
    np.testing.assert_array_equal(res.userkws["t"], t[keep])
    np.testing.assert_array_equal(res.data, run["density"].values[seed, keep])
    # lmfit's own tools work on it, and give what they give on the direct fit
    assert res.fit_report() == str(fits["report"].sel(seed=seed).item()) == direct.fit_report()
    ci = res.conf_interval(sigmas=[1, 2])
    ci_direct = direct.conf_interval(sigmas=[1, 2])
    for p in PARAMS:
        np.testing.assert_allclose([v for _, v in ci[p]], [v for _, v in ci_direct[p]],
                                   rtol=1e-9)
    np.testing.assert_allclose(res.eval_uncertainty(sigma=1), direct.eval_uncertainty(sigma=1),
                               rtol=1e-8)
    x, y = fitted_data(fits, seed=seed)
    np.testing.assert_array_equal(x, t[keep])


@pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None, reason="needs matplotlib")
def test_plot_works(archived):
    import matplotlib

    matplotlib.use("Agg")
    fits = granlog.open_archive(archived[1])
    fig = granlog.model_result(fits, seed=1).plot()
    assert len(fig.axes) == 2


def test_profile_fit_matches_a_direct_lmfit_fit():
    ds = synthetic_profiles([560, 540], seed=32)
    fits = granlog.fit_profile(ds)
    res = granlog.model_result(fits, ds, seed=1, time=20.0)
    z = np.arange(2, 540 - 3 + 1, dtype=np.float64)  # z = 2 .. b - 3, independently
    y = ds["rho"].sel(seed=1, time=20.0).values[1:540 - 3]
    direct = _direct(ProfileModel(), z, y, "z")
    _same_as(res, direct, ["rho_1", "s", "beta"])
    assert res.fit_report() == direct.fit_report()
    res.conf_interval(sigmas=[1])


def test_comparison_slices_rebuild_with_their_own_model():
    ds = synthetic_run(2, sigma=1e-4, seed=33)
    ds.attrs["gamma"] = 1.0
    cmp = granlog.compare_laws(ds, laws=["knight", "power", "asymptotic"], window=[3])
    t = ds["time"].values
    keep = (t >= float(cmp["window_t_min"][0])) & (t <= float(cmp["window_t_max"][0]))
    for law in ("knight", "power", "asymptotic"):
        one = cmp.sel(law=law).isel(window=0, seed=1)
        if not np.isfinite(float(one["value"].sel(param="rho_inf" if law != "asymptotic"
                                                 else "c"))):
            continue
        res = granlog.model_result(cmp, ds, law=law, window=0, seed=1)
        names = [str(p) for p, u in zip(cmp["param"].values, one["has_param"].values,
                                        strict=True) if u]
        assert sorted(res.params) == sorted(names)
        for p in names:
            assert res.params[p].value == float(one["value"].sel(param=p))
        # the data are the window's points, and the rebuilt chi-square is the fit's
        np.testing.assert_array_equal(res.userkws["t"], t[keep])
        r = res.data - res.model.eval(res.params, t=t[keep])
        assert float(r @ r) == pytest.approx(float(one["chisqr"]), rel=1e-12)
    # Eq. (30)'s gamma is fixed at the run's value, not fitted
    res = granlog.model_result(cmp, ds, law="asymptotic", window=0, seed=1)
    assert not res.params["gamma"].vary and res.params["gamma"].value == 1.0
    assert res.var_names == ["c", "d"]


def test_a_fit_that_is_not_identified_can_be_rebuilt():
    ds = granlog.run(granlog.Scene.bundled("quick"), progress=False)
    fits = granlog.fit_knight(ds)
    assert not bool(fits["success"][0])
    res = granlog.model_result(fits, ds, seed=0)
    assert res.message.startswith("not identified: ")
    assert res.params["G"].stderr > abs(res.params["G"].value)
    direct = _direct(KnightModel(), ds["time"].values, ds["density"].values[0], "t")
    _same_as(res, direct, PARAMS)


def test_bad_requests(archived, tmp_path):
    run_path, fits_path = archived
    fits = granlog.open_archive(fits_path)
    with pytest.raises(granlog.SceneError, match="select one fit: give seed=..."):
        granlog.model_result(fits)
    with pytest.raises(granlog.SceneError, match="not a dimension"):
        granlog.model_result(fits, seed=0, gamma=1.0)
    with pytest.raises(granlog.SceneError, match="no fit at"):
        granlog.model_result(fits, seed=7)
    unnamed = fits.copy()
    unnamed.attrs["source_path"] = "none"
    with pytest.raises(granlog.SceneError, match="pass run="):
        granlog.model_result(unnamed, seed=0)
    # another run (same times, other data): refused by its chi-square
    other = synthetic_run(3, sigma=4e-4, seed=99)
    with pytest.raises(granlog.FitError, match="chi-square"):
        granlog.model_result(fits, other, seed=0)
    # a fit without values (NaN data)
    run = granlog.open_archive(run_path)
    bad = run.copy(deep=True)
    bad["density"][1, 5] = np.nan
    with pytest.raises(granlog.FitError, match="no values"):
        granlog.model_result(granlog.fit_knight(bad), bad, seed=1)
    # an explicit run as a path works like source_path
    res = granlog.model_result(unnamed, str(run_path), seed=0)
    xr.testing.assert_equal(fits["value"].sel(seed=0),
                            fits["value"].sel(seed=0).copy(data=[res.params[p].value
                                                                 for p in PARAMS]))
