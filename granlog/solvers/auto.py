"""``solver = "auto"``: the cheapest solver that meets ``scene.target_error``.

The choice is made on measured work-precision data: the table written by the
benchmark ``benchmarks/work_precision.py`` (error of ``density(t)`` against a tight
reference of Eq. (9), and run time) and shipped as ``granlog/data/work_precision.json``.
Candidates are the approximations of Eq. (9) that granlog offers for a scene:

- ``ode`` at each measured (rtol, atol),
- ``meanfield`` (Eq. (23)) and ``asymptotic`` (Eq. (30)), unless the scene asks for
  profiles (they have none).

The map (Eq. (10)) is a different discretisation and the peers (scipy BDF, CVODE) are
not granlog solvers: they are in the table but never picked (with
``target_reference = "map"`` see below). A candidate is eligible
when its measured max error over all benchmark times (floored at the agreement of the
two reference methods, below which nothing is measured) is <= ``target_error``; the one
with the least measured CPU time wins. The pick is recorded in the result attrs
(``solver_picked``, ``picked_rtol``/``picked_atol`` for the ode, ``picked_error``,
``picked_seconds`` and ``work_precision_config``) with the measured ``error_estimate``.

The table is measured for one configuration (see its ``config``: L, gamma, mobility,
time span), and errors for other scenes differ (2e-6 at gamma = 3 where the table
promised 1e-6), so the table only chooses the starting point. ``auto`` then measures
the error of the run it made, against a tighter ode solve of the first seeds
(:func:`estimate_error`), records it (``error_estimate``, ``error_reference``), and
reruns tighter until the estimate meets the target, or fails with the estimates.

With ``target_reference = "map"`` the target is the distance to the paper's numerics,
the exact map, and the candidates are the ``hybrid`` (the map until ``t_switch``, then
Eq. (9)) and the map itself. The first ``t_switch`` is the smallest power of ten with
:data:`HYBRID_ERROR_TIMES` / t_switch <= target_error (the hybrid's measured error after
the switch falls like 1/t_switch: ``granlog bench --only levels``); the error of the run
made is then measured against the map of the first seeds (:func:`map_reference`, which
costs a map run of those seeds), ``t_switch`` is raised tenfold while it misses, and the
map itself (error 0 by definition) is the last resort, so this never fails.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ExecutionError, SceneError, SolverFailure
from ..fields import ATOL_MIN, RTOL_MIN
from .base import Problem, Progress, SolverResult, get_solver

__all__ = ["AutoSolver", "SOLVER", "solve_auto", "pick_solver", "load_table", "TABLE_PATH",
           "CANDIDATES", "estimate_error", "first_switch", "map_reference",
           "HYBRID_ERROR_TIMES"]

#: Where the shipped work-precision table lives.
TABLE_PATH = Path(__file__).resolve().parent.parent / "data" / "work_precision.json"
#: Solvers that ``auto`` may pick.
CANDIDATES = ("ode", "meanfield", "asymptotic")


@lru_cache(maxsize=4)
def _read(path: str) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except OSError as exc:
        raise ExecutionError(
            f"solver = 'auto' needs the work-precision table {path} ({exc.strerror}); "
            "run `granlog bench --only work-precision` and ship its JSON"
        ) from None
    except json.JSONDecodeError as exc:
        raise ExecutionError(f"work-precision table {path} is not valid JSON ({exc}); "
                             "reinstall granlog") from None


def load_table(path: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The work-precision table (dict with ``config`` and ``entries``)."""
    data = _read(str(TABLE_PATH if path is None else path))
    if "entries" not in data:
        raise ExecutionError(f"work-precision table {path or TABLE_PATH} has no 'entries'; "
                             "reinstall granlog")
    return data


def _finite(x: object) -> bool:
    return x is not None and isinstance(x, int | float) and math.isfinite(x)


def pick_solver(target_error: float, *, profiles: bool = False,
                table: dict[str, Any] | None = None) -> dict[str, Any]:
    """Cheapest eligible entry of the table with measured error <= ``target_error``.

    Parameters
    ----------
    target_error : float
        Largest acceptable max error in ``density``.
    profiles : bool
        Whether the scene stores profiles (then only ``ode`` is eligible).
    table : dict, optional
        A table as written by the benchmark; default the shipped one.

    Returns
    -------
    dict
        The chosen table entry (``solver``, ``error``, ``seconds``, and ``rtol``/``atol``
        for the ode).

    Raises
    ------
    SceneError
        When no candidate reaches the target; names the target and the best measured
        error.
    """
    table = load_table() if table is None else table
    allowed = ("ode",) if profiles else CANDIDATES
    cands = [e for e in table["entries"]
             if e.get("solver") in allowed and e.get("status") == "ok"
             and _finite(e.get("error")) and _finite(e.get("seconds"))]
    if not cands:
        raise SceneError("the work-precision table holds no usable entry for solver = 'auto'")
    # an error below the agreement of the two reference methods is not measured
    floor = (table.get("reference") or {}).get("agreement") or 0.0

    def err(e: dict[str, Any]) -> float:

        return max(e["error"], floor)

    ok = [e for e in cands if err(e) <= target_error]
    if not ok:
        best = min(cands, key=err)
        raise SceneError(
            f"target_error = {target_error!r} is below what any solver reaches on the "
            f"measured work-precision data: the best is {err(best):.3g} "
            f"({best['label']}{', the reference uncertainty' if err(best) == floor else ''})"
            f"; raise target_error to >= {err(best):.3g}"
        )
    return min(ok, key=lambda e: (e["seconds"], e["error"]))


#: Seeds (the first ones) re-solved to estimate the error of a run.
CHECK_SEEDS = 2
#: The reference of the estimate is the ode at a tolerance this many times tighter.
REF_FACTOR = 100.0
#: Tolerances of the reference for a closed-form candidate (mean field, Eq. (30)).
REF_RTOL, REF_ATOL = 1e-9, 1e-13
#: Runs tried before giving up (each tighter than the last).
MAX_ATTEMPTS = 4


def _label(cand: dict[str, Any]) -> str:
    if cand["solver"] == "ode":
        return f"ode rtol={cand['rtol']:.3g} atol={cand['atol']:.3g}"
    return str(cand["solver"])


def _subset(problem: Problem, k: int) -> Problem:
    """The problem of its first ``k`` seeds."""
    return replace(problem, rho0=problem.rho0[:k], seeds=problem.seeds[:k],
                   t_start=problem.t_start[:k],
                   mass=None if problem.mass is None else problem.mass[:k])


def _run(cand: dict[str, Any], problem: Problem, progress: Progress | None) -> SolverResult:
    sub = problem
    if cand["solver"] == "ode":
        sub = problem.with_options(rtol=cand["rtol"], atol=cand["atol"])
    return get_solver(cand["solver"]).solve(sub, progress)


def estimate_error(cand: dict[str, Any], problem: Problem, result: SolverResult
                   ) -> tuple[float, str]:
    """The error of ``result`` in ``density``, measured against a tighter ode solve.

    The first :data:`CHECK_SEEDS` seeds are solved again with Eq. (9) at a tolerance
    :data:`REF_FACTOR` times tighter than the candidate's (the ode), or at
    :data:`REF_RTOL` / :data:`REF_ATOL` (a closed-form candidate); the estimate is the
    largest |density - reference| over those seeds and every output time (infinite
    where either is not finite).

    Returns
    -------
    estimate : float
    how : str
        What the reference was, for the record.
    """
    k = min(CHECK_SEEDS, problem.n_seeds)
    if cand["solver"] == "ode":
        rtol = max(RTOL_MIN, cand["rtol"] / REF_FACTOR)
        atol = max(ATOL_MIN, cand["atol"] / REF_FACTOR)
    else:
        rtol, atol = REF_RTOL, REF_ATOL
    ref = get_solver("ode").solve(_subset(problem, k).with_options(rtol=rtol, atol=atol))
    got = result.density[:k]
    diff = np.abs(got - ref.density)
    est = float(np.max(diff)) if np.all(np.isfinite(diff)) else math.inf
    return est, (f"max |density - ode(rtol={rtol:.3g}, atol={atol:.3g})| over seeds "
                 f"{list(problem.seeds[:k])} and every output time")


def _tighter(cand: dict[str, Any], estimate: float, target: float, table: dict[str, Any]
             ) -> dict[str, Any] | None:
    """The next candidate after one that missed the target, or None."""
    if cand["solver"] != "ode":
        # a closed form cannot be tightened: the ode the table says meets the target
        entry = pick_solver(target, profiles=True, table=table)
        return {"solver": "ode", "rtol": float(entry["rtol"]), "atol": float(entry["atol"])}
    # the ode's error scales roughly with its tolerance: aim below the target, at least
    # halve the tolerance, at most divide it by 100
    factor = min(0.5, max(0.01, 0.5 * target / estimate)) if estimate > 0 else 0.5
    rtol = cand["rtol"] * factor
    if rtol < RTOL_MIN:
        return None
    return {"solver": "ode", "rtol": rtol, "atol": max(ATOL_MIN, cand["atol"] * factor)}


def solve_auto(problem: Problem, progress: Progress | None = None) -> SolverResult:
    """Run a solver that meets ``problem.target_error``, and say what error it measured.

    The work-precision table chooses the starting point (the cheapest candidate whose
    measured error meets the target, :func:`pick_solver`); the error of the run made is
    then estimated (:func:`estimate_error`) and, while it exceeds the target, the run is
    repeated tighter (up to :data:`MAX_ATTEMPTS` runs).

    Returns
    -------
    SolverResult
        The accepted run; attrs gain ``solver_picked``, ``error_estimate``,
        ``error_reference``, ``attempts``, ``target_error`` (and ``picked_rtol`` /
        ``picked_atol`` for the ode; ``picked_error`` and ``picked_seconds``: the
        table's numbers of the starting point).

    Raises
    ------
    SolverFailure
        When no run within :data:`MAX_ATTEMPTS` (or before the tolerance floor) meets
        the target; the message lists the estimates.
    SceneError
        When the table says no candidate reaches the target at all.
    """
    if problem.target_reference == "map":
        return _solve_against_map(problem, progress)
    table = load_table()
    target = problem.target_error
    entry = pick_solver(target, profiles=problem.profiles, table=table)
    cand: dict[str, Any] | None = {"solver": entry["solver"]}
    if entry["solver"] == "ode":
        cand = {"solver": "ode", "rtol": float(entry["rtol"]), "atol": float(entry["atol"])}
    tried: list[str] = []
    for _ in range(MAX_ATTEMPTS):
        if cand is None:
            break
        result = _run(cand, problem, progress if not tried else None)
        est, how = estimate_error(cand, problem, result)
        tried.append(f"{_label(cand)}: estimated error {est:.3g}")
        if est <= target:
            _record(result, cand, entry, table, target, est, how, tried)
            return result
        cand = _tighter(cand, est, target, table)
    raise SolverFailure(
        f"solver = 'auto' could not meet target_error = {target:g}: "
        + "; ".join(tried) + "; raise target_error, or choose solver = 'ode' with an "
        "explicit rtol"
    )


def _record(result: SolverResult, cand: dict[str, Any], entry: dict[str, Any],
            table: dict[str, Any], target: float, est: float, how: str,
            tried: list[str]) -> None:
    cfg = table.get("config", {})
    result.attrs.update(
        solver_picked=cand["solver"],
        error_estimate=float(est),
        error_reference=how,
        attempts="; ".join(tried),
        picked_error=float(entry["error"]),
        picked_seconds=float(entry["seconds"]),
        target_error=float(target),
        work_precision_config=(
            f"L = {cfg.get('L')}, gamma = {cfg.get('gamma')}, D = {cfg.get('D')}, "
            f"{cfg.get('mobility')}, t up to {cfg.get('t_max')} (the starting point)"
        ),
    )
    if cand["solver"] == "ode":
        result.attrs.update(picked_rtol=float(cand["rtol"]), picked_atol=float(cand["atol"]))


#: max |density - map| after the switch, times t_switch, of the hybrid (default rtol):
#: ~2.5e-3 on L = 256 and the paper scene (``granlog bench --only levels``); it only sets
#: the first t_switch tried, the error of the run made is measured.
HYBRID_ERROR_TIMES = 3e-3


def first_switch(target_error: float) -> float:
    """The first t_switch tried: the smallest power of ten with C / t_switch <= target."""
    return float(10.0 ** math.ceil(math.log10(max(1.0, HYBRID_ERROR_TIMES / target_error))))


def map_reference(problem: Problem) -> SolverResult:
    """The map Eq. (10) on the first :data:`CHECK_SEEDS` seeds: the reference of a run
    whose error is measured against the map."""
    return get_solver("map").solve(_subset(problem, min(CHECK_SEEDS, problem.n_seeds)))


def _solve_against_map(problem: Problem, progress: Progress | None) -> SolverResult:
    """``auto`` with ``target_reference = "map"``: the hybrid, or the map (module notes)."""
    target = problem.target_error
    t_end = float(problem.times[-1])
    t_switch = first_switch(target)
    ref: SolverResult | None = None
    tried: list[str] = []
    k = min(CHECK_SEEDS, problem.n_seeds)
    while t_switch < t_end and len(tried) < MAX_ATTEMPTS - 1:
        result = get_solver("hybrid").solve(problem.with_options(t_switch=t_switch),
                                            progress if not tried else None)
        if ref is None:
            ref = map_reference(problem)
        diff = np.abs(result.density[:k] - ref.density)
        est = float(np.max(diff)) if np.all(np.isfinite(diff)) else math.inf
        tried.append(f"hybrid t_switch={t_switch:g}: measured error {est:.3g}")
        if est <= target:
            result.attrs.update(
                solver_picked="hybrid", picked_t_switch=t_switch, error_estimate=est,
                error_reference=(f"max |density - map| over seeds {list(problem.seeds[:k])} "
                                 "and every output time (the map run on those seeds)"),
                attempts="; ".join(tried), target_error=float(target),
                target_reference="map")
            return result
        t_switch *= 10.0
    result = get_solver("map").solve(problem, progress if not tried else None)
    tried.append("map: the reference itself, error 0")
    result.attrs.update(
        solver_picked="map", error_estimate=0.0,
        error_reference="the map itself (the reference of target_reference = 'map')",
        attempts="; ".join(tried), target_error=float(target), target_reference="map")
    return result


class AutoSolver:
    """``solver = "auto"``: the cheapest measured solver meeting the error target."""

    name = "auto"

    def solve(self, problem: Problem, progress: Progress | None = None) -> SolverResult:
        return solve_auto(problem, progress)


#: The registered instance.
SOLVER = AutoSolver()
