"""The model curve of a calibration: mean density over the seeds at the data's times.

:class:`ModelCurve` evaluates the model many times, cheaply: the scene is validated
and its start state built once; each evaluation changes the parameters of one
resolved :class:`~granlog.solvers.base.Problem` and hands it to the solver (all seeds
in one call, the compiled kernels reused), without building a Dataset. The curve at
observed times ``t`` is

.. math:: y(t) = s_\\rho\\, \\bar\\rho(s_t\\, t),

with ``s_rho = density_scale``, ``s_t = time_scale`` and rho-bar the mean over the
scene's seeds of ``density``. The map counts whole steps: at a model time that is not
an integer its curve is interpolated linearly between the two neighbouring steps
(density changes by ~1e-4 per step at most after the origin, so the interpolation is
far below any measured noise, and the curve stays continuous in ``time_scale``).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import SolverError, UnstableRunError
from ..initial import initial_profiles, uniform_profile
from ..mobility import stability_bound
from ..scene import Scene
from ..solvers.base import Problem, get_solver

__all__ = ["ModelCurve", "FloatArray"]

FloatArray = npt.NDArray[np.float64]

#: Evaluations kept (lmfit evaluates the best point again at the end).
_CACHE = 16


class ModelCurve:
    """The calibration model: parameters in, the observed curve out.

    Parameters
    ----------
    scene : Scene
        The template (plain: no sweep, no ``start_from``), with the solver to use.
    times : ndarray, shape (T,)
        Observed times (sorted, >= 0).
    fixed : mapping
        Values of every parameter of :data:`~granlog.calibration.spec.PARAMETERS`
        (the varied ones are overridden at each call).
    on_evaluation : callable, optional
        Called after every solver run (for progress).

    Attributes
    ----------
    nev : int
        Solver runs so far (cached repeats not counted).
    rejected : int
        Trials the model could not evaluate (the map left [0, 1] above its stability
        bound, or the solver failed): their residual is made huge so that the optimiser
        steps back.
    seconds : float
        Time spent in the solver.
    """

    def __init__(self, scene: Scene, times: FloatArray, fixed: Mapping[str, float], *,
                 on_evaluation: Callable[[], Any] | None = None) -> None:
        self.scene = scene
        self.times = np.asarray(times, dtype=np.float64)
        self.fixed = dict(fixed)
        self.solver = get_solver(scene.solver)
        self.rho0 = initial_profiles(scene)
        self.base = Problem.from_scene(scene, self.rho0, self.times, seeds=scene.seed_list)
        self.on_evaluation = on_evaluation
        self.nev = 0
        self.rejected = 0
        self.seconds = 0.0
        self._cache: OrderedDict[tuple[float, ...], FloatArray] = OrderedDict()

    def __deepcopy__(self, memo: dict[int, Any]) -> ModelCurve:
        # lmfit and the fit helpers copy their Model: the copy shares this curve (its
        # counters, cache and progress bar), never a second solver state
        return self

    def _profiles(self, low: float, high: float) -> FloatArray:
        if low == self.scene.low and high == self.scene.high:
            return self.rho0
        return np.ascontiguousarray(np.stack(
            [uniform_profile(s, self.scene.L, low, high) for s in self.scene.seed_list]))

    def _model_times(self, time_scale: float) -> tuple[FloatArray, FloatArray | None]:
        """Times to ask the solver for, and for the map the interpolation weights."""
        tm = time_scale * self.times
        if self.scene.solver != "map":
            return tm, None
        if np.all(tm == np.round(tm)):
            return np.round(tm), None
        return np.unique(np.concatenate([np.floor(tm), np.floor(tm) + 1.0])), tm

    def evaluate(self, **values: float) -> FloatArray:
        """The observed curve (T,) at ``values`` (every parameter not given is fixed).

        Raises
        ------
        SolverError
            When the solver fails (the caller decides whether that rejects a trial).
        """
        p = {**self.fixed, **values}
        key = tuple(float(p[k]) for k in sorted(p))
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit.copy()
        gamma, D = float(p["gamma"]), float(p["D"])
        tm, interp = self._model_times(float(p["time_scale"]))
        check = True
        if self.scene.solver == "map":
            # above the stability bound the map runs unchecked: it stops if it leaves [0, 1]
            check = not (D > stability_bound(gamma, self.scene.mobility))
        problem = self.base.with_options(
            rho0=self._profiles(float(p["low"]), float(p["high"])), times=tm, gamma=gamma,
            D=D, meanfield_prefactor=float(p["meanfield_prefactor"]), check=check)
        t0 = time.perf_counter()
        try:
            res = self.solver.solve(problem, None)
        finally:
            self.nev += 1
            self.seconds += time.perf_counter() - t0
            if self.on_evaluation is not None:
                self.on_evaluation()
        mean = np.mean(np.asarray(res.density, dtype=np.float64), axis=0)
        if interp is not None:
            mean = np.interp(interp, tm, mean)
        out = float(p["density_scale"]) * mean
        self._cache[key] = out
        if len(self._cache) > _CACHE:
            self._cache.popitem(last=False)
        return out.copy()

    def trial(self, **values: float) -> FloatArray:
        """:meth:`evaluate`, with a failed evaluation rejected (a huge, finite curve).

        A trial point of the optimiser where the model fails (the map unstable above
        its bound, no gap origin, the ode out of steps, a non-finite curve) is no fit:
        its residual is made 1e6 in density units so that the optimiser steps back.
        """
        try:
            out = self.evaluate(**values)
        except (UnstableRunError, SolverError):
            out = None
        if out is None or not np.all(np.isfinite(out)):
            self.rejected += 1
            return np.full(self.times.shape, 1e6)
        return out
