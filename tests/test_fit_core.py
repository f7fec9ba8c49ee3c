"""granlog.fit.core.fit_along: the in-memory fast path is apply_ufunc's result, exactly."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import granlog.fit.core as core
from granlog.fit.compare import _model
from granlog.fit.models import KnightModel, knight

T = np.concatenate([[0.0], np.logspace(0, 6, 40)])


def _curves(n_seeds, rng):
    tau = 806.0 * np.exp(0.1 * rng.normal(size=n_seeds))
    y = knight(T[None, :], 0.99, 0.15, 0.23, tau[:, None])
    return y + 1e-4 * rng.normal(size=y.shape)


def _both(y, model, **kw):
    """fit_along through the fast path and through xarray.apply_ufunc."""
    fast = core.fit_along(y, model, **kw)
    core._FAST_EAGER = False
    try:
        slow = core.fit_along(y, model, **kw)
    finally:
        core._FAST_EAGER = True
    return fast, slow


def _run_like(rng):
    y = xr.DataArray(_curves(3, rng), dims=("seed", "time"),
                     coords={"seed": [4, 5, 6], "time": T,
                             "t_origin": ("seed", [1136.0, 1201.0, 1099.0]),
                             "L": 1024},
                     name="density", attrs={"units": "1"})
    return y


def test_a_run_like_input_gives_identical_fits():
    rng = np.random.default_rng(0)
    y = _run_like(rng)
    mask = y["time"].copy(data=y["time"].values >= 10.0)
    fast, slow = _both(y, _model("knight", restarts=1), dim="time", mask=mask,
                       endpoint=True)
    xr.testing.assert_identical(fast, slow)
    assert fast["value"].dims == ("seed", "param")
    assert float(fast["t_origin"][1]) == 1201.0


def test_the_fitted_dim_anywhere_and_two_other_dims():
    rng = np.random.default_rng(1)
    data = _curves(6, rng).reshape(2, 3, T.size).transpose(1, 2, 0)  # (seed, time, gamma)
    y = xr.DataArray(data, dims=("seed", "time", "gamma"),
                     coords={"seed": [0, 1, 2], "time": T, "gamma": [0.8, 1.2]})
    fast, slow = _both(y, KnightModel(nan_policy="omit"), dim="time")
    xr.testing.assert_identical(fast, slow)
    assert fast["value"].dims == ("seed", "gamma", "param")


def test_cases_left_to_apply_ufunc_agree_too():
    rng = np.random.default_rng(2)
    y = _run_like(rng)
    # a mask that varies per seed is not the fast path's case: the same numbers anyway
    keep = np.ones(y.shape, dtype=bool)
    keep[1, :5] = False
    mask = y.copy(data=keep)
    fast, slow = _both(y, KnightModel(nan_policy="omit"), dim="time", mask=mask)
    xr.testing.assert_identical(fast, slow)
    # an x on another index: apply_ufunc's exact join refuses on both paths
    x = xr.DataArray(T, dims="time", coords={"time": T + 1.0})
    with pytest.raises(ValueError):
        core.fit_along(y, KnightModel(nan_policy="omit"), dim="time", x=x)


def test_chunked_input_takes_the_dask_path_with_the_same_numbers():
    rng = np.random.default_rng(3)
    y = _run_like(rng)
    eager = core.fit_along(y, KnightModel(nan_policy="omit"), dim="time")
    lazy = core.fit_along(y.chunk({"seed": 1}), KnightModel(nan_policy="omit"), dim="time")
    assert lazy["value"].chunks is not None
    xr.testing.assert_identical(eager, lazy.compute())


@pytest.mark.parametrize("keep", [True, False])
def test_the_keep_attrs_option_is_followed_like_apply_ufunc(keep):
    y = _run_like(np.random.default_rng(4))
    with xr.set_options(keep_attrs=keep):
        fast, slow = _both(y, KnightModel(nan_policy="omit"), dim="time")
    xr.testing.assert_identical(fast, slow)
