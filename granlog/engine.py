"""The engine: one plain scene in, its labelled Dataset out.

:func:`run_scene` is the whole path of a run without a sweep, in one place:

1. the start state (:func:`start_state`): the initial profiles of the scene, or the
   last state of an archive (``start_from``), with the archive's seeds, clock and mass;
2. the :class:`~granlog.solvers.base.Problem`: start profiles, output times relative
   to the origin and the parameters, handed to the registered solver;
3. the Dataset of the data contract (:func:`granlog.dataset.to_dataset`), labelled with
   absolute times when a run continues an archive; with a ``schedule``, the values in
   force at the output times and the breakpoints (:func:`schedule_variables`).

The public :func:`granlog.run` calls this for a plain scene; each task of a sweep
calls it for its member and chunk of seeds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from .archive import open_archive
from .dataset import to_dataset
from .errors import SceneError
from .fields import FIELDS_BY_NAME
from .initial import initial_profiles
from .progress import time_bar
from .scene import Scene
from .solvers.base import Problem, SolverResult, get_solver

__all__ = ["StartState", "start_state", "make_problem", "run_scene", "schedule_variables"]


#: Fields a continued run takes from the archive it continues, not from its scene.
CONTINUED_FIELDS = ("seeds", "initial", "low", "high")


@dataclass(frozen=True)
class StartState:
    """Where a run starts: seeds, profiles (n, L), absolute times (n,) and the mass.

    ``mass`` is None for a fresh start (the solver sums the profiles) and the archive's
    mass B when continuing, so that ``density`` continues bit for bit. ``used`` holds
    the fields a continued run took from the archive (:data:`CONTINUED_FIELDS`), so that
    the new archive records what was really used.
    """

    seeds: list[int]
    rho: np.ndarray
    t_start: np.ndarray
    mass: np.ndarray | None
    source: str | None = None
    used: dict[str, Any] = field(default_factory=dict)


def _archive_fields(prev: xr.Dataset) -> dict[str, Any]:
    """The continued fields as the archive's run used them (its scene, else its attrs)."""
    try:
        old = Scene.from_toml(str(prev.attrs["scene_toml"])).to_dict()
    except (KeyError, SceneError):
        old = {k: prev.attrs.get(k) for k in ("low", "high")}
        old["initial"] = "uniform"
    used = {k: old.get(k) for k in ("initial", "low", "high")}
    used["seeds"] = [int(s) for s in prev["seed"].values]
    return used


def _check_continued_fields(scene: Scene, used: dict[str, Any]) -> None:
    """A field set in the scene must agree with the archive it continues."""
    for name in CONTINUED_FIELDS:
        mine = getattr(scene, name)
        default = FIELDS_BY_NAME[name].default
        theirs = used.get(name)
        if name == "seeds":
            same = scene.seed_list == theirs or mine == default
        elif name == "initial":
            same = isinstance(mine, str)
        else:
            same = mine == default or theirs is None or mine == theirs
        if not same:
            mine_text = "an array" if name == "initial" else repr(mine)
            raise SceneError(
                f"start_from = {scene.start_from!r}: {name} = {mine_text} conflicts with "
                f"the archive ({name} = {theirs!r}): a continued run starts from the "
                f"archive's last state, with its seeds; leave {name} out"
            )


def start_state(scene: Scene) -> StartState:
    """The start state of ``scene`` (see :class:`StartState`).

    Raises
    ------
    SceneError
        ``start_from`` names a sweep archive, an archive without a state to start from
        (``rho_last``, ``t_last``) or of another L, or the scene sets seeds, initial,
        low or high differently from the archive.
    """
    if scene.start_from is None:
        return StartState(scene.seed_list, initial_profiles(scene), np.zeros(scene.n_seeds),
                          None)
    prev = open_archive(scene.start_from, kind="run")
    where = f"start_from = {scene.start_from!r}"
    if str(prev.attrs.get("sweep_dims", "")).strip():
        raise SceneError(f"{where}: a sweep archive (dims {prev.attrs['sweep_dims']}); "
                         "continue one member: select it and write it as its own archive")
    for name in ("rho_last", "t_last"):
        if name not in prev:
            raise SceneError(
                f"{where}: the archive holds no {name!r} (solver "
                f"{prev.attrs.get('solver')!r}), so there is no state to start from"
            )
    rho = np.ascontiguousarray(prev["rho_last"].values, dtype=np.float64)
    if rho.ndim != 2 or rho.shape[1] != scene.L:
        raise SceneError(
            f"{where}: the archive has L = {rho.shape[-1]}, the scene L = {scene.L}"
        )
    used = _archive_fields(prev)
    _check_continued_fields(scene, used)
    return StartState(used["seeds"], rho, prev["t_last"].values.astype(float),
                      prev["mass"].values, source=str(scene.start_from), used=used)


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
    # the hybrid runs the map only before t_switch (a time label of the output axis)
    on_map = scene.map_clock and (scene.solver != "hybrid" or scene.t_switch > t0)
    if on_map and t0 != round(t0):
        what = ("the map counts whole steps" if scene.solver != "hybrid" else
                f"solver = 'hybrid' runs the map until t_switch = {scene.t_switch:g}, and "
                "the map counts whole steps")
        fix = ", or t_switch <= t_last" if scene.solver == "hybrid" else ""
        raise SceneError(
            f"start_from = {start.source!r}: the archive ends at t_last = {t0!r}, not a "
            f"whole step; {what}, so it cannot continue it on the same clock (continue it "
            f"with solver = 'ode'{fix})"
        )
    times = times[times > t0]
    if times.size == 0:
        raise SceneError(
            f"t_max = {scene.t_max:g} is not beyond the archive's last time {t0:g}"
        )
    problem = Problem.from_scene(scene, start.rho, times - t0, seeds=start.seeds,
                                 t_start=start.t_start, mass=start.mass)
    # t_switch is a label of the output axis (absolute here): on the problem's clock
    problem = problem.with_options(t_switch=max(0.0, float(scene.t_switch) - t0))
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
    if problem.schedule:
        result.extra.update(schedule_variables(problem, result))
    labelled = scene.replace(**start.used) if start.used else scene
    return to_dataset(result, labelled, start.seeds, time=labels)


def schedule_variables(problem: Problem, result: SolverResult) -> dict[
        str, tuple[tuple[str, ...], np.ndarray, dict[str, str]]]:
    """The variables that record a schedule and the values in force at the outputs.

    * ``gamma_in_force``, ``D_in_force``: the values in force at each output time (the
      map's step from t to t + 1 uses them): dims (time,), or (seed, time) with
      origin = "gap", where each seed's time axis starts at its own origin;
    * ``schedule_t``, ``schedule_gamma``, ``schedule_D`` (breakpoint,): each entry's
      absolute model time and the values in force from it on;
    * ``schedule_time``: the breakpoints on the dataset's time axis: (breakpoint,), or
      (seed, breakpoint) = t - t_origin with origin = "gap".
    """
    origin = result.t_origin if result.t_origin is not None else problem.t_start
    origin = np.asarray(origin, dtype=np.float64)
    t_abs = origin[:, None] + np.asarray(result.time, dtype=np.float64)[None, :]
    gamma, D = problem.values_at(t_abs)
    bt = np.array([e[0] for e in problem.schedule], dtype=np.float64)
    per_seed = result.t_origin is not None
    out: dict[str, tuple[tuple[str, ...], np.ndarray, dict[str, str]]] = {}
    when = "at the output time (for the steps from it on)"
    if per_seed:
        out["gamma_in_force"] = (("seed", "time"), gamma, {
            "long_name": f"gamma in force by the schedule {when}", "units": "1"})
        out["D_in_force"] = (("seed", "time"), D, {
            "long_name": f"D in force by the schedule {when}", "units": "1"})
        out["schedule_time"] = (("seed", "breakpoint"), bt[None, :] - origin[:, None], {
            "long_name": "schedule breakpoints on each seed's time axis (t - t_origin)",
            "units": "1"})
    else:  # one clock for every seed (t_start is the same for all seeds)
        out["gamma_in_force"] = (("time",), gamma[0], {
            "long_name": f"gamma in force by the schedule {when}", "units": "1"})
        out["D_in_force"] = (("time",), D[0], {
            "long_name": f"D in force by the schedule {when}", "units": "1"})
        out["schedule_time"] = (("breakpoint",), bt.copy(), {
            "long_name": "schedule breakpoints on the time axis", "units": "1"})
    out["schedule_t"] = (("breakpoint",), bt, {
        "long_name": "absolute model time of each schedule entry (from the initial state)",
        "units": "1"})
    out["schedule_gamma"] = (("breakpoint",), np.array([e[1] for e in problem.schedule]), {
        "long_name": "gamma in force from each schedule entry on", "units": "1"})
    out["schedule_D"] = (("breakpoint",), np.array([e[2] for e in problem.schedule]), {
        "long_name": "D in force from each schedule entry on", "units": "1"})
    return out
