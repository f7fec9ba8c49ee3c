"""``solver = "hybrid"``: the exact map Eq. (10) until ``t_switch``, then Eq. (9).

The map is the paper's numerics, and it is forward Euler with a unit step for the
lattice equation Eq. (9), d rho(z)/dt = D (F(z+1) - F(z)). Early on, while the profile
changes fast, the two differ by ~1e-3 in ``density``; late, the profile changes on the
time scale t and forward Euler's local error (~ rho''(t) / 2 per step, ~ 1/t^2) is tiny,
while the map still pays ~L site updates per step. The hybrid runs the map, bit for bit,
until ``t_switch`` (a time of the output axis, counted from the origin, an integer), and
hands the map's state there to the RODAS4 integrator of Eq. (9)
(:mod:`granlog.solvers.ode`), whose steps grow with t. Its distance to the pure map at
late times is measured by ``granlog bench --only levels`` (docs/solvers.md).

- Output times up to ``t_switch`` are the map's own (bitwise :func:`solve_map`); the
  gap origin, when asked for, is always found by the map.
- After the switch each seed goes on from its own map state at absolute time
  ``t_origin + t_switch`` (``t_start + t_switch`` with origin = "start"), under the
  schedule in force there (absolute breakpoints, as for every solver).
- ``density`` after the switch uses the run's mass B (the map's), so it continues the
  map's curve; the ode's mass check is against the state at the switch (the map's own
  round-off is not the ode's drift).
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError
from ..observables import mean_density
from .base import Problem, Progress, SolverResult
from .map import solve_map
from .ode import METHOD as ODE_METHOD
from .ode import solve_ode

__all__ = ["HybridSolver", "SOLVER", "solve_hybrid", "METHOD"]

#: Short description stored in the dataset attrs.
METHOD = f"the map Eq. (10) until t_switch, then Eq. (9) by {ODE_METHOD}"


def _check_switch(problem: Problem) -> float:
    t_switch = float(problem.t_switch)
    if not np.isfinite(t_switch) or t_switch < 0 or t_switch != round(t_switch):
        raise SceneError(f"t_switch = {problem.t_switch!r}: the hybrid's map counts whole "
                         "steps, so t_switch must be an integer >= 0")
    times = np.asarray(problem.times)
    before = times[times <= t_switch]
    if np.any(before != np.round(before)):
        k = float(before[before != np.round(before)][0])
        raise SceneError(f"times: output time {k!r} is before t_switch = {t_switch:g}, on "
                         "the map's clock, so it must be an integer")
    return t_switch


def solve_hybrid(problem: Problem, progress: Progress | None = None) -> SolverResult:
    """The map Eq. (10) until ``problem.t_switch``, then Eq. (9) from the map's state.

    Parameters
    ----------
    problem : Problem
        As for the map (:func:`~granlog.solvers.map.solve_map`: integer output times up
        to ``t_switch``) and the ode (:func:`~granlog.solvers.ode.solve_ode`: ``rtol``,
        ``atol`` for the part after the switch); ``t_switch`` on the clock of ``times``.
    progress : callable, optional
        ``progress(dt)`` with the model time advanced (the map's steps, then the ode's
        time per seed).

    Returns
    -------
    SolverResult
        The map's outputs at times <= t_switch (bitwise), the ode's after; ``t_origin``
        from the map; attrs: ``t_switch``, the map's ``site_updates`` and the ode's step
        statistics (when the ode ran), ``method``.

    Raises
    ------
    SceneError
        ``t_switch`` not an integer >= 0, or an output time before it that is not.
    UnstableRunError, SolverFailure
        As the map (before the switch) and the ode (after) raise them.
    """
    t_switch = _check_switch(problem)
    times = np.asarray(problem.times, dtype=np.float64)
    after = times > t_switch
    map_times = times[~after]
    added = bool(after.any()) and (map_times.size == 0 or map_times[-1] != t_switch)
    if added:  # the map's state at the switch, an output of its own (taken out below)
        map_times = np.append(map_times, t_switch)
    if not after.any() or t_switch > 0 or problem.origin == "gap":
        first = solve_map(problem.with_options(times=map_times), progress)
    else:  # t_switch = 0 from the start: nothing for the map (t_start may be fractional)
        first = None
    attrs = {"method": METHOD, "t_switch": t_switch}
    if first is not None:
        attrs["site_updates"] = first.attrs["site_updates"]
    if not after.any():
        assert first is not None
        first.attrs.update(attrs)
        return first
    B = problem.start_mass()
    if first is None:
        rho_switch, t_abs_switch = problem.rho0, np.asarray(problem.t_start, np.float64)
    else:
        assert first.rho_last is not None
        rho_switch, t_abs_switch = first.rho_last, first.t_last
    # the ode from the map's state: its own clock starts at the switch, origin "start";
    # its mass check is against that state (mass=None), its density uses B (below)
    second = solve_ode(problem.with_options(
        rho0=rho_switch, times=times[after] - t_switch, t_start=t_abs_switch, mass=None,
        origin="start"), progress)
    density2 = mean_density(B[:, None], second.H)
    attrs.update({k: v for k, v in second.attrs.items() if k != "method"})
    if first is None:
        return SolverResult(time=times.copy(), density=density2, H=second.H,
                            interface=second.interface, gap=second.gap, mass=B,
                            rho_last=second.rho_last, t_last=second.t_last, rho=second.rho,
                            attrs=attrs, extra=second.extra)
    keep = map_times.size - int(added)

    def cat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.concatenate([a[:, :keep], b], axis=1)

    rho = None
    if first.rho is not None and second.rho is not None:
        rho = cat(first.rho, second.rho)
    return SolverResult(
        time=times.copy(), density=cat(first.density, density2), H=cat(first.H, second.H),
        interface=cat(first.interface, second.interface), gap=cat(first.gap, second.gap),
        mass=B, rho_last=second.rho_last, t_last=second.t_last, rho=rho,
        t_origin=first.t_origin, attrs=attrs, extra=second.extra)


class HybridSolver:
    """The map until ``t_switch``, then Eq. (9) (``solver = "hybrid"``): see
    :func:`solve_hybrid`."""

    name = "hybrid"

    def solve(self, problem: Problem, progress: Progress | None = None) -> SolverResult:
        return solve_hybrid(problem, progress)


#: The registered instance.
SOLVER = HybridSolver()
