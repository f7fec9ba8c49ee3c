"""A calibration as an lmfit :class:`~lmfit.model.ModelResult` (like :func:`granlog.model_result`).

:func:`calibration_result` rebuilds, from a calibration dataset (or its archive
reopened), the ``ModelResult`` lmfit returned: parameters with standard errors and
correlations, statistics, covariance, data and weights, and a Model whose function is
the calibration's model curve (the scene of ``calibrated_scene_toml`` through its
solver), so that ``fit_report()``, ``plot()``, ``eval()``, ``conf_interval()`` and
``eval_uncertainty()`` work; the last three run the solver again.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from ..errors import FitError, SceneError
from ..fit.interop import restore_statistics
from ..scene import Scene
from .core import _lmfit_model
from .curve import ModelCurve

__all__ = ["calibration_result"]


def _pairs(text: str) -> dict[str, str]:
    return dict(item.split("=", 1) for item in text.split())


def calibration_result(cal: xr.Dataset) -> Any:
    """One calibration as an :class:`lmfit.model.ModelResult`.

    Parameters
    ----------
    cal : xarray.Dataset
        The result of :func:`granlog.calibrate` (``granlog_kind = "calibration"``).

    Returns
    -------
    lmfit.model.ModelResult

    Raises
    ------
    SceneError
        ``cal`` is not a calibration.
    FitError
        The calibration has no values (it did not converge).
    """
    from lmfit.model import ModelResult

    if cal.attrs.get("granlog_kind") != "calibration":
        raise SceneError(f"calibration_result: a {cal.attrs.get('granlog_kind')!r} dataset, "
                         "expected a calibration (granlog.calibrate)")
    names = [str(p) for p in cal["param"].values]
    value = cal["value"].values.astype(np.float64)
    if not np.all(np.isfinite(value)):
        raise FitError(f"calibration_result: no values (it did not converge): "
                       f"{cal['message'].item()}")
    stderr = cal["stderr"].values.astype(np.float64)
    correl = cal["correl"].values.astype(np.float64)
    init = cal["init_value"].values.astype(np.float64)
    fixed = {k: float(v) for k, v in _pairs(str(cal.attrs.get("fixed", ""))).items()}
    box = {k: tuple(float(x) for x in v.strip("[]").split(","))
           for k, v in _pairs(str(cal.attrs["bounds"])).items()}
    t = cal["time"].values.astype(np.float64)
    y = cal["data"].values.astype(np.float64)
    weights = 1.0 / cal["sigma"].values if "sigma" in cal else None
    scene = Scene.from_toml(str(cal.attrs["calibrated_scene_toml"]))
    curve = ModelCurve(scene, t, {**fixed, **dict(zip(names, value.tolist(), strict=True))})
    start = dict(zip(names, init.tolist(), strict=True))
    model = _lmfit_model(curve, tuple(names), start, box)  # type: ignore[arg-type]
    init_params = model.guess(y, time=t)
    params = model.guess(y, time=t)
    for k, p in enumerate(names):
        params[p].set(value=value[k])
        params[p].init_value = init[k]
    res = ModelResult(model, init_params, data=y, weights=weights, method="leastsq",
                      fcn_kws={"time": t}, nan_policy=model.nan_policy)
    res.userargs = (y, weights)
    res.params = params
    res.init_values = dict(start)
    res.best_values = dict(zip(names, value.tolist(), strict=True))
    res.best_fit = cal["best_fit"].values.astype(np.float64)
    res.residual = (res.best_fit - y) * (1.0 if weights is None else weights)
    res.init_fit = None
    restore_statistics(res, cal, names, stderr, correl)
    return res
