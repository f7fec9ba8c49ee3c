"""Everything a calibration is asked, checked before any work (one-line SceneErrors).

:func:`check_request` turns the arguments of :func:`granlog.calibrate` into a
:class:`Request`: the measured curve (times, densities, weights), the scene to
evaluate (with the solver and its tolerance), the varied parameters with their
starting values and bounds, and the combinations no data can identify.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from ..errors import SceneError
from ..fields import RTOL_MIN
from ..scene import Scene
from .spec import (
    CALIBRATION_SOLVERS,
    DEFAULT_SOLVER,
    OBSERVATION_PARAMETERS,
    PARAMETERS,
    SCENE_PARAMETERS,
    field_bounds,
    map_D_bound,
    structural_degeneracies,
)

__all__ = ["Request", "check_request", "curve_arrays", "parse_vary", "ode_tolerance",
           "RTOL_FLOOR"]

FloatArray = npt.NDArray[np.float64]

#: Tightest relative tolerance the ode solver is given (the cost grows ~ rtol^(-1/4)).
RTOL_FLOOR = 1e-10
#: The ode tolerance is this fraction of the data's relative noise (or tighter).
NOISE_FRACTION = 1e-3


@dataclass(frozen=True)
class Request:
    """A checked calibration: what to fit, to what, with which model."""

    scene: Scene
    time: FloatArray
    density: FloatArray
    sigma: FloatArray | None
    vary: tuple[str, ...]
    values: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    structural: list[str] = field(default_factory=list)
    noise: float = math.nan


def parse_vary(vary: str | Sequence[str]) -> tuple[str, ...]:
    """The varied parameter names from ``"gamma,D"`` or a sequence, checked."""
    names = [v.strip() for v in vary.split(",")] if isinstance(vary, str) else list(vary)
    allowed = ", ".join(PARAMETERS)
    if not names or any(not isinstance(n, str) or not n for n in names):
        raise SceneError(f"vary = {vary!r}: give one or more of {allowed}")
    for n in names:
        if n not in PARAMETERS:
            raise SceneError(f"vary: {n!r} cannot be varied by a calibration: allowed "
                             f"{allowed}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SceneError(f"vary = {vary!r}: {', '.join(dup)} named twice")
    return tuple(names)


def curve_arrays(data: Any) -> tuple[FloatArray, FloatArray]:
    """``(time, density)`` of a measured curve: a DataArray over ``time``, or a Dataset
    with a ``density(time)`` variable; sorted by time, checked finite and distinct."""
    if isinstance(data, xr.Dataset):
        if "density" not in data:
            raise SceneError(f"data: the dataset has no 'density' variable (variables: "
                             f"{', '.join(map(str, data.data_vars)) or 'none'})")
        data = data["density"]
    if not isinstance(data, xr.DataArray):
        raise SceneError(f"data: expected an xarray DataArray density(time) or a Dataset "
                         f"with one, got {type(data).__name__}")
    if "time" not in data.dims:
        raise SceneError(f"data has no 'time' dimension (dims {tuple(map(str, data.dims))}): "
                         "give density(time)")
    if data.dims != ("time",):
        raise SceneError(f"data has dims {tuple(map(str, data.dims))}: give one curve "
                         "density(time) (select or average the other dimensions)")
    if "time" not in data.coords:
        raise SceneError("data has a 'time' dimension without a time coordinate: label it "
                         "(data.assign_coords(time=...))")
    t = np.asarray(data["time"].values, dtype=np.float64)
    y = np.asarray(data.values, dtype=np.float64)
    bad = ~np.isfinite(y)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise SceneError(f"data: {int(bad.sum())} non-finite density value(s) (first at time "
                         f"{t[k]:g}): drop them (data.dropna('time'))")
    if not np.all(np.isfinite(t)):
        raise SceneError("data: non-finite time values: every time must be a finite number")
    order = np.argsort(t, kind="stable")
    t, y = t[order], y[order]
    if np.any(np.diff(t) == 0):
        k = int(np.flatnonzero(np.diff(t) == 0)[0])
        raise SceneError(f"data: time {t[k]:g} appears twice: times must be distinct")
    return t, y


def _sigma(sigma: Any, t: FloatArray) -> FloatArray | None:
    if sigma is None:
        return None
    if isinstance(sigma, xr.DataArray) and sigma.ndim:
        if sigma.dims != ("time",) or "time" not in sigma.coords:
            raise SceneError(f"sigma has dims {tuple(map(str, sigma.dims))}: give a scalar or "
                             "a DataArray over the data's time")
        st = np.asarray(sigma["time"].values, dtype=np.float64)
        order = np.argsort(st, kind="stable")
        if st.size != t.size or not np.array_equal(st[order], t):
            raise SceneError("sigma: its time coordinate differs from the data's times")
        s = np.asarray(sigma.values, dtype=np.float64)[order]
    else:
        s = np.asarray(sigma, dtype=np.float64)
        if s.ndim == 0:
            s = np.full(t.shape, float(s))
        elif s.shape != t.shape:
            raise SceneError(f"sigma has shape {s.shape}: give a scalar or one value per "
                             f"data point ({t.size})")
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise SceneError("sigma: every value must be finite and > 0")
    return s


def _noise(y: FloatArray, sigma: FloatArray | None) -> float:
    """The data's noise: the smallest sigma, else a robust estimate from second
    differences (an upper estimate: a curved, noise-free curve counts as noisy)."""
    if sigma is not None:
        return float(np.min(sigma))
    if y.size < 5:
        return math.nan
    d2 = np.diff(y, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def ode_tolerance(scene: Scene, noise: float, scale: float) -> tuple[float, float]:
    """``(rtol, atol)`` for the adaptive solvers: the scene's, or tighter so that the
    model's error stays a :data:`NOISE_FRACTION` of the relative noise (not below
    :data:`RTOL_FLOOR`)."""
    rtol = float(scene.rtol)
    if math.isfinite(noise) and scale > 0:
        rtol = min(rtol, max(RTOL_FLOOR, RTOL_MIN, NOISE_FRACTION * noise / scale))
    atol = min(float(scene.atol), rtol * 1e-4)
    return rtol, atol


def _scene_for(scene: Any, solver: str | None, vary: tuple[str, ...]) -> Scene:
    if not isinstance(scene, Scene):
        raise SceneError(f"scene: expected a granlog.Scene, got {type(scene).__name__}")
    if scene.sweep:
        raise SceneError(f"scene has a sweep ({', '.join(scene.sweep)}): calibrate one "
                         "plain scene (drop the sweep)")
    if scene.start_from is not None:
        raise SceneError("scene has start_from: a calibration starts every evaluation from "
                         "the scene's initial state; leave start_from out")
    name = DEFAULT_SOLVER if solver is None else solver
    if name not in CALIBRATION_SOLVERS:
        raise SceneError(f"solver = {name!r}: a calibration evaluates with one of "
                         f"{', '.join(map(repr, CALIBRATION_SOLVERS))}")
    if scene.schedule and {"gamma", "D"} & set(vary):
        raise SceneError("scene has a schedule of gamma and D: a calibration cannot vary "
                         "gamma or D under it; drop the schedule or vary other parameters")
    if {"low", "high"} & set(vary) and not isinstance(scene.initial, str):
        raise SceneError("vary: low and high shape the uniform start, but the scene's "
                         "initial is an array; use initial = 'uniform'")
    try:
        return scene.replace(solver=name, profiles=False)
    except SceneError as exc:
        raise SceneError(f"scene with solver = {name!r}: {exc}") from None


def _number(what: str, name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SceneError(f"{what}: {name} = {value!r} is not a number") from None
    if not math.isfinite(v):
        raise SceneError(f"{what}: {name} = {value!r} is not finite")
    return v


def _keys(what: str, given: Mapping[str, Any] | None, vary: tuple[str, ...]) -> dict[str, Any]:
    if given is None:
        return {}
    if not isinstance(given, Mapping):
        raise SceneError(f"{what}: expected a mapping name -> value, got "
                         f"{type(given).__name__}")
    for k in given:
        if k not in vary:
            raise SceneError(f"{what}: {k!r} is not varied (vary = {', '.join(vary)})")
    return dict(given)


def check_request(data: Any, scene: Any, vary: str | Sequence[str] = ("gamma", "D"), *,
                  initial: Mapping[str, float] | None = None,
                  bounds: Mapping[str, tuple[float, float]] | None = None,
                  sigma: Any = None, solver: str | None = None) -> Request:
    """Check every argument of :func:`granlog.calibrate`; see there.

    Raises
    ------
    SceneError
        One line naming the argument, the value and what is allowed.
    """
    names = parse_vary(vary)
    t, y = curve_arrays(data)
    if t.size < len(names) + 1:
        raise SceneError(f"data: {t.size} point(s) for {len(names)} varied parameter(s): need "
                         f"at least {len(names) + 1}")
    if np.ptp(y) == 0:
        raise SceneError(f"data: all {y.size} densities equal {y[0]!r}: a constant curve "
                         "identifies no parameter")
    s = _sigma(sigma, t)
    sc = _scene_for(scene, solver, names)
    t_hi = float(np.max(scene.output_times()))
    if t[0] < 0 or t[-1] > t_hi:
        bad = t[0] if t[0] < 0 else t[-1]
        raise SceneError(f"data: time {bad:g} is outside the scene's time range [0, {t_hi:g}] "
                         "(times count from the scene's origin; raise t_max)")
    # starting values: the scene's fields, 1 for the observation, or initial=
    start = {k: float(getattr(sc, k)) for k in SCENE_PARAMETERS}
    start.update({k: 1.0 for k in OBSERVATION_PARAMETERS})
    for k, v in _keys("initial", initial, names).items():
        start[k] = _number("initial", k, v)
    changed = {k: start[k] for k in SCENE_PARAMETERS if k in names}
    try:
        sc = sc.replace(**changed)
    except SceneError as exc:
        raise SceneError(f"initial: the starting scene is invalid: {exc}") from None
    for k in OBSERVATION_PARAMETERS:
        if not start[k] > 0:
            raise SceneError(f"initial: {k} = {start[k]!r} is out of range: allowed > 0")
    # bounds: the fields' ranges (and the map's stability bound), or bounds=
    given = _keys("bounds", bounds, names)
    box: dict[str, tuple[float, float]] = {}
    for k in names:
        lo, hi = field_bounds(k)
        if k in given:
            b = given[k]
            if not isinstance(b, Sequence) or isinstance(b, str) or len(b) != 2:
                raise SceneError(f"bounds: {k} = {b!r}: give (min, max)")
            ulo = -math.inf if b[0] is None else float(b[0])
            uhi = math.inf if b[1] is None else float(b[1])
            if math.isnan(ulo) or math.isnan(uhi) or not ulo < uhi:
                raise SceneError(f"bounds: {k} = {tuple(b)!r}: need min < max")
            lo, hi = max(lo, ulo), min(hi, uhi)
            if not lo < hi:
                raise SceneError(f"bounds: {k} = {tuple(b)!r} lies outside the valid range "
                                 f"[{field_bounds(k)[0]:g}, {field_bounds(k)[1]:g}]")
        box[k] = (lo, hi)
    if sc.solver == "map" and "D" in names:
        g = box.get("gamma", (sc.gamma, sc.gamma))
        d_hi = map_D_bound(g[0], g[1], sc.mobility)
        user_hi = given.get("D", (None, None))[1]
        if user_hi is None or d_hi < float(user_hi):
            box["D"] = (box["D"][0], min(box["D"][1], d_hi))
    for k in names:
        lo, hi = box[k]
        if not lo <= start[k] <= hi:
            raise SceneError(f"bounds: {k} in [{lo:.6g}, {hi:.6g}] excludes the start "
                             f"{k} = {start[k]:.6g} (give initial= inside the bounds)")
    noise = _noise(y, s)
    if sc.solver != "map":
        rtol, atol = ode_tolerance(sc, noise, float(np.median(np.abs(y))))
        sc = sc.replace(rtol=rtol, atol=atol)
    return Request(scene=sc, time=t, density=y, sigma=s, vary=names, values=start,
                   bounds=box, structural=structural_degeneracies(names, sc.solver),
                   noise=noise)
