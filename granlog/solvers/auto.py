"""``solver = "auto"``: the cheapest solver that meets ``scene.target_error``.

The choice is made on measured work-precision data: the table written by the
benchmark ``benchmarks/work_precision.py`` (error of ``density(t)`` against a tight
reference of Eq. (9), and run time) and shipped as ``granlog/data/work_precision.json``.
Candidates are the approximations of Eq. (9) that granlog offers for a scene:

- ``ode`` at each measured (rtol, atol),
- ``meanfield`` (Eq. (23)) and ``asymptotic`` (Eq. (30)), unless the scene asks for
  profiles (they have none).

The map (Eq. (10)) is a different discretisation and the peers (scipy BDF, CVODE) are
not granlog solvers: they are in the table but never picked. A candidate is eligible
when its measured max error over all benchmark times (floored at the agreement of the
two reference methods, below which nothing is measured) is <= ``target_error``; the one
with the least measured CPU time wins. The pick is recorded in the result attrs
(``solver_picked``, ``picked_rtol``/``picked_atol`` for the ode, ``picked_error``,
``picked_seconds`` and ``work_precision_config``).

Limits: the table is measured for one configuration (see its ``config``: L, gamma,
mobility, time span); errors for other scenes are of the same order but not the same
numbers. The choice is a guide, not a guarantee.
"""

from __future__ import annotations

import json
import math
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import ExecutionError, SceneError
from .base import Problem, Progress, SolverResult, get_solver

__all__ = ["AutoSolver", "SOLVER", "solve_auto", "pick_solver", "load_table", "TABLE_PATH",
           "CANDIDATES"]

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


def solve_auto(problem: Problem, progress: Progress | None = None) -> SolverResult:
    """Run the cheapest solver meeting ``problem.target_error`` (see the module notes).

    Same result as the other solvers; attrs gain ``solver_picked`` and the measured
    numbers behind the choice.
    """
    table = load_table()
    entry = pick_solver(problem.target_error, profiles=problem.profiles, table=table)
    name = entry["solver"]
    sub = problem
    if name == "ode":
        sub = problem.with_options(rtol=float(entry["rtol"]), atol=float(entry["atol"]))
    result = get_solver(name).solve(sub, progress)
    cfg = table.get("config", {})
    result.attrs.update(
        solver_picked=name,
        picked_error=float(entry["error"]),
        picked_seconds=float(entry["seconds"]),
        target_error=float(problem.target_error),
        work_precision_config=(
            f"L = {cfg.get('L')}, gamma = {cfg.get('gamma')}, D = {cfg.get('D')}, "
            f"{cfg.get('mobility')}, t up to {cfg.get('t_max')}"
        ),
    )
    if name == "ode":
        result.attrs.update(picked_rtol=float(entry["rtol"]), picked_atol=float(entry["atol"]))
    return result


class AutoSolver:
    """``solver = "auto"``: the cheapest measured solver meeting the error target."""

    name = "auto"

    def solve(self, problem: Problem, progress: Progress | None = None) -> SolverResult:
        return solve_auto(problem, progress)


#: The registered instance.
SOLVER = AutoSolver()
