"""granlog.calibrate: recovery of known parameters, honest errors, flags, bad inputs.

The synthetic curves are made by granlog.run (the engine, the Dataset path), the
calibration evaluates the model through the solver protocol: recovery checks the one
against the other, with Gaussian noise of known sigma.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import granlog
from granlog.calibration import core as cal_core
from granlog.errors import SceneError

NOISE = 1e-4


def _curve(scene, times, *, density_scale=1.0, time_scale=1.0, noise=NOISE, seed=0, **truth):
    """density_scale x mean over seeds of granlog.run's density at time_scale x times,
    labelled with the observed times, plus Gaussian noise."""
    times = np.asarray(times, dtype=float)
    run = granlog.run(scene.replace(times=list(time_scale * times), **truth), progress=False)
    y = density_scale * run["density"].mean("seed").values
    y = y + noise * np.random.default_rng(seed).normal(size=y.shape)
    return xr.DataArray(y, dims="time", coords={"time": times}, name="density")


def _within(cal, truth, k=3.0):
    for p, v in truth.items():
        val = float(cal["value"].sel(param=p))
        err = float(cal["stderr"].sel(param=p))
        assert np.isfinite(err) and err > 0, (p, err)
        assert abs(val - v) <= k * err, f"{p} = {val} +- {err}, truth {v}"


TIMES = np.unique(np.round(np.geomspace(1, 2e4, 30)))


@pytest.mark.parametrize("solver", ["ode", "map"])
def test_recovers_gamma_and_D(solver):
    scene = granlog.Scene(L=64, gamma=1.0, D=1.0, seeds=2, t_max=1e5, solver=solver)
    data = _curve(scene, TIMES, gamma=0.8, D=0.6)
    cal = granlog.calibrate(data, scene, vary=("gamma", "D"), sigma=NOISE, solver=solver,
                            progress=False)
    assert bool(cal["success"]) and bool(cal["identified"]), cal["message"].item()
    assert cal.attrs["solver"] == solver
    _within(cal, {"gamma": 0.8, "D": 0.6})
    # the layout of the fit archives
    assert list(cal["param"].values) == ["gamma", "D"]
    assert cal["correl"].dims == ("param", "param2")
    for name in ("chisqr", "redchi", "aic", "bic", "nfev", "message", "report"):
        assert cal[name].ndim == 0
    assert "[[Variables]]" in cal["report"].item()
    np.testing.assert_allclose(cal["residual"], cal["data"] - cal["best_fit"])
    assert cal.attrs["evaluations"] >= int(cal["nfev"])
    # best_fit is the model at the values: a plain run at those values reproduces it
    best = dict(zip(["gamma", "D"], cal["value"].values.tolist(), strict=True))
    again = _curve(scene, TIMES, noise=0.0, **best)
    np.testing.assert_allclose(cal["best_fit"], again, rtol=0, atol=1e-6)


def test_recovers_gamma_density_scale_time_scale_map():
    scene = granlog.Scene(L=64, gamma=1.0, D=1.0, seeds=2, t_max=1e5, solver="map")
    data = _curve(scene, TIMES, density_scale=0.64, time_scale=2.0, gamma=0.8)
    cal = granlog.calibrate(data, scene, vary="gamma,density_scale,time_scale",
                            sigma=NOISE, solver="map", progress=False)
    assert bool(cal["success"]), cal["message"].item()
    _within(cal, {"gamma": 0.8, "density_scale": 0.64, "time_scale": 2.0})


@pytest.mark.slow
def test_recovers_gamma_density_scale_time_scale_ode():
    scene = granlog.Scene(L=64, gamma=1.0, D=1.0, seeds=2, t_max=1e5, solver="ode")
    data = _curve(scene, TIMES, density_scale=0.64, time_scale=2.0, gamma=0.8)
    cal = granlog.calibrate(data, scene, vary=("gamma", "density_scale", "time_scale"),
                            sigma=NOISE, progress=False)
    assert bool(cal["success"]), cal["message"].item()
    _within(cal, {"gamma": 0.8, "density_scale": 0.64, "time_scale": 2.0})


def _scatter(scene, solver, truth, draws=20, times=TIMES):
    clean = _curve(scene, times, noise=0.0, **truth)
    rng = np.random.default_rng(12345)
    values, errors = [], []
    for _ in range(draws):
        data = clean + NOISE * rng.normal(size=clean.shape)
        cal = granlog.calibrate(data, scene, vary=tuple(truth), sigma=NOISE, solver=solver,
                                progress=False)
        assert bool(cal["success"]), cal["message"].item()
        values.append(cal["value"].values)
        errors.append(cal["stderr"].values)
    values, errors = np.array(values), np.array(errors)
    scatter = values.std(axis=0, ddof=1)
    reported = np.sqrt(np.mean(errors**2, axis=0))
    ratio = scatter / reported
    assert np.all((ratio > 0.5) & (ratio < 2.0)), dict(zip(truth, ratio, strict=True))
    # and the mean of the estimates is unbiased within its own standard error (3 x)
    bias = np.abs(values.mean(axis=0) - np.array(list(truth.values())))
    assert np.all(bias <= 3 * scatter / np.sqrt(draws) + 1e-12), bias


def test_scatter_matches_stderr_map_small():
    """20 noise draws: the scatter of the estimates is the reported stderr within 2x."""
    scene = granlog.Scene(L=16, gamma=1.0, D=1.0, seeds=1, t_max=1e4, solver="map")
    _scatter(scene, "map", {"gamma": 0.8, "D": 0.6},
             times=np.unique(np.round(np.geomspace(1, 5e3, 25))))


@pytest.mark.slow
def test_scatter_matches_stderr_ode():
    scene = granlog.Scene(L=64, gamma=1.0, D=1.0, seeds=2, t_max=1e5, solver="ode")
    _scatter(scene, "ode", {"gamma": 0.8, "D": 0.6})


@pytest.mark.slow
def test_scatter_matches_stderr_map():
    scene = granlog.Scene(L=64, gamma=1.0, D=1.0, seeds=2, t_max=1e5, solver="map")
    _scatter(scene, "map", {"gamma": 0.8, "D": 0.6})


# ------------------------------------------------------------------ not identified
def test_D_with_time_scale_under_ode_is_flagged():
    scene = granlog.Scene(L=32, gamma=1.0, D=1.0, seeds=1, t_max=1e4, solver="ode")
    times = np.unique(np.round(np.geomspace(1, 5e3, 20)))
    data = _curve(scene, times, D=0.6)
    cal = granlog.calibrate(data, scene, vary=("D", "time_scale"), sigma=NOISE,
                            progress=False)
    assert not bool(cal["success"]) and not bool(cal["identified"])
    msg = cal["message"].item()
    assert "D t" in msg and "time_scale" in msg
    assert "D t" in cal.attrs["structural"]
    # the covariance says it too: only the product is fixed
    c = float(cal["correl"].sel(param="D", param2="time_scale"))
    assert not np.isfinite(c) or abs(c) > 0.999
    # ... and the product is right
    prod = float(cal["value"].sel(param="D") * cal["value"].sel(param="time_scale"))
    assert prod == pytest.approx(0.6, rel=1e-2)


def test_unconstrained_parameter_is_flagged_from_the_covariance():
    """meanfield_prefactor does nothing under the map: structurally flagged, and the
    fit itself finds no error bar for it."""
    scene = granlog.Scene(L=16, gamma=1.0, D=1.0, seeds=1, t_max=1e4, solver="map")
    times = np.unique(np.round(np.geomspace(1, 5e3, 20)))
    data = _curve(scene, times, gamma=0.8)
    cal = granlog.calibrate(data, scene, vary=("gamma", "meanfield_prefactor"),
                            sigma=NOISE, solver="map", progress=False)
    assert not bool(cal["success"]) and not bool(cal["identified"])
    assert "meanfield_prefactor has no effect" in cal["message"].item()
    assert "singular covariance" in cal["message"].item() or "meanfield_prefactor:" in \
        cal["message"].item()


def test_covariance_alone_flags_a_valley(monkeypatch):
    """With the structural rule switched off, the fit's covariance still flags D with
    time_scale under the ode (granlog.fit.identify)."""
    monkeypatch.setattr("granlog.calibration.inputs.structural_degeneracies",
                        lambda vary, solver: [])
    scene = granlog.Scene(L=32, gamma=1.0, D=1.0, seeds=1, t_max=1e4, solver="ode")
    times = np.unique(np.round(np.geomspace(1, 5e3, 20)))
    data = _curve(scene, times, D=0.6)
    cal = granlog.calibrate(data, scene, vary=("D", "time_scale"), sigma=NOISE,
                            progress=False)
    assert cal.attrs["structural"] == "none"
    assert not bool(cal["identified"]) and not bool(cal["success"])
    assert "not identified" in cal["message"].item()


# ------------------------------------------------------------------ archive
def test_archive_round_trip(tmp_path):
    scene = granlog.Scene(L=16, gamma=1.0, D=1.0, seeds=1, t_max=1e4, solver="map")
    times = np.unique(np.round(np.geomspace(1, 5e3, 20)))
    data = _curve(scene, times, gamma=0.8, D=0.6)
    cal = granlog.calibrate(data, scene, sigma=NOISE, solver="map", progress=False)
    path = granlog.to_netcdf(cal, tmp_path / "cal.nc")
    back = granlog.open_archive(path, kind="calibration")
    xr.testing.assert_identical(back.drop_vars(["message", "report"]),
                                cal.drop_vars(["message", "report"]))
    assert back["report"].item() == cal["report"].item()
    assert granlog.Scene.from_toml(back.attrs["scene_toml"]) == scene


# ------------------------------------------------------------------ bad inputs
@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if the model is evaluated (bad inputs must be refused before)."""
    def boom(*a, **k):
        raise AssertionError("the model was evaluated")
    monkeypatch.setattr(cal_core, "ModelCurve", boom)


SCENE = granlog.Scene(L=16, seeds=1, t_max=1e4, solver="map")
GOOD = xr.DataArray(np.linspace(0.5, 0.8, 10), dims="time",
                    coords={"time": np.geomspace(1, 1e3, 10)})


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"data": xr.DataArray(np.ones(5), dims="x")}, "no 'time' dimension"),
    ({"data": GOOD.where(GOOD.time != GOOD.time[3])}, "non-finite"),
    ({"data": GOOD.assign_coords(time=GOOD.time * 1e3)}, "outside the scene's time range"),
    ({"data": GOOD.assign_coords(time=GOOD.time - 5)}, "outside the scene's time range"),
    ({"vary": ("gamma", "L")}, "'L' cannot be varied"),
    ({"vary": ("gamma", "bogus")}, "'bogus' cannot be varied"),
    ({"vary": ("gamma", "gamma")}, "named twice"),
    ({"vary": ()}, "give one or more"),
    ({"bounds": {"gamma": (2.0, 3.0)}}, "excludes the start"),
    ({"bounds": {"gamma": (3.0, 2.0)}}, "min < max"),
    ({"bounds": {"low": (0.5, 0.9)}}, "not varied"),
    ({"initial": {"D": 2.0}, "solver": "map"}, "stability bound"),
    ({"initial": {"density_scale": 1.0}}, "not varied"),
    ({"solver": "auto"}, "one of"),
    ({"sigma": -1.0}, "sigma"),
    ({"sigma": np.ones(3)}, "sigma has shape"),
    ({"data": xr.Dataset({"rho": GOOD})}, "no 'density' variable"),
    ({"data": GOOD.expand_dims(seed=2)}, "give one curve"),
    ({"data": GOOD[:2]}, "need at least 3"),
    ({"scene": SCENE.replace(sweep={"gamma": [1.0, 2.0]})}, "sweep"),
    ({"scene": SCENE.replace(initial=[0.5] * 16), "vary": ("low",)}, "uniform"),
    ({"data": GOOD * 0 + 0.5}, "constant"),
])
def test_bad_inputs_raise_one_line_before_work(no_work, kwargs, match):
    args = {"data": GOOD, "scene": SCENE, "vary": ("gamma", "D")} | kwargs
    data, scene, vary = args.pop("data"), args.pop("scene"), args.pop("vary")
    with pytest.raises(SceneError, match=match) as info:
        granlog.calibrate(data, scene, vary, progress=False, **args)
    assert "\n" not in str(info.value)


def test_a_start_on_a_bound_moves_inside():
    assert cal_core._inside(1.0, 0.0, 1.0) == pytest.approx(1.0 - cal_core.START_MARGIN)
    assert cal_core._inside(0.5, 0.0, 1.0) == 0.5


def test_calibration_result_is_lmfits(tmp_path):
    from granlog.calibration.interop import calibration_result

    scene = granlog.Scene(L=16, gamma=1.0, D=1.0, seeds=1, t_max=1e4, solver="map")
    times = np.unique(np.round(np.geomspace(1, 5e3, 20)))
    cal = granlog.calibrate(_curve(scene, times, gamma=0.8, D=0.6), scene, sigma=NOISE,
                            solver="map", progress=False)
    back = granlog.open_archive(granlog.to_netcdf(cal, tmp_path / "c.nc"))
    res = granlog.calibration_result(back)
    assert res is not None and calibration_result is granlog.calibration_result
    assert res.params["gamma"].value == float(cal["value"].sel(param="gamma"))
    assert res.params["D"].stderr == float(cal["stderr"].sel(param="D"))
    assert res.chisqr == pytest.approx(float(np.sum((res.residual) ** 2)), rel=1e-9)
    text = res.fit_report()
    assert "gamma" in text and "+/-" in text
    # eval runs the model again: the best fit comes back
    again = res.eval(res.params, time=times)
    np.testing.assert_allclose(again, cal["best_fit"].values, rtol=0, atol=1e-12)


def test_a_failing_trial_is_rejected_not_fatal(monkeypatch):
    """A trial where the solver fails or returns NaN gets a huge residual and is counted."""
    from granlog.calibration.curve import ModelCurve

    scene = granlog.Scene(L=16, seeds=1, t_max=1e3, solver="map")
    fixed = {"gamma": 1.0, "D": 0.5, "low": 0.0, "high": 1.0, "meanfield_prefactor": 1.0,
             "density_scale": 1.0, "time_scale": 1.0}
    curve = ModelCurve(scene, np.array([1.0, 10.0, 100.0]), fixed)
    ok = curve.trial()
    assert np.all(np.isfinite(ok)) and curve.rejected == 0
    # above the stability bound the map runs unchecked and leaves [0, 1]
    bad = curve.trial(gamma=1.0, D=1.9)
    assert np.all(bad == 1e6) and curve.rejected == 1
    nan = curve.trial(density_scale=float("nan"))
    assert np.all(nan == 1e6) and curve.rejected == 2


def test_the_message_says_when_the_scenes_solver_was_replaced():
    """calibrate evaluates with the ode by default; a map scene's message says so, and an
    explicit solver (the scene's own) says nothing."""
    scene = granlog.Scene(L=16, gamma=1.0, D=1.0, seeds=1, t_max=2e4, solver="map")
    data = _curve(scene, TIMES[::3], noise=0.0)
    by_default = granlog.calibrate(data, scene, vary=("gamma",), progress=False)
    assert by_default.attrs["solver"] == "ode"
    assert "not the scene's map" in by_default["message"].item()
    assert "solver='map'" in by_default["message"].item()
    asked = granlog.calibrate(data, scene, vary=("gamma",), solver="map", progress=False)
    assert "not the scene's" not in asked["message"].item()
    same = granlog.calibrate(data, scene.replace(solver="ode"), vary=("gamma",),
                             progress=False)
    assert "not the scene's" not in same["message"].item()
