"""The solver interface: a resolved :class:`Problem` in, a :class:`SolverResult` out.

Every level of the model (the map Eq. (10), the lattice equation Eq. (9), the mean
field Eq. (23), the asymptotic law Eq. (30), the ``hybrid`` of the map and Eq. (9), and
``auto``) is a :class:`Solver`:

.. code-block:: python

    class Solver(Protocol):
        name: str
        def solve(self, problem: Problem, progress: Progress | None = None
                  ) -> SolverResult: ...

A solver never sees a :class:`~granlog.Scene` and never re-checks scene rules: the
engine (:mod:`granlog.engine`) validates the scene, resolves the start state (the
initial profiles, or the last state of an archive for ``start_from``) and hands the
solver plain arrays and parameters. ``progress(dt)``, when given, is called with the
model time advanced since its last call.

Solvers are registered by name in :data:`REGISTRY` (``"module:attribute"``, imported
on first use so that ``import granlog`` stays light); :func:`register_solver` adds one.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import SceneError, SolverError, SolverFailure, UnstableRunError

__all__ = [
    "Problem",
    "resolve_schedule",
    "Solver",
    "SolverResult",
    "Progress",
    "REGISTRY",
    "register_solver",
    "get_solver",
    "UnstableRunError",
    "SolverFailure",
    "SolverError",
]

#: ``progress(dt)``: called with the model time advanced since the last call.
Progress = Callable[[float], Any]


@dataclass(frozen=True)
class Problem:
    """What a solver solves: the start state, the output times and every parameter.

    Shapes: ``n`` seeds, ``L`` sites, ``T`` output times.

    Attributes
    ----------
    rho0 : ndarray, shape (n, L), float64
        Start profiles (the solver must not modify them).
    times : ndarray, shape (T,), float64
        Output times relative to the origin, sorted, >= 0 (integers for the map).
    seeds : tuple of int
        Seed labels (for messages and ``t_origin``).
    t_start : ndarray, shape (n,), float64
        Absolute model time of ``rho0`` (0, or ``t_last`` of the archive continued).
    mass : ndarray, shape (n,), or None
        The mass B that normalises ``density = B^2 / (2 H)``: the archive's when
        continuing (so that density continues bit for bit), else None (the solver uses
        ``rho0.sum(axis=1)``).
    gamma, D : float
        Tapping parameter and rate constant.
    mobility : {"exponential", "fermi"}
        Mobility law.
    origin : {"start", "gap"}
        Time origin; with "gap" each seed's clock starts when its interface gap first
        rises to ``gap_threshold`` (searched for at most ``origin_max``).
    gap_threshold, interface_threshold, origin_max : float
    rtol, atol : float
        Tolerances of the adaptive solvers.
    profiles : bool
        Store rho at every output time.
    check : bool
        The stability bound of the map was enforced (``False``: check the range at
        every step and stop with seed, step and site).
    meanfield_prefactor : float
        Prefactor k of Eq. (23).
    target_error : float
        Error target of ``auto``.
    schedule : tuple of (t, gamma, D)
        Breakpoints of the scene's ``schedule``, resolved: from absolute model time ``t``
        on, ``gamma`` and ``D`` are in force (both filled in; before the first breakpoint
        :attr:`gamma` and :attr:`D`). Strictly increasing in ``t``; empty without a
        schedule. Times are absolute (counted from the initial state, like ``t_start``
        and ``t_origin``), not relative to the origin. See :meth:`segments`.
    t_switch : float
        The hybrid's switch from the map to Eq. (9), on the clock of :attr:`times`
        (relative to the origin; an integer).
    target_reference : {"ode", "map"}
        What ``auto`` measures :attr:`target_error` against.
    """

    rho0: np.ndarray
    times: np.ndarray
    seeds: tuple[int, ...]
    t_start: np.ndarray
    mass: np.ndarray | None
    gamma: float
    D: float
    mobility: str = "exponential"
    origin: str = "start"
    gap_threshold: float = 0.8
    interface_threshold: float = 1e-6
    origin_max: float = 1e8
    rtol: float = 1e-8
    atol: float = 1e-12
    profiles: bool = False
    check: bool = True
    meanfield_prefactor: float = 1.0
    target_error: float = 1e-6
    schedule: tuple[tuple[float, float, float], ...] = ()
    t_switch: float = 10000.0
    target_reference: str = "ode"

    @property
    def n_seeds(self) -> int:
        return int(self.rho0.shape[0])

    @property
    def L(self) -> int:
        return int(self.rho0.shape[1])

    def start_mass(self) -> np.ndarray:
        """The mass B per seed: :attr:`mass` when given, else the sum of ``rho0``."""
        if self.mass is not None:
            return np.asarray(self.mass, dtype=np.float64)
        return np.sum(self.rho0, axis=1)

    def segments(self, *, merge: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The schedule as segments: breakpoints and the values in force on each segment.

        Parameters
        ----------
        merge : bool
            Leave out breakpoints that change neither gamma nor D (default): a schedule
            of such entries only is the plain run, bit for bit, in every solver.

        Returns
        -------
        t, gamma, D : ndarrays, shapes (K,), (K + 1,), (K + 1,)
            Absolute breakpoint times; ``gamma[k]``, ``D[k]`` are in force on segment k,
            from ``t[k - 1]`` (inclusive; -inf for k = 0) to ``t[k]`` (exclusive).
        """
        ts: list[float] = []
        gs, ds = [float(self.gamma)], [float(self.D)]
        for t, g, d in self.schedule:
            if merge and g == gs[-1] and d == ds[-1]:
                continue
            ts.append(float(t))
            gs.append(float(g))
            ds.append(float(d))
        return (np.asarray(ts, dtype=np.float64), np.asarray(gs, dtype=np.float64),
                np.asarray(ds, dtype=np.float64))

    def values_at(self, t_abs: Any) -> tuple[np.ndarray, np.ndarray]:
        """gamma and D in force at absolute model times ``t_abs`` (any shape).

        The values of the last breakpoint with ``t <= t_abs`` (the map's step from t to
        t + 1 uses the values in force at t), else the problem's own gamma and D.
        """
        bt, g, d = self.segments(merge=False)
        k = np.searchsorted(bt, np.asarray(t_abs, dtype=np.float64), side="right")
        return g[k], d[k]

    def with_options(self, **changes: Any) -> Problem:
        """A copy with some parameters changed (``auto`` sets rtol/atol this way)."""
        return replace(self, **changes)

    @classmethod
    def from_scene(cls, scene: Any, rho0: Any, times: Any, *, seeds: Any = None,
                   t_start: Any = None, mass: Any = None) -> Problem:
        """The problem of ``scene`` from ``rho0`` at ``times`` (engine and tests)."""
        rho0 = np.ascontiguousarray(rho0, dtype=np.float64)
        if rho0.ndim != 2 or rho0.shape[1] != scene.L:
            raise SceneError(f"rho0 has shape {rho0.shape}: expected (n_seeds, {scene.L})")
        if not np.all(np.isfinite(rho0)) or rho0.min() < 0 or rho0.max() > 1:
            raise SceneError("rho0 holds densities outside [0, 1] or non-finite values")
        n = rho0.shape[0]
        times = np.asarray(times, dtype=np.float64)
        if times.ndim != 1 or times.size == 0 or times[0] < 0 or np.any(np.diff(times) < 0):
            raise SceneError(
                f"times must be a non-empty, sorted array of times >= 0 (got {times!r})")
        return cls(
            rho0=rho0,
            times=times,
            seeds=tuple(range(n)) if seeds is None else tuple(int(s) for s in seeds),
            t_start=(np.zeros(n) if t_start is None
                     else np.asarray(t_start, dtype=np.float64).reshape(n)),
            mass=None if mass is None else np.asarray(mass, dtype=np.float64).reshape(n),
            gamma=float(scene.gamma), D=float(scene.D), mobility=scene.mobility,
            origin=scene.origin, gap_threshold=float(scene.gap_threshold),
            interface_threshold=float(scene.interface_threshold),
            origin_max=float(scene.origin_max), rtol=float(scene.rtol),
            atol=float(scene.atol), profiles=bool(scene.profiles), check=bool(scene.check),
            meanfield_prefactor=float(scene.meanfield_prefactor),
            target_error=float(scene.target_error),
            schedule=resolve_schedule(scene.gamma, scene.D, getattr(scene, "schedule", None)),
            t_switch=float(getattr(scene, "t_switch", 10000.0)),
            target_reference=str(getattr(scene, "target_reference", "ode")),
        )


def resolve_schedule(gamma: float, D: float, entries: Any) -> tuple[tuple[float, float, float],
                                                                   ...]:
    """``(t, gamma, D)`` in force from each entry of a scene's ``schedule`` on.

    Entries set gamma, D or both; the other keeps the value in force before the entry
    (the scene's own before the first).
    """
    out = []
    g, d = float(gamma), float(D)
    for e in entries or ():
        g = float(e.get("gamma", g))
        d = float(e.get("D", d))
        out.append((float(e["t"]), g, d))
    return tuple(out)


@dataclass
class SolverResult:
    """Arrays produced by a solver for a batch of seeds.

    Shapes: ``n`` seeds, ``T`` output times, ``L`` sites.

    Attributes
    ----------
    time : (T,) output times relative to the origin
    density, H, gap : (n, T) float64
    interface : (n, T) int64
    mass : (n,) the conserved mass B
    rho_last : (n, L) the state at the last output time (for resuming), or None
    t_last : (n,) absolute model time of ``rho_last``
    rho : (n, T, L) or None, only when profiles were asked for
    t_origin : (n,) or None, absolute time of the origin when origin = "gap"
    attrs : dict of solver diagnostics (added to the dataset attrs)
    extra : dict name -> (dims, array, attrs) of further per-seed variables
    """

    time: np.ndarray
    density: np.ndarray
    H: np.ndarray
    interface: np.ndarray
    gap: np.ndarray
    mass: np.ndarray
    rho_last: np.ndarray | None
    t_last: np.ndarray
    rho: np.ndarray | None = None
    t_origin: np.ndarray | None = None
    attrs: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, tuple[tuple[str, ...], np.ndarray, dict[str, str]]] = field(
        default_factory=dict)


@runtime_checkable
class Solver(Protocol):
    """A level of the model: ``solve(problem, progress) -> SolverResult``."""

    name: str

    def solve(self, problem: Problem, progress: Progress | None = None) -> SolverResult:
        """Solve ``problem``; raise :class:`SolverError` subclasses when the model fails."""
        ...


#: solver name -> "module:attribute" of a :class:`Solver` instance
REGISTRY: dict[str, str] = {
    "map": "granlog.solvers.map:SOLVER",
    "ode": "granlog.solvers.ode:SOLVER",
    "meanfield": "granlog.solvers.closed_form:MEANFIELD",
    "asymptotic": "granlog.solvers.closed_form:ASYMPTOTIC",
    "hybrid": "granlog.solvers.hybrid:SOLVER",
    "auto": "granlog.solvers.auto:SOLVER",
}


def register_solver(name: str, target: str | Solver, *, replace: bool = False) -> None:
    """Register a solver under ``name``: a :class:`Solver` or ``"module:attribute"``.

    A scene can only name the solvers of :data:`granlog.fields.SOLVERS`; a registered
    solver of another name is for direct use (``get_solver(name).solve(problem)``).
    """
    if name in REGISTRY and not replace:
        raise ValueError(f"solver {name!r} is already registered (pass replace=True)")
    if not isinstance(target, str):
        if not isinstance(target, Solver):
            raise TypeError(f"solver {name!r}: {target!r} has no solve(problem, progress)")
        _INSTANCES[name] = target
        target = f"<instance>:{name}"
    REGISTRY[name] = target


_INSTANCES: dict[str, Solver] = {}


class _Callable:
    """A solver that can also be called with 0.1's signature (deprecated)."""

    def __init__(self, solver: Solver) -> None:
        self.solver = solver
        self.name = solver.name

    def solve(self, problem: Problem, progress: Progress | None = None) -> SolverResult:
        return self.solver.solve(problem, progress)

    def __call__(self, scene: Any, rho0: Any, times: Any, *, progress: Progress | None = None,
                 seeds: Any = None, t_start: Any = None) -> SolverResult:
        warnings.warn(
            "calling a solver as solve(scene, rho0, times, ...) is deprecated: use "
            "get_solver(name).solve(Problem.from_scene(scene, rho0, times, ...))",
            DeprecationWarning, stacklevel=2,
        )
        problem = Problem.from_scene(scene, rho0, times, seeds=seeds, t_start=t_start)
        return self.solver.solve(problem, progress)


def get_solver(name: str) -> _Callable:
    """The registered solver ``name`` (an object with ``solve(problem, progress)``).

    Raises
    ------
    SceneError
        When no solver of that name is registered.
    """
    try:
        target = REGISTRY[name]
    except (KeyError, TypeError):
        raise SceneError(f"solver = {name!r} is not one of "
                         f"{', '.join(map(repr, REGISTRY))}") from None
    if name in _INSTANCES:
        return _Callable(_INSTANCES[name])
    mod_name, attr = target.split(":")
    return _Callable(getattr(importlib.import_module(mod_name), attr))
