""":func:`calibrate`: the lattice model itself fitted to a measured relaxation curve.

The fit is the one of granlog's fit archives (:func:`granlog.fit.fit_along`, lmfit's
``leastsq``): the same statistics, the same rule for identified parameters
(:mod:`granlog.fit.identify`), the same layout. The model is
:class:`~granlog.calibration.curve.ModelCurve`, evaluated by the solver of the scene
(``ode`` unless told), and the combinations that no data can identify
(:func:`~granlog.calibration.spec.structural_degeneracies`) are flagged whatever the
covariance says.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from time import perf_counter
from typing import Any

import numpy as np
import xarray as xr

from ..cf import global_attrs, history_line
from ..errors import FitError
from ..fit.core import fit_along
from ..progress import task_bar
from ..scene import Scene
from .curve import FloatArray, ModelCurve
from .inputs import Request, check_request

__all__ = ["calibrate", "check_success", "MAX_NFEV_PER_PARAMETER", "FD_STEP"]

#: Evaluations allowed per varied parameter (+1): lmfit's leastsq stops there.
MAX_NFEV_PER_PARAMETER = 60
#: Relative finite-difference step of the Jacobian (lmfit/MINPACK ``epsfcn`` = step^2),
#: per solver: the ode's curve is smooth to its tolerance; the map's gap origin moves by
#: whole steps, so its step is larger.
FD_STEP = {"ode": 1e-4, "meanfield": 1e-5, "asymptotic": 1e-5, "map": 1e-2}


#: With sigma given, a fit whose chi-square has a p-value below this is called poor in
#: the message (success is about convergence and identification, not about the model).
POOR_FIT_P = 1e-6
#: A start on a finite bound is moved inside by this part of the range (the map's D
#: starts at its stability bound in most scenes: D = 1 at gamma <= e).
START_MARGIN = 0.02


def _lmfit_model(curve: ModelCurve, vary: tuple[str, ...], start: Mapping[str, float],
                 box: Mapping[str, tuple[float, float]]) -> Any:
    """An lmfit Model of the curve over ``time`` with the varied parameters, whose
    ``guess()`` gives the starting values and bounds."""
    import lmfit

    def func(time: FloatArray, **values: float) -> FloatArray:
        return curve.trial(**values)

    params = [inspect.Parameter("time", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    params += [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY) for n in vary]
    func.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    func.__name__ = "granlog_model"

    class CalibrationModel(lmfit.Model):
        def guess(self, data: Any, time: Any = None, **kws: Any) -> Any:
            p = self.make_params()
            for n in vary:
                lo, hi = box[n]
                v = _inside(start[n], lo, hi)
                p[n].set(value=v, min=lo, max=hi)
            return p

    return CalibrationModel(func, independent_vars=["time"])


def _scale_guess(shape: FloatArray, req: Request, fallback: float) -> float:
    """The least-squares density_scale for the curve ``shape`` (at density_scale 1)."""
    w2 = np.ones_like(shape) if req.sigma is None else req.sigma ** -2.0
    den = float(np.sum(w2 * shape * shape))
    s = float(np.sum(w2 * shape * req.density)) / den if den > 0 else fallback
    lo, hi = req.bounds["density_scale"]
    return _inside(s, lo, hi) if math.isfinite(s) and lo <= s <= hi else fallback


def _inside(v: float, lo: float, hi: float) -> float:
    """``v`` moved off a finite bound (by :data:`START_MARGIN`): lmfit's bound transform
    is flat on the bound, so a start there would hardly move."""
    span = hi - lo if math.isfinite(hi - lo) else max(1.0, abs(v))
    step = START_MARGIN * min(span, max(abs(v), 1e-300))
    if math.isfinite(hi) and v >= hi:
        v = hi - step
    if math.isfinite(lo) and v <= lo:
        v = lo + step
    return float(v)


def _attrs(req: Request, curve: ModelCurve, template: Scene, seconds: float,
           fd_step: float) -> dict[str, Any]:
    sc = req.scene
    fixed = {k: v for k, v in req.values.items() if k not in req.vary}
    attrs: dict[str, Any] = {
        **global_attrs("calibration", f"solver {sc.solver}, lmfit leastsq"),
        "vary": " ".join(req.vary),
        "params": " ".join(req.vary),
        "fixed": " ".join(f"{k}={v!r}" for k, v in fixed.items()),
        "bounds": " ".join(f"{k}=[{lo:.6g},{hi:.6g}]" for k, (lo, hi) in req.bounds.items()),
        "solver": sc.solver,
        "solver_rtol": float(sc.rtol) if sc.solver != "map" else "none",
        "solver_atol": float(sc.atol) if sc.solver != "map" else "none",
        "model": ("density_scale x mean over seeds of density(time_scale x time), "
                  f"solver {sc.solver!r}, L = {sc.L}, {sc.n_seeds} seed(s), origin "
                  f"{sc.origin!r}, mobility {sc.mobility!r}"),
        "method": ("lmfit Model.fit, leastsq (Levenberg-Marquardt, forward-difference "
                   f"Jacobian with relative step {fd_step:g})"
                   + (", weights 1/sigma" if req.sigma is not None else ", unweighted")
                   + "; stderr from the covariance scaled by redchi"),
        "structural": "; ".join(req.structural) or "none",
        "noise_estimate": float(req.noise) if math.isfinite(req.noise) else "none",
        "evaluations": int(curve.nev),
        "rejected_trials": int(curve.rejected),
        "solver_seconds": float(curve.seconds),
        "wall_seconds": float(seconds),
        "seconds_per_evaluation": float(curve.seconds / max(1, curve.nev)),
        "scene_toml": template.to_toml(),
        "calibrated_scene_toml": sc.to_toml(),
        "n_times": int(req.time.size),
        "t_min": float(req.time[0]),
        "t_max": float(req.time[-1]),
        "history": history_line(f"calibrate {', '.join(req.vary)} ({sc.solver})"),
    }
    return attrs


def calibrate(data: xr.DataArray | xr.Dataset, scene: Scene,
              vary: str | Sequence[str] = ("gamma", "D"), *,
              initial: Mapping[str, float] | None = None,
              bounds: Mapping[str, tuple[float, float]] | None = None,
              sigma: Any = None, solver: str | None = None,
              progress: bool | None = None) -> xr.Dataset:
    """Fit the lattice model to a measured relaxation curve ``density(time)``.

    The model curve is the mean over the scene's seeds of ``density`` at the data's
    times, ``density_scale x rho_bar(time_scale x t)``, computed by the solver at every
    trial of a Levenberg-Marquardt fit (lmfit ``leastsq``).

    Parameters
    ----------
    data : xarray.DataArray or xarray.Dataset
        Densities over a ``time`` dimension (with its coordinate), on the scene's time
        axis (counted from the origin when ``origin = "gap"``); or a Dataset with such
        a ``density`` variable. Finite values, distinct times within [0, t_max].
    scene : Scene
        The template: the fields not varied stay as they are (a plain scene: no
        sweep, no ``start_from``).
    vary : str or sequence of str
        Parameters to fit (``"gamma,D"`` or a tuple): scene fields ``gamma``, ``D``,
        ``low``, ``high``, ``meanfield_prefactor`` and the observation parameters
        ``density_scale`` (observed = density_scale x rho_bar) and ``time_scale``
        (model time = time_scale x observed time).
    initial : mapping, optional
        Starting values of varied parameters (default: the scene's fields, 1 for the
        observation parameters).
    bounds : mapping of name to (min, max), optional
        Bounds of varied parameters (``None`` for an open side), intersected with the
        fields' valid ranges; default: those ranges, and for ``D`` under the map the
        stability bound (its largest value over gamma's bounds when gamma varies too; a
        trial above the bound at its own gamma runs unchecked and is rejected if it
        leaves [0, 1]).
    sigma : float or xarray.DataArray over time, optional
        Standard deviations of the data: residuals are weighted by 1 / sigma. The
        standard errors are lmfit's, scaled by the reduced chi-square.
    solver : str, optional
        ``"ode"`` (default: Eq. (9), tolerance the scene's or tighter, a 1e-3 part of the
        data's relative noise, not below 1e-10), ``"map"`` (Eq. (10), the paper's
        numerics), ``"meanfield"`` or ``"asymptotic"``. Recorded in the result.
    progress : bool, optional
        A bar over evaluations (default: when standard error is a terminal).

    Returns
    -------
    xarray.Dataset
        ``granlog_kind = "calibration"``, the layout of the fit archives: coordinates
        ``param`` (the varied names) and ``param2``; ``value``, ``stderr``,
        ``init_value`` (param), ``correl`` (param, param2), ``chisqr``, ``redchi``,
        ``aic``, ``bic``, ``ndata``, ``nfev``, ``success``, ``identified``, ``message``,
        ``report`` (lmfit's fit report), ``t_first``, ``t_last``; and ``data``,
        ``best_fit``, ``residual`` (= data - best_fit) over ``time`` (``sigma`` when
        given). The attributes hold the scene (``scene_toml``; the one evaluated,
        with solver and tolerances: ``calibrated_scene_toml``), ``solver``,
        ``evaluations`` and time per evaluation. ``success`` is True only when lmfit
        converged and every varied parameter is identified; a combination that no data
        can identify (``D`` with ``time_scale`` under ``ode``, ...) is flagged from the
        structure of the model as well as from the covariance, with the reasons in
        ``message``.

    Raises
    ------
    SceneError
        Before any work, for bad inputs: no ``time`` dimension, non-finite data, times
        outside the scene's range, a parameter that cannot be varied, bounds that
        exclude the start, ...
    SolverError
        When the model fails at the starting values.

    Examples
    --------
    >>> scene = granlog.Scene(L=256, seeds=2, origin="gap", t_max=1e6)  # doctest: +SKIP
    >>> cal = granlog.calibrate(curve, scene, vary=("gamma", "D"))
    >>> cal["value"].sel(param="gamma"), cal["stderr"].sel(param="gamma")
    >>> print(cal["report"].item())
    """
    req = check_request(data, scene, vary, initial=initial, bounds=bounds, sigma=sigma,
                        solver=solver)
    nvary = len(req.vary)
    max_nfev = MAX_NFEV_PER_PARAMETER * (nvary + 1)
    bar = task_bar(max_nfev + 2, progress, "granlog calibrate", unit="evaluation")
    t0 = perf_counter()
    try:
        curve = ModelCurve(req.scene, req.time, req.values,
                           on_evaluation=None if bar is None else bar.update)
        start = {k: _inside(req.values[k], *req.bounds[k]) for k in req.vary}
        # the model must run at the start: else a SolverError
        first = curve.evaluate(**start)
        if "density_scale" in req.vary and "density_scale" not in (initial or {}):
            # linear in density_scale: start from its least-squares value at the start
            start["density_scale"] = _scale_guess(first / start["density_scale"], req,
                                                  start["density_scale"])
        model = _lmfit_model(curve, req.vary, start, req.bounds)
        fd_step = FD_STEP[req.scene.solver]
        fit_kws: dict[str, Any] = {"method": "leastsq", "max_nfev": max_nfev,
                                   "fit_kws": {"epsfcn": fd_step**2}}
        if req.sigma is not None:
            fit_kws["weights"] = 1.0 / req.sigma
        y = xr.DataArray(req.density, dims=("time",), coords={"time": req.time})
        out = fit_along(y, model, dim="time", fit_kws=fit_kws, errors="coerce")
        value = out["value"].values
        best: FloatArray | None = None
        if np.all(np.isfinite(value)):
            best = curve.evaluate(**dict(zip(req.vary, value.tolist(), strict=True)))
    finally:
        if bar is not None:
            bar.close()
    seconds = perf_counter() - t0
    out = out.rename({"x_first": "t_first", "x_last": "t_last"})
    out["t_first"].attrs.update(long_name="first time fitted", units="1")
    out["t_last"].attrs.update(long_name="last time fitted", units="1")
    if req.structural:
        out["identified"] = xr.zeros_like(out["identified"])
        out["success"] = xr.zeros_like(out["success"])
        out["message"] = out["message"].copy(data=np.array(
            "not identified (structure of the model): " + "; ".join(req.structural)
            + "; " + str(out["message"].item()), dtype=object))
    if req.sigma is not None and best is not None:
        from scipy.stats import chi2

        dof = req.time.size - nvary
        p_value = float(chi2.sf(float(out["chisqr"]), dof)) if dof > 0 else 1.0
        if p_value < POOR_FIT_P:
            note = (f"; a poor fit for the given sigma: redchi = {float(out['redchi']):.3g} "
                    f"(chi-square p = {p_value:.2g}): a local minimum (with origin = 'gap' "
                    "the model jumps where the origin moves to another transient) or a model "
                    "that does not describe the data")
            out["message"] = out["message"].copy(
                data=np.array(str(out["message"].item()) + note, dtype=object))
    if curve.rejected and best is not None:
        note = (f"; {curve.rejected} trial(s) rejected (the model failed there, e.g. the map "
                "above its stability bound)")
        out["message"] = out["message"].copy(
            data=np.array(str(out["message"].item()) + note, dtype=object))
    template = getattr(scene, "solver", None)
    if solver is None and template is not None and template != req.scene.solver:
        note = (f"; evaluated with the {req.scene.solver} (calibrate's default), not the "
                f"scene's {template}: the levels differ (with origin = 'gap' even in where "
                f"the clock starts), so pass solver={template!r} (--solver {template}) for "
                f"data made by the {template}")
        out["message"] = out["message"].copy(
            data=np.array(str(out["message"].item()) + note, dtype=object))
    out = out.assign_coords(time=("time", req.time))
    out["time"].attrs.update(long_name="observed time (from the scene's origin)", units="1")
    nan = np.full(req.time.shape, np.nan)
    fit_curve = nan if best is None else best
    out["data"] = ("time", req.density, {"long_name": "measured density", "units": "1"})
    out["best_fit"] = ("time", fit_curve, {
        "long_name": "model at the best fit: density_scale x mean over seeds of density "
                     "(time_scale x time)", "units": "1"})
    out["residual"] = ("time", req.density - fit_curve, {
        "long_name": "data - best_fit (unweighted)", "units": "1"})
    if req.sigma is not None:
        out["sigma"] = ("time", req.sigma, {"long_name": "standard deviation of the data "
                                                         "(weights 1/sigma)", "units": "1"})
    out.attrs = _attrs(req, curve, scene, seconds, FD_STEP[req.scene.solver])
    return out


def check_success(cal: xr.Dataset) -> None:
    """Raise :class:`FitError` with the message when a calibration did not succeed."""
    if not bool(cal["success"]):
        raise FitError(f"calibration of {cal.attrs.get('vary')}: {cal['message'].item()}")

