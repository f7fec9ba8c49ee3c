"""Driver of the exact lattice map, Eq. (10) (the paper's own numerics).

The compiled kernels in :mod:`granlog.kernels.map` advance all seeds between two
output times; observables are reduced inside the kernel at the output times only.
Python runs once per output time (for the progress bar and Ctrl-C), never per step.
A schedule of gamma and D (``problem.schedule``, absolute integer breakpoints) is
applied inside the kernels: each seed switches at the breakpoints on its own absolute
clock (``t_start``, or its gap origin), also during the gap-origin search.
The kernels update each seed only up to its top-most site that is not +0.0, bitwise the
numbers of the full column (:data:`granlog.kernels.map.TRACK_TOP`); ``site_updates``
still counts L sites per step (the model's work, not the kernel's).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NoReturn

import numba as nb
import numpy as np

from ..errors import SceneError
from ..kernels import map as K
from ..observables import mean_density
from .base import Problem, Progress, SolverFailure, SolverResult, UnstableRunError

__all__ = ["MapSolver", "SOLVER", "solve_map", "steps_per_call", "SITE_UPDATES_PER_CALL"]


def _raise_unstable(problem: Problem, seeds: Sequence[int], status: np.ndarray,
                    bad_step: np.ndarray, bad_site: np.ndarray, base_step: Any,
                    rho: np.ndarray) -> NoReturn:
    """Raise the :class:`UnstableRunError` of the first seed with ``status == 1``.

    ``base_step`` is the absolute step of each seed's state before the call (an array
    of shape (n,)), or one step for all the seeds (a NumPy integer).
    """
    j = int(np.flatnonzero(status == 1)[0])
    step = int(base_step[j] + bad_step[j]) if np.ndim(base_step) else int(base_step + bad_step[j])
    site = int(bad_site[j]) + 1
    value = float(rho[j, site - 1])
    gamma, D = problem.gamma, problem.D
    where = ""
    if problem.schedule:  # the values of the step that went out of range (from step - 1)
        g, d = problem.values_at(float(step - 1))
        gamma, D = float(g), float(d)
        where = " (in force by the schedule)"
    raise UnstableRunError(
        f"the map went unstable for seed {seeds[j]} at step {step}, site z = {site} "
        f"(rho = {value!r}, outside [0, 1] or not finite) with gamma = {gamma}, "
        f"D = {D}{where}: the stability bound is D <= min(1/m(0), 1/M(gamma)) "
        "(docs/model.md)",
        seed=seeds[j], step=step, site=site,
    )


def _kernel_schedule(problem: Problem) -> K.KernelSchedule | None:
    """The schedule as the kernels take it (integer breakpoints), or None (one segment)."""
    bt, g, d = problem.segments()
    if bt.size == 0:
        return None
    if np.any(bt != np.round(bt)):
        k = int(np.flatnonzero(bt != np.round(bt))[0])
        raise SceneError(f"schedule: breakpoint t = {bt[k]!r} is not a whole step: the map "
                         "counts whole steps, so breakpoints must be integers")
    return K.prepare_schedule((bt, g, d))


#: Work of one compiled call, in site updates per thread: ~0.1-0.2 s, so that Ctrl-C is
#: seen between calls. The steps taken, and so the results, do not depend on it.
SITE_UPDATES_PER_CALL = 200_000_000


def steps_per_call(n_seeds: int, L: int) -> int:
    """Steps of the map per compiled call for ``n_seeds`` seeds of ``L`` sites."""
    threads = max(1, min(nb.get_num_threads(), n_seeds))
    per_thread = -(-n_seeds // threads)
    return max(1, SITE_UPDATES_PER_CALL // max(1, L * per_thread))


def _find_gap_origin(problem: Problem, rho: np.ndarray, law: int, check_range: bool,
                     chunk: int, seeds: list[int], base: np.ndarray,
                     schedule: K.KernelSchedule | None = None) -> np.ndarray:
    """Steps to each seed's gap origin (state left there), searched in bounded calls.

    Seeds still searching after a call continue from where they are (the search is the
    same as in one call). A seed whose column did not change at all over a call is
    stationary: its gap can never rise through the threshold, so the search stops
    early with a :class:`SolverFailure` saying why; so it does at ``origin_max``.
    """
    n = rho.shape[0]
    t_origin = np.zeros(n, np.int64)
    pending = np.arange(n)
    limit = int(problem.origin_max)
    spent = 0
    while pending.size:
        m = min(max(1, chunk // 4), limit - spent)  # the search checks the gap every step
        sub = np.ascontiguousarray(rho[pending])
        before = sub.copy()
        t = np.zeros(pending.size, np.int64)
        st = np.zeros(pending.size, np.int64)
        bs = np.zeros(pending.size, np.int64)
        bsite = np.full(pending.size, -1, np.int64)
        K.find_gap_origin(sub, problem.D, problem.gamma, law, problem.gap_threshold,
                          problem.interface_threshold, np.int64(m), check_range, t, st, bs,
                          bsite, schedule=schedule, t0=base[pending] + spent)
        rho[pending] = sub
        t_origin[pending] += t
        if np.any(st == 1):
            j = int(np.flatnonzero(st == 1)[0])
            _raise_unstable(problem, [seeds[pending[j]]], np.array([1]), bs[j:j + 1],
                            bsite[j:j + 1], base[pending[j]] + spent, sub[j:j + 1])
        spent += m
        still = st == 2
        for jj in np.flatnonzero(still):
            j = int(jj)
            seed = seeds[int(pending[j])]
            if np.array_equal(sub[j], before[j]):
                raise SolverFailure(
                    f"seed {seed}: the interface gap cannot rise to gap_threshold = "
                    f"{problem.gap_threshold}: the column is stationary (it did not change "
                    f"over {m} steps, by step {spent}); lower gap_threshold, start from a "
                    "looser initial state, or use origin = 'start'",
                    seed=seed, time=float(base[pending[j]] + spent))
            if spent >= limit:
                raise SolverFailure(
                    f"seed {seed}: the interface gap did not rise to gap_threshold = "
                    f"{problem.gap_threshold} within origin_max = {problem.origin_max:g} "
                    "steps; lower gap_threshold or raise origin_max",
                    seed=seed, time=float(base[pending[j]] + spent))
        pending = pending[still]
    return t_origin


def solve_map(problem: Problem, progress: Progress | None = None) -> SolverResult:
    """Run the map Eq. (10) for every seed and reduce observables at the output times.

    Parameters
    ----------
    problem : Problem
        Start profiles, output step counts relative to the origin (integers), seeds,
        absolute start steps (``t_start``, when continuing an archive), D, gamma,
        mobility, origin, thresholds, ``profiles`` and ``check``.
    progress : callable, optional
        ``progress(dt)`` is called after each output time with the steps just made.

    Returns
    -------
    SolverResult

    Raises
    ------
    UnstableRunError
        With ``check = false``, when a density leaves [0, 1] (seed, step and site);
        with origin = "gap", when the gap does not reach the threshold within
        ``origin_max`` steps.
    """
    rho0, times, seeds, t_start = problem.rho0, problem.times, list(problem.seeds), problem.t_start
    rho = np.array(rho0, dtype=np.float64, order="C", copy=True)
    n, L = rho.shape
    steps = np.asarray(np.round(times), dtype=np.int64)
    law = K.LAW_CODES[problem.mobility]
    check_range = not problem.check
    B = problem.start_mass()
    status = np.zeros(n, np.int64)
    bad_step = np.zeros(n, np.int64)
    bad_site = np.full(n, -1, np.int64)
    base = np.asarray(t_start, np.int64).copy()
    t0 = base.copy()

    chunk = steps_per_call(n, L)
    schedule = _kernel_schedule(problem)
    t_origin = None
    if problem.origin == "gap":
        t_origin = _find_gap_origin(problem, rho, law, check_range, chunk, seeds, base,
                                    schedule)
        t_origin = t_origin + base
        base = t_origin.copy()

    T = steps.size
    H = np.empty((n, T))
    iface = np.empty((n, T), np.int64)
    gap = np.empty((n, T))
    prof = np.empty((n, T, L)) if problem.profiles else None
    h = np.empty(n)
    b = np.empty(n, np.int64)
    g = np.empty(n)
    bad = np.empty(n, np.int64)
    done = 0
    for k in range(T):
        nsteps = int(steps[k] - done)
        while done < steps[k]:  # in calls of bounded work: Python sees Ctrl-C between them
            m = min(chunk, int(steps[k]) - done)
            K.advance(rho, m, problem.D, problem.gamma, law, check_range,
                      status, bad_step, bad_site, schedule=schedule, t0=base + done)
            if np.any(status == 1):
                _raise_unstable(problem, seeds, status, bad_step, bad_site, base + done, rho)
            done += m
        K.reduce_observables(rho, problem.interface_threshold, h, b, g, bad,
                             bool(K.TRACK_TOP))
        if np.any(bad >= 0):
            status[:] = np.where(bad >= 0, 1, 0)
            bad_site[:] = bad
            bad_step[:] = 0
            _raise_unstable(problem, seeds, status, bad_step, bad_site, base + done, rho)
        H[:, k], iface[:, k], gap[:, k] = h, b, g
        if prof is not None:
            prof[:, k, :] = rho
        if progress is not None and nsteps > 0:
            progress(nsteps)
    return SolverResult(
        time=np.asarray(times, dtype=np.float64),
        density=mean_density(B[:, None], H),
        H=H,
        interface=iface,
        gap=gap,
        mass=B,
        rho_last=rho,
        t_last=(base + done).astype(np.float64),
        rho=prof,
        t_origin=None if t_origin is None else t_origin.astype(np.float64),
        attrs={"site_updates": int(L) * (n * int(done) + int(np.sum(base - t0)))},
    )


class MapSolver:
    """The exact lattice map Eq. (10) (``solver = "map"``): see :func:`solve_map`."""

    name = "map"

    def solve(self, problem: Problem, progress: Progress | None = None) -> SolverResult:
        return solve_map(problem, progress)


#: The registered instance.
SOLVER = MapSolver()
