"""The closed-form solvers: the mean field Eq. (23) and the asymptotic law Eq. (30).

Both describe the column as a uniform block of density a(t) holding the mass B
(:mod:`granlog.solvers.meanfield`), so they share one skeleton,
:func:`solve_closed_form`: per seed, the start a(0) = B / b(0) of the block, the
origin shift when ``origin = "gap"`` (the exact time at which the mean-field a(t)
reaches ``gap_threshold``), the curve at the output times, and the lattice
observables of the block (``density`` = a, ``H`` = B^2 / (2 a), ``interface`` =
ceil(B / a), ``gap`` = a). The solvers differ only in their curve:

- :class:`MeanFieldSolver` (``solver = "meanfield"``): a(t) from the closed form of
  Eq. (23), :func:`~granlog.solvers.meanfield.meanfield_density`;
- :class:`AsymptoticSolver` (``solver = "asymptotic"``): Eq. (30),
  :func:`~granlog.solvers.asymptotic.knight_parameters` (NaN where it is <= 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import SceneError
from .asymptotic import knight_parameters
from .base import Problem, Progress, SolverResult
from .meanfield import (
    block_observables,
    gap_origin_shift,
    initial_bulk_density,
    meanfield_density,
    piecewise_density,
)

__all__ = [
    "solve_closed_form",
    "solve_meanfield",
    "solve_asymptotic",
    "MeanFieldSolver",
    "AsymptoticSolver",
    "MEANFIELD",
    "ASYMPTOTIC",
]

#: ``curve(problem, j, a0, B, shift) -> (values, extras)``: the block density of seed j at
#: ``problem.times`` (``shift`` is the origin shift, or None with origin = "start") and
#: a dict of per-seed numbers.
Curve = Callable[[Problem, int, float, float, "float | None"], "tuple[np.ndarray, dict]"]


def solve_closed_form(problem: Problem, name: str, curve: Curve,
                      progress: Progress | None = None) -> tuple[SolverResult, list[dict]]:
    """The skeleton of both closed-form solvers (see the module notes).

    Returns
    -------
    SolverResult, list of dict
        The result (``rho_last`` None, ``t_origin`` with origin = "gap", ``a0`` per
        seed in ``extra``) and the per-seed extras returned by ``curve``.
    """
    rho0, times = problem.rho0, problem.times
    n = problem.n_seeds
    seeds, base = list(problem.seeds), problem.t_start
    a0, B, _ = initial_bulk_density(rho0, problem.interface_threshold)
    k = problem.meanfield_prefactor
    values = np.empty((n, times.size))
    t_origin = np.empty(n) if problem.origin == "gap" else None
    extras = []
    for j in range(n):
        shift = None
        if t_origin is not None:
            shift = gap_origin_shift(problem, name, seeds[j], a0[j], B[j], base[j], k)
            t_origin[j] = base[j] + shift
        values[j], info = curve(problem, j, float(a0[j]), float(B[j]), shift)
        extras.append(info)
    density, H, b, g = block_observables(values, B[:, None])
    if progress is not None and times[-1] > 0:
        progress(float(times[-1]))
    t_last = (t_origin if t_origin is not None else base) + times[-1]
    result = SolverResult(
        time=times.copy(), density=density, H=H, interface=b, gap=g, mass=B,
        rho_last=None, t_last=np.asarray(t_last, dtype=np.float64), t_origin=t_origin,
        attrs={"meanfield_prefactor": float(k)},
        extra={"a0": (("seed",), a0, {"long_name": "initial bulk density a(0) = B / b(0)",
                                      "units": "1"})},
    )
    return result, extras


# ---------------------------------------------------------------------- mean field
def _meanfield_curve(problem: Problem, j: int, a0: float, B: float,
                     shift: float | None) -> tuple[np.ndarray, dict]:
    t = problem.times if shift is None else shift + problem.times
    bt, gs, ds = problem.segments()
    if bt.size == 0:
        a = meanfield_density(t, a0, B, problem.D, problem.gamma, problem.mobility,
                              problem.meanfield_prefactor)
    else:  # the closed form restarted at each breakpoint (on the clock of a(0) = a0)
        a = piecewise_density(t, a0, B, bt - float(problem.t_start[j]), gs, ds,
                              problem.mobility, problem.meanfield_prefactor)
    return a, {}


def solve_meanfield(problem: Problem, progress: Progress | None = None) -> SolverResult:
    """Solve the mean-field equation Eq. (23) for every seed at the output times.

    Uses ``D, gamma, mobility, meanfield_prefactor, origin, gap_threshold,
    interface_threshold, origin_max`` of ``problem``; the start profiles fix B and
    a(0) = B / b(0) (:func:`~granlog.solvers.meanfield.initial_bulk_density`). Under a
    schedule the closed form is restarted at each breakpoint from the density reached
    (:func:`~granlog.solvers.meanfield.piecewise_density`).

    Returns
    -------
    SolverResult
        density = a(t), H = B^2 / (2 a), interface = ceil(B / a), gap = a;
        ``rho_last`` None; ``t_origin`` with origin = "gap" (the exact time at which
        a(t) = gap_threshold).

    Raises
    ------
    SolverFailure
        origin = "gap" when a(0) >= gap_threshold (a(t) only increases, so it never
        rises through the threshold) or when the crossing is later than ``origin_max``.
    """
    result, _ = solve_closed_form(problem, "meanfield", _meanfield_curve, progress)
    a0 = result.extra["a0"][1]
    result.attrs = {
        "method": "closed form of Eq. (23) with scipy.special.expi, inverted by bisection",
        "meanfield_prefactor": float(problem.meanfield_prefactor),
        "a0_mean": float(np.mean(a0)),
    }
    return result


# ---------------------------------------------------------------------- Eq. (30)
_KNIGHT_KEYS = ("rho_inf", "delta_rho_inf", "G", "tau", "c", "d")


def _asymptotic_curve(problem: Problem, j: int, a0: float, B: float,
                      shift: float | None) -> tuple[np.ndarray, dict]:
    start = a0 if shift is None else problem.gap_threshold
    try:
        p = knight_parameters(start, B, problem.D, problem.gamma, problem.mobility,
                              problem.meanfield_prefactor)
    except SceneError as exc:
        raise SceneError(f"asymptotic, seed {problem.seeds[j]}: {exc}") from None
    times = problem.times
    r = p["rho_inf"] - p["delta_rho_inf"] / (1.0 + p["G"] * np.log1p(times / p["tau"]))
    # the block of density r holds the mass B in B / r sites: it fits in the column
    # (interface <= L) only where r >= B / L; below (early times, where the expansion
    # behind Eq. (30) fails) the outputs are NaN. Eq. (30) >= a_min  <=>
    # 1 + G ln(1 + t / tau) >= delta_rho_inf / (1 - a_min)  (rho_inf = 1)
    a_min = min(B / problem.L, 1.0 - 1e-300)
    need = (p["delta_rho_inf"] / (1.0 - a_min) - 1.0) / p["G"]
    p["valid_from"] = 0.0 if need <= 0 else p["tau"] * math.expm1(need)
    return np.where(~(r >= a_min), np.nan, r), p


def solve_asymptotic(problem: Problem, progress: Progress | None = None) -> SolverResult:
    """Evaluate Eq. (30) for every seed at the output times.

    Uses ``D, gamma, mobility, meanfield_prefactor, origin, gap_threshold,
    interface_threshold, origin_max`` of ``problem``; the start profiles fix B and
    a(0) = B / b(0).

    Returns
    -------
    SolverResult
        density = Eq. (30) (NaN where the block it describes would not fit in the
        column, rho < B / L, which includes rho <= 0), H = B^2 / (2 rho), interface =
        ceil(B / rho) <= L (0 where NaN), gap = rho; ``rho_last`` None;
        ``t_origin`` with origin = "gap" (the mean-field time of a = gap_threshold);
        attrs with the Knight parameters of the first seed (``knight_*``) and
        ``valid_from`` (latest over seeds).

    Raises
    ------
    SceneError
        When d <= 1 for some seed (Eq. (30) is then undefined; see
        :func:`~granlog.solvers.asymptotic.knight_parameters`), or with a schedule of
        gamma or D (Eq. (30) has no meaning under one).
    """
    if problem.segments()[0].size:
        raise SceneError(
            "solver = 'asymptotic' with a schedule: Eq. (30) is the late-time law of one "
            "constant gamma and D and has no meaning under a schedule; use solver = "
            "'meanfield' (its closed form restarted at each breakpoint), 'ode' or 'map'")
    result, params = solve_closed_form(problem, "asymptotic", _asymptotic_curve, progress)
    valid_from = np.array([p["valid_from"] for p in params])
    attrs: dict[str, Any] = {
        "method": "Eq. (30) of Peng & Ohta with c (Eq. (24)) and d (Eq. (28))",
        "meanfield_prefactor": float(problem.meanfield_prefactor),
        "valid_from": float(valid_from.max()),
    }
    for key in _KNIGHT_KEYS:
        attrs[f"knight_{key}"] = float(params[0][key])
    result.attrs = attrs
    result.extra = {
        "valid_from": (("seed",), valid_from,
                       {"long_name": "time from which Eq. (30) describes a block that fits "
                                     "in the column (rho >= B / L)", "units": "1"}),
        **{
            f"knight_{key}": (("seed",), np.array([p[key] for p in params]),
                              {"long_name": f"{key} of Eq. (1) equivalent to Eq. (30)",
                               "units": "1"})
            for key in ("delta_rho_inf", "G", "tau")
        },
    }
    return result


class MeanFieldSolver:
    """The mean-field equation Eq. (23) (``solver = "meanfield"``)."""

    name = "meanfield"

    def solve(self, problem: Problem, progress: Progress | None = None) -> SolverResult:
        return solve_meanfield(problem, progress)


class AsymptoticSolver:
    """The asymptotic law Eq. (30) (``solver = "asymptotic"``)."""

    name = "asymptotic"

    def solve(self, problem: Problem, progress: Progress | None = None) -> SolverResult:
        return solve_asymptotic(problem, progress)


#: The registered instances.
MEANFIELD = MeanFieldSolver()
ASYMPTOTIC = AsymptoticSolver()
