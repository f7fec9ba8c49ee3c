"""The engine: one plain scene in, its labelled Dataset out.

:func:`run_scene` is the whole path of a run without a sweep, in one place:

1. the start state (:func:`start_state`): the initial profiles of the scene, or the
   last state of an archive (``start_from``), with the archive's seeds, clock and mass;
2. the :class:`~granlog.solvers.base.Problem`: start profiles, output times relative
   to the origin and the parameters, handed to the registered solver;
3. the Dataset of the data contract (:func:`granlog.dataset.to_dataset`), labelled with
   absolute times when a run continues an archive.

The public :func:`granlog.run` calls this for a plain scene; each task of a sweep
calls it for its member and chunk of seeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from .archive import open_archive
from .dataset import to_dataset
from .errors import SceneError
from .initial import initial_profiles
from .progress import time_bar
from .scene import Scene
from .solvers.base import Problem, get_solver

__all__ = ["StartState", "start_state", "make_problem", "run_scene"]


@dataclass(frozen=True)
class StartState:
    """Where a run starts: seeds, profiles (n, L), absolute times (n,) and the mass.

    ``mass`` is None for a fresh start (the solver sums the profiles) and the archive's
    mass B when continuing, so that ``density`` continues bit for bit.
    """

    seeds: list[int]
    rho: np.ndarray
    t_start: np.ndarray
    mass: np.ndarray | None
    source: str | None = None


def start_state(scene: Scene) -> StartState:
    """The start state of ``scene`` (see :class:`StartState`).

    Raises
    ------
    SceneError
        ``start_from`` names an archive without a state to start from, or of another L.
    """
    if scene.start_from is None:
        return StartState(scene.seed_list, initial_profiles(scene), np.zeros(scene.n_seeds),
                          None)
    prev = open_archive(scene.start_from, kind="run")
    if "rho_last" not in prev:
        raise SceneError(
            f"start_from = {scene.start_from!r}: the archive holds no 'rho_last' state "
            f"(solver {prev.attrs.get('solver')!r}) to start from"
        )
    rho = np.ascontiguousarray(prev["rho_last"].values, dtype=np.float64)
    if rho.ndim != 2 or rho.shape[1] != scene.L:
        raise SceneError(
            f"start_from = {scene.start_from!r}: the archive has L = {rho.shape[-1]}, the "
            f"scene L = {scene.L}"
        )
    seeds = [int(s) for s in prev["seed"].values]
    return StartState(seeds, rho, prev["t_last"].values.astype(float), prev["mass"].values,
                      source=str(scene.start_from))


def make_problem(scene: Scene, start: StartState) -> tuple[Problem, np.ndarray]:
    """The solver's problem for ``scene`` from ``start``, and the output time labels.

    Without ``start_from`` the labels are the scene's output times (relative to the
    origin). With it, the clock goes on from the archive's ``t_last``: the outputs are
    the scene's times beyond ``t_last`` and their labels are those absolute times.
    """
    times = scene.output_times()
    if start.source is None:
        return Problem.from_scene(scene, start.rho, times, seeds=start.seeds), times
    if scene.origin == "gap":
        raise SceneError("start_from with origin = 'gap': a continued run keeps the "
                         "archive's clock; use origin = 'start'")
    if np.any(start.t_start != start.t_start[0]):
        raise SceneError(f"start_from = {start.source!r}: seeds end at different times")
    t0 = float(start.t_start[0])
    times = times[times > t0]
    if times.size == 0:
        raise SceneError(
            f"t_max = {scene.t_max:g} is not beyond the archive's last time {t0:g}"
        )
    problem = Problem.from_scene(scene, start.rho, times - t0, seeds=start.seeds,
                                 t_start=start.t_start, mass=start.mass)
    return problem, times


def run_scene(scene: Scene, *, progress: bool | None = None) -> xr.Dataset:
    """Run a plain scene (no sweep) and return its labelled Dataset.

    Parameters
    ----------
    scene : Scene
        What to run; a scene with a sweep is refused (use :func:`granlog.run`).
    progress : bool, optional
        Progress bar over model time (default: when standard error is a terminal;
        see :mod:`granlog.progress`).

    Returns
    -------
    xarray.Dataset
        dims (seed, time, z): the data contract of ``docs/archive.md``.
    """
    if scene.sweep:
        raise SceneError("run_scene runs one plain scene; a scene with a sweep runs "
                         "through granlog.run (or granlog.sweep.run_sweep)")
    start = start_state(scene)
    problem, labels = make_problem(scene, start)
    solver = get_solver(scene.solver)
    bar = time_bar(max(float(problem.times[-1]), 1.0), progress, f"granlog {scene.solver}")
    try:
        result = solver.solve(problem, None if bar is None else bar.update)
    finally:
        if bar is not None:
            bar.close()
    return to_dataset(result, scene, start.seeds, time=labels)
