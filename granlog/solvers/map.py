"""Driver of the exact lattice map, Eq. (10) (the paper's own numerics).

The compiled kernels in :mod:`granlog.kernels.map` advance all seeds between two
output times; observables are reduced inside the kernel at the output times only.
Python runs once per output time (for the progress bar and Ctrl-C), never per step.
The kernels update each seed only up to its top-most site that is not +0.0, bitwise the
numbers of the full column (:data:`granlog.kernels.map.TRACK_TOP`); ``site_updates``
still counts L sites per step (the model's work, not the kernel's).
"""

from __future__ import annotations

import numpy as np

from ..kernels import map as K
from ..observables import mean_density
from .base import Problem, Progress, SolverResult, UnstableRunError

__all__ = ["MapSolver", "SOLVER", "solve_map"]


def _raise_unstable(problem, seeds, status, bad_step, bad_site, base_step, rho):
    j = int(np.flatnonzero(status == 1)[0])
    step = int(base_step[j] + bad_step[j]) if np.ndim(base_step) else int(base_step + bad_step[j])
    site = int(bad_site[j]) + 1
    value = float(rho[j, site - 1])
    raise UnstableRunError(
        f"the map went unstable for seed {seeds[j]} at step {step}, site z = {site} "
        f"(rho = {value!r}, outside [0, 1] or not finite) with gamma = {problem.gamma}, "
        f"D = {problem.D}: the stability bound is D <= min(1/m(0), 1/M(gamma)) (docs/model.md)",
        seed=seeds[j], step=step, site=site,
    )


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

    t_origin = None
    if problem.origin == "gap":
        t_origin = np.zeros(n, np.int64)
        K.find_gap_origin(rho, problem.D, problem.gamma, law, problem.gap_threshold,
                          problem.interface_threshold, np.int64(problem.origin_max), check_range,
                          t_origin, status, bad_step, bad_site)
        if np.any(status == 1):
            _raise_unstable(problem, seeds, status, bad_step, bad_site, base, rho)
        if np.any(status == 2):
            j = int(np.flatnonzero(status == 2)[0])
            raise UnstableRunError(
                f"seed {seeds[j]}: the interface gap did not rise to gap_threshold = "
                f"{problem.gap_threshold} within origin_max = {problem.origin_max:g} steps; "
                "lower gap_threshold or raise origin_max",
                seed=seeds[j],
            )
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
        if nsteps > 0:
            K.advance(rho, nsteps, problem.D, problem.gamma, law, check_range,
                      status, bad_step, bad_site)
            if np.any(status == 1):
                _raise_unstable(problem, seeds, status, bad_step, bad_site, base + done, rho)
            done = int(steps[k])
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
