"""Fits that do not identify their parameters say so: ``identified`` and ``success``.

The rule (granlog.fit.identify): a fitted parameter whose standard error is not finite
or exceeds its magnitude, a pair of parameters correlated above 0.9999 in magnitude, or
a parameter on a bound. The tests re-implement the rule in plain numpy and check the
flag against it, and check that a converged fit that is not identified keeps lmfit's
numbers while every consumer (the ensemble summary, the tables) leaves it out.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from lmfit.models import LinearModel
from test_fit_knight import PARAMS, TRUE, synthetic_run

import granlog
from granlog.fit import ensemble_summary, fit_knight
from granlog.fit.core import fit_slice
from granlog.fit.identify import CORREL_MAX, identification
from granlog.fit.models import KnightModel
from granlog.fit.report import fit_rows, text_report


def rule(value, stderr, correl):
    """The rule, independently: True where every parameter is identified (no bounds)."""
    value, stderr, correl = (np.asarray(a, dtype=float) for a in (value, stderr, correl))
    bad_err = ~np.isfinite(stderr) | (stderr > np.abs(value))
    off = np.abs(np.where(np.eye(correl.shape[-1], dtype=bool), 0.0, correl))
    bad_cor = np.nan_to_num(off, nan=0.0) > CORREL_MAX
    return ~(bad_err.any(axis=-1) | bad_cor.any(axis=(-2, -1)))


def direct_knight(t, y):
    """lmfit's fit of Eq. (1) from KnightModel's guess: the lower-level numbers."""
    m = KnightModel()
    return m.fit(y, m.guess(y, t=t), t=t)


# --------------------------------------------------------------------------- the rule
def test_identification_reasons():
    ok, why = identification(["a", "b"], [1.0, 2.0], [0.1, 0.2], np.eye(2))
    assert ok and why == []
    ok, why = identification(["G", "tau"], [1695.0, 1.2e5], [1.5e7, np.nan],
                             np.array([[1.0, -1.0], [-1.0, 1.0]]))
    assert not ok
    assert why == ["G: stderr 1.5e+07 > |value| 1695", "tau: no finite standard error",
                   "correl(G, tau) = -1.0000"]
    # just above the limit: shown with enough digits to be above it
    ok, why = identification(["a", "b"], [1.0, 1.0], [0.1, 0.1],
                             np.array([[1.0, 0.99993], [0.99993, 1.0]]))
    assert not ok and why == ["correl(a, b) = +0.999930"]
    ok, why = identification(["a", "b"], [1.0, 1.0], [0.1, 0.1],
                             np.array([[1.0, 0.9999], [0.9999, 1.0]]))
    assert ok  # the limit itself is accepted
    # NaN correlations are unknown, not a failure; bounds by name or with the bound
    assert identification(["a", "b"], [1.0, 1.0], [0.1, 0.1], np.full((2, 2), np.nan))[0]
    assert identification(["a"], [1.0], [0.1], on_bound=["a"]) == (False, ["a: on a bound"])
    assert identification(["a"], [1e-13], [0.0], on_bound={"a": 0.0}) == (
        False, ["a = 1e-13 is on its bound 0"])


# ------------------------------------------------------------------ identified fits
def test_synthetic_fits_are_identified_and_recovered():
    ds = synthetic_run(12, sigma=5e-4, seed=21)
    f = fit_knight(ds)
    assert f["identified"].dtype == bool and f["identified"].dims == ("seed",)
    assert bool(f["identified"].all()) and bool(f["success"].all())
    np.testing.assert_array_equal(f["identified"].values,
                                  rule(f["value"].values, f["stderr"].values,
                                       f["correl"].values))
    pulls = (f["value"].values - np.array(list(TRUE.values()))) / f["stderr"].values
    assert np.all(np.abs(pulls) < 4.5)
    assert "identified" in f["identified"].attrs["long_name"]
    assert "identified" in f["success"].attrs["long_name"]


def test_identified_fits_are_lmfit_bit_for_bit():
    """fit_knight's numbers of identified fits are lmfit's own (same run, no rounding)."""
    ds = synthetic_run(5, sigma=3e-4, seed=22)
    f = fit_knight(ds, 1.0)
    t = ds["time"].values
    keep = t >= 1.0
    for k in range(ds.sizes["seed"]):
        assert bool(f["identified"][k]) and bool(f["success"][k])
        r = direct_knight(t[keep], ds["density"].values[k, keep])
        np.testing.assert_array_equal(f["value"].values[k],
                                      [r.params[p].value for p in PARAMS])
        np.testing.assert_array_equal(f["stderr"].values[k],
                                      [r.params[p].stderr for p in PARAMS])
        for i, p in enumerate(PARAMS):
            for j, q in enumerate(PARAMS):
                if i != j:
                    assert f["correl"].values[k, i, j] == r.params[p].correl[q]
        assert float(f["chisqr"][k]) == r.chisqr
        assert str(f["message"].values[k]) == r.message


def test_getting_started_scene_identifies_eq1_on_every_seed():
    scene = granlog.Scene.bundled("getting_started")
    ds = granlog.run(scene, progress=False)
    f = fit_knight(ds)
    assert bool(f["identified"].all()) and bool(f["success"].all()), f["message"].values
    np.testing.assert_array_equal(f["identified"].values,
                                  rule(f["value"].values, f["stderr"].values,
                                       f["correl"].values))
    s = ensemble_summary(f, ds)
    assert bool(s["mean_curve_identified"]) and bool(s["mean_curve_success"])
    assert int(s["n_success"]) == ds.sizes["seed"] == 4
    # and it is the physics of Eq. (1): rho rises over the run, tau inside the window
    tau = f["value"].sel(param="tau").values
    assert np.all((tau > 1.0) & (tau < float(ds["time"].max())))


# -------------------------------------------------------------- fits not identified
def test_quick_scene_converges_but_is_not_identified():
    """Issue 13: quick.toml gave success = True with G = 1695 +- 1.5e7, |correl| = 1."""
    ds = granlog.run(granlog.Scene.bundled("quick"), progress=False)
    f = fit_knight(ds)
    assert not f["identified"].any() and not f["success"].any()
    np.testing.assert_array_equal(rule(f["value"].values, f["stderr"].values,
                                       f["correl"].values), False)
    for k in range(ds.sizes["seed"]):
        msg = str(f["message"].values[k])
        assert msg.startswith("not identified: ") and "G: stderr " in msg
        assert "correl(G, tau) = " in msg and "(lmfit: Fit succeeded.)" in msg
        # lmfit converged: its numbers are kept, and they are lmfit's
        r = direct_knight(ds["time"].values, ds["density"].values[k])
        assert r.success
        np.testing.assert_array_equal(f["value"].values[k], [r.params[p].value for p in PARAMS])
        G, eG = float(f["value"][k].sel(param="G")), float(f["stderr"][k].sel(param="G"))
        assert eG > abs(G)
    # consumers use success fits only
    s = ensemble_summary(f, ds)
    assert int(s["n_success"]) == 0 and bool(s["mean_value"].isnull().all())
    assert not bool(s["mean_curve_success"]) and not bool(s["mean_curve_identified"])
    assert np.all(np.isfinite(s["mean_curve_value"].values))  # kept, flagged
    rows = fit_rows(f)
    assert all(r["success"] == "no (not identified)" and "±" in r["G"] for r in rows)
    assert "fits: 0 of 2 succeeded" in text_report(f, s, reports=False)
    with pytest.raises(granlog.FitError, match="not identified"):
        fit_knight(ds, errors="raise")


def test_a_correlation_of_one_alone_is_not_identified():
    # a straight line far from x = 0: slope and intercept move together (|C| -> 1) although
    # both standard errors are tiny; centred, the same line is identified
    rng = np.random.default_rng(23)
    noise = rng.normal(0.0, 1e-6, 50)
    far = np.linspace(1000.0, 1001.0, 50)
    r = fit_slice(LinearModel(), far, 2.0 + 3.0 * far + noise)
    assert not r.success and not r.identified
    assert abs(r.correl[0, 1]) > CORREL_MAX
    assert np.all(r.stderr < 1e-3 * np.abs(r.value))
    assert r.message.startswith("not identified: correl(slope, intercept) = ")
    assert "stderr" not in r.message
    centred = np.linspace(-0.5, 0.5, 50)
    c = fit_slice(LinearModel(), centred, 2.0 + 3.0 * centred + noise)
    assert c.success and c.identified and c.message == "Fit succeeded."


def test_a_parameter_on_its_bound_is_not_identified():
    rng = np.random.default_rng(24)
    x = np.linspace(-0.5, 0.5, 50)
    m = LinearModel()
    m.set_param_hint("slope", min=0.0)
    r = fit_slice(m, x, 2.0 - 3.0 * x + rng.normal(0.0, 1e-3, 50))  # wants slope < 0
    assert not r.success and not r.identified
    assert "slope = 0 is on its bound 0" in r.message
    assert r.value[0] == 0.0 and np.isfinite(r.value[1])  # lmfit's values, kept


def test_failed_fits_have_no_values_and_are_not_identified():
    ds = synthetic_run(3, seed=25)
    d = ds["density"].values.copy()
    d[1] = np.nan
    f = fit_knight(ds.copy(data={"density": d}))
    assert f["identified"].values.tolist() == [True, False, True]
    assert np.all(np.isnan(f["value"].values[1]))


def test_summary_and_mixed_ensembles_use_success_fits_only():
    ds = synthetic_run(6, seed=26)
    f = fit_knight(ds)
    flagged = f.copy(deep=True)
    flagged["success"][0] = False  # as a converged fit that is not identified: values kept
    flagged["identified"][0] = False
    s = ensemble_summary(flagged)
    v = f["value"].values[1:]
    np.testing.assert_allclose(s["mean_value"].values, v.mean(axis=0), rtol=1e-14)
    np.testing.assert_allclose(s["std_value"].values, v.std(axis=0, ddof=1), rtol=1e-12)
    assert int(s["n_success"]) == 5 and int(s["n_fits"]) == 6


def test_the_flag_survives_archives_and_dask(tmp_path):
    ds = granlog.run(granlog.Scene.bundled("quick"), progress=False)
    # Eq. (1) with tau = 10 on quick.toml's times (t to 1e4) is identified; with the
    # paper's tau = 806 those times cover too little of the law (|correl| -> 1)
    good = synthetic_run(2, sigma=1e-5, seed=27, times=ds["time"].values,
                         truth={**TRUE, "tau": 10.0})
    mixed = xr.concat([ds[["density"]], good.assign_coords(seed=[2, 3])], dim="seed")
    mixed.attrs["seeds"] = [0, 1, 2, 3]  # the provenance of the data (fit_knight checks it)
    f = fit_knight(mixed)
    assert f["identified"].values.tolist() == [False, False, True, True]
    lazy = fit_knight(mixed.chunk({"seed": 1})).compute()
    xr.testing.assert_equal(f["identified"], lazy["identified"])
    xr.testing.assert_equal(f["value"], lazy["value"])
    back = granlog.open_archive(granlog.to_netcdf(f, tmp_path / "f.nc"), kind="fit_knight")
    assert back["identified"].dtype == bool
    xr.testing.assert_identical(f, back)


def test_compare_laws_ranks_not_identified_fits_and_counts_them_flagged():
    ds = synthetic_run(3, sigma=1e-6, seed=28)
    res = granlog.compare_laws(ds, laws=["knight", "power"], window=[1, 6])
    order = ("window", "law", "seed")
    has = res["has_param"]
    value = res["value"].where(has).fillna(1.0).transpose(*order, "param").values
    stderr = res["stderr"].where(has).fillna(0.0).transpose(*order, "param").values
    correl = res["correl"].transpose(*order, "param", "param2").values
    ident = res["identified"].transpose(*order).values
    ran = np.isfinite(res["value"].sel(param="rho_inf")).transpose(*order).values
    on_bound = np.vectorize(lambda m: "on its bound" in str(m))(
        res["message"].transpose(*order).values)
    expect = rule(value, stderr, correl) & ~on_bound
    np.testing.assert_array_equal(ident[ran], expect[ran])
    np.testing.assert_array_equal(res["success"].transpose(*order).values, ident & ran)
    assert ident.any() and not ident.all()  # both kinds occur here
    # fits that are not identified are still ranked (finite AIC) and counted as flagged
    flagged = ~res["success"] & xr.DataArray(ran, dims=order)
    assert bool(res["ranked"].where(flagged, True).all())
    np.testing.assert_array_equal(res["n_flagged"].values,
                                  (~res["success"]).sum("seed").values)
