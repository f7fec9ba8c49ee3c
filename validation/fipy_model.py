"""An independent finite-volume solve of Eq. (6) with FiPy.

The continuity equation Eq. (2)-(3), d rho/dt + d(v rho)/dz = 0, is discretised on a
``fipy.Grid1D`` of N cells of size dz as

    TransientTerm() + UpwindConvectionTerm(coeff=v) == 0,

with the face velocity v = -D m(alpha) of Eq. (5) built from the two cells on either
side of each face: alpha = rho_above / (1 - rho_below), i.e. the lag xi of Eq. (7) is
one cell. Since v <= 0 the upwind cell of every face is the one above, so the face
flux is v rho_above = -D F_i and the FiPy equation is exactly
d rho_i/dt = (D/dz)(F_{i+1} - F_i): Eq. (9) for dz = 1, the continuum Eq. (6) as
dz -> 0. The velocity is 0 on the two exterior faces (the walls of Section III: no
particle crosses them) and where 1 - rho_below <= 0 (the guard of docs/model.md).

Time stepping is implicit Euler (first order). The velocity depends on rho, so each
step is a Picard iteration: ``rho.updateOld()``, the linear extrapolation of the last
two states as first iterate, then sweeps that rebuild the velocity from the latest
iterate and solve the linear system with FiPy's LU solver (SciPy suite) until the
residual of the nonlinear implicit-Euler equations at the new iterate,
max_i |rho_i - rho_i^old + (dt/dz)(Phi_top - Phi_bottom)| with the face fluxes
Phi = v(rho) rho_above of the FiPy discretisation, is below ``sweep_tol`` (so a
converged step costs one sweep more than it solves only when it needs it). A step
whose sweeps do not converge, or whose densities leave [0, 1] by more than
``bound_tol``, is rejected and retried with a smaller step.

Default time-step control: the local error of implicit Euler is estimated from the
distance between the converged state and the explicit predictor,
LTE_i ~ dt / (2 dt + dt_prev) |rho_i - rho_i^pred|, weighted by the sensitivity of the
compared density, |d rho_bar / d rho_i| = rho_bar z_i dz / H, and the step is chosen
so that max_i of the weighted LTE <= ``tol`` (rejected and shrunk otherwise). Steps
grow at most by the factor ``growth`` per step (geometrically) and never exceed
``h_max (t + tau)``, so the late, slow relaxation costs a few hundred steps per decade.
The early transient is what costs: implicit Euler is first order, each emptying of the
top site (an exponential decay at rate ~ D) must be followed closely, and meeting
1e-4 in rho_bar takes ~2000-4000 steps up to t ~ 20 (measured at L = 16..128). Every
requested output time is hit exactly. The accepted step ends are returned
(``info["schedule"]``), and a ``schedule`` can be replayed with every step merged
(coarser) or split (finer): that is how the first-order convergence in dt is measured.

Several independent columns (other dz, gamma, D or mobility) can share one FiPy
mesh and one step sequence (:func:`solve_fipy_columns`): they are laid end to end on a
``Grid1D`` with non-uniform cell sizes, and the face between two columns carries
velocity 0 (each column sees its own walls), so the linear systems are block
diagonal. FiPy's cost per sweep hardly depends on the number of cells (measured:
6.2 ms at 16 cells, 7.0 ms at 1024), so this is how the suite affords several grids.

FiPy pitfalls handled here (docs/validation.md): the coefficient is a rank-1 FaceVariable; a
pure convection equation uses first-order upwind (which is what Eq. (9) is). FiPy
4.0.3 caches Peclet-dependent stencils (usnistgov/fipy#1223); for a pure upwind term
the cached upwind weights stay lazily tied to the coefficient, which the tests check
by comparing ``rebuild=False`` (one term, FaceVariable updated in place: the default,
~3x cheaper) with ``rebuild=True`` (a new term every sweep), and by checking that a
velocity change of sign moves the upwind cell. FiPy's LU solver stops refining once
its residual is below its tolerance times a scale; with the default tolerance a sweep
can hand back the old iterate (seen: mass off by 5e-7 and density by 5e-4), so the
suite asks for a relative residual of ``LU_TOLERANCE``.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np

from .curves import Curves

__all__ = [
    "Column",
    "solve_fipy",
    "solve_fipy_columns",
    "refine_schedule",
    "FipyFailure",
    "face_velocity",
    "DEFAULT_TOL",
    "LU_TOLERANCE",
    "SWEEP_TOL",
]

#: Default local-error target per step (in units of rho_bar) of the time-step control.
DEFAULT_TOL = 5e-8
#: Residual (in units of rho, every cell) at which the Picard sweeps of a step stop.
SWEEP_TOL = 1e-9
#: Relative residual |L x - b| / |b| asked of FiPy's LU solver in every sweep.
LU_TOLERANCE = 1e-13


class FipyFailure(RuntimeError):
    """The FiPy solve could not go on (step size collapsed); says where."""


def face_velocity(rho, *, gamma, D, law):
    """Velocities on the N + 1 faces of a column (Eq. (5) with alpha of Eq. (7)).

    Face k (0-based, k = 0 the bottom wall, k = N the top wall) lies between cells
    k - 1 (below) and k (above). v_k = -D m(rho_k / (1 - rho_{k-1})) for the interior
    faces, 0 on the walls and where 1 - rho_{k-1} <= 0.

    This is written here, not imported, to keep the FiPy path independent.
    """
    rho = np.asarray(rho, dtype=np.float64)
    v = np.zeros(rho.size + 1)
    above, below = rho[1:], rho[:-1]
    void = 1.0 - below
    ok = void > 0.0
    alpha = np.where(ok, np.maximum(above, 0.0) / np.where(ok, void, 1.0), 0.0)
    if law == "exponential":
        m = np.exp(-alpha / gamma)
    elif law == "fermi":
        x = (alpha - 1.0) / gamma
        e = np.exp(-np.abs(x))
        m = np.where(x > 0, e / (1.0 + e), 1.0 / (1.0 + e))
    else:
        raise ValueError(f"mobility law {law!r} is not 'exponential' or 'fermi'")
    v[1:-1] = np.where(ok, -D * m, 0.0)
    return v


def refine_schedule(schedule, times, factor):
    """A step schedule with every step split into ``factor`` equal steps (factor >= 1)
    or, for ``factor = 1 / k``, with k consecutive steps merged (output times kept).

    Parameters
    ----------
    schedule : array_like
        Increasing step end times of an accepted run (without 0).
    times : array_like
        Output times that the new schedule must contain.
    factor : float
        2, 4, ... to refine; 0.5, 0.25, ... to coarsen.
    """
    sched = np.asarray(schedule, dtype=np.float64)
    if factor >= 1:
        k = int(round(factor))
        starts = np.concatenate([[0.0], sched[:-1]])
        frac = np.arange(1, k + 1) / k
        new = (starts[:, None] + (sched - starts)[:, None] * frac[None, :]).ravel()
    else:
        k = int(round(1 / factor))
        new = sched[k - 1::k]
    keep = np.asarray(times, dtype=np.float64)
    new = np.union1d(new, keep[keep > 0])
    return new[new <= sched[-1]]


@dataclass
class Column:
    """One independent column of a (multi-column) FiPy solve.

    Attributes
    ----------
    rho0 : ndarray, shape (N,)
        Initial cell densities.
    dz : float
        Cell size (the lag xi equals dz).
    gamma, D : float
        Model parameters.
    law : {"exponential", "fermi"}
        Mobility law.
    name : str, optional
        Label of the returned curves (default ``"fipy dz=<dz>"``).
    """

    rho0: np.ndarray
    dz: float = 1.0
    gamma: float = 1.0
    D: float = 1.0
    law: str = "exponential"
    name: str | None = None


def solve_fipy(rho0, times, *, gamma=1.0, D=1.0, law="exponential", dz=1.0, name=None,
               **kwargs):
    """Solve Eq. (6) (dz = 1: Eq. (9)) for one column; see :func:`solve_fipy_columns`.

    Returns
    -------
    Curves
    """
    col = Column(np.asarray(rho0, dtype=np.float64), dz=dz, gamma=gamma, D=D, law=law,
                 name=name)
    return solve_fipy_columns([col], times, **kwargs)[0]


def solve_fipy_columns(columns, times, *, tol=DEFAULT_TOL, growth=1.25, h_max=0.2,
                       dt0=None, schedule=None, sweep_tol=None, max_sweeps=30,
                       bound_tol=1e-12, rebuild=False, convention="lattice",
                       keep_profiles=True, max_steps=2_000_000):
    """Solve Eq. (6) with FiPy on one or more columns: implicit Euler, Picard sweeps.

    Parameters
    ----------
    columns : list of Column
        Independent problems solved side by side with one step sequence.
    times : array_like
        Strictly increasing output times (>= 0).
    tol : float
        Target of the estimated local error per step, measured as the change it
        would make to rho_bar: max_i |d rho_bar / d rho_i| |LTE_i| over all columns.
    growth : float
        Largest ratio of two consecutive steps.
    h_max : float
        Steps never exceed ``h_max (t + tau)``, tau = min(dz / D) over the columns.
    dt0 : float, optional
        First step, default 1e-3 tau.
    schedule : array_like, optional
        Replay these step end times instead of choosing steps (no error control;
        see :func:`refine_schedule`). Must contain every output time.
    sweep_tol : float, optional
        Sweeps stop when the residual of the implicit equations (in units of rho) is
        below it in every cell; default :data:`SWEEP_TOL`.
    max_sweeps : int
        A step whose sweeps have not converged after this many is rejected.
    bound_tol : float
        A step leaving [-bound_tol, 1 + bound_tol] is rejected.
    rebuild : bool
        Build a new convection term every sweep instead of updating the coefficient
        of one term (see the module docstring).
    convention, keep_profiles
        Passed on to :class:`~granlog_validation.curves.Curves`.
    max_steps : int
        Safety limit on accepted + rejected steps.

    Returns
    -------
    list of Curves
        One per column; each ``info`` holds (shared) the accepted step ends
        (``schedule``), the numbers of steps, sweeps and rejected steps, the largest
        final residual and estimated local error, min/max density seen, run time.

    Raises
    ------
    FipyFailure
        When the step size collapses, ``max_steps`` is exceeded or (with a
        ``schedule``) a step cannot be converged.
    """
    import fipy as fp  # noqa: PLC0415 (optional dependency)

    times = np.asarray(times, dtype=np.float64)
    if np.any(np.diff(times) <= 0) or times[0] < 0:
        raise ValueError("times must be non-negative and strictly increasing")
    lay = _Layout(columns)
    n, rho0, tau = lay.n, lay.rho0, lay.tau
    dt_next = 1e-3 * tau if dt0 is None else float(dt0)
    sweep_tol = SWEEP_TOL if sweep_tol is None else float(sweep_tol)
    replay = None
    if schedule is not None:
        replay = np.asarray(schedule, dtype=np.float64)
        missing = np.setdiff1d(times[times > 0], replay)
        if missing.size:
            raise ValueError(f"schedule misses output times {missing[:5]}")
    step = _ImplicitEuler(fp, lay, rebuild=rebuild, sweep_tol=sweep_tol,
                          max_sweeps=max_sweeps, bound_tol=bound_tol)

    out = np.empty((times.size, n))
    k_out = 0
    while k_out < times.size and times[k_out] <= 0.0:
        out[k_out] = rho0
        k_out += 1
    t, state = 0.0, rho0.copy()
    prev_state, dt_prev = None, None
    steps = rejected = 0
    worst_res, worst_lte = 0.0, 0.0
    lo, hi = float(rho0.min()), float(rho0.max())
    ends = []
    t_start = _time.perf_counter()
    k_sched = 0
    while k_out < times.size:
        target = times[k_out]
        if replay is not None:
            t_end = replay[k_sched]
            dt = t_end - t
        else:
            dt = min(dt_next, h_max * (t + tau))
            if dt >= target - t or target - t - dt < 1e-9 * dt:
                dt, t_end = target - t, target
            else:
                t_end = t + dt
        if prev_state is None:
            pred = state
        else:
            pred = state + (dt / dt_prev) * (state - prev_state)
        new, ok, res = step(state, np.clip(pred, 0.0, 1.0), dt)
        lte = 0.0
        if ok and prev_state is not None:
            lte = dt / (2.0 * dt + dt_prev) * float(np.max(lay.weights(new) * np.abs(new - pred)))
        if replay is None and ok and lte > tol:
            ok = False
        if not ok:
            if replay is not None:
                raise FipyFailure(
                    f"FiPy sweeps did not converge on the replayed step to t = {t_end:.6g} "
                    f"(dt = {dt:.3g}, residual {res:.3g})")
            rejected += 1
            dt_next = dt * (0.5 if lte == 0.0 else max(0.2, 0.9 * np.sqrt(tol / lte)))
            if dt_next < 1e-14 * tau or steps + rejected > max_steps:
                raise FipyFailure(
                    f"FiPy step size collapsed at t = {t:.6g} (dt = {dt:.3g}, residual "
                    f"{res:.3g}, densities in [{new.min():.3g}, {new.max():.3g}])")
            continue
        steps += 1
        k_sched += 1
        worst_res = max(worst_res, res)
        worst_lte = max(worst_lte, lte)
        lo, hi = min(lo, float(new.min())), max(hi, float(new.max()))
        if replay is None:
            grow = growth if lte == 0.0 else min(growth, 0.9 * np.sqrt(tol / lte))
            landed = t_end == target and dt < dt_next
            dt_next = max(dt * grow, dt_next * min(grow, 1.0)) if landed else dt * grow
        prev_state, dt_prev = state, dt
        state, t = new, t_end
        ends.append(t)
        while k_out < times.size and times[k_out] <= t:
            out[k_out] = new
            k_out += 1
    info = {"steps": steps, "sweeps": step.sweeps, "rejected": rejected, "tol": tol,
            "growth": growth, "h_max": h_max, "replayed": replay is not None,
            "sweep_tol": sweep_tol, "worst_residual": worst_res, "worst_lte": worst_lte,
            "min_rho": lo, "max_rho": hi, "rebuild": rebuild, "columns": len(lay.cols),
            "cells": n, "seconds": _time.perf_counter() - t_start,
            "schedule": np.array(ends)}
    return lay.curves(times, out, convention=convention, keep=keep_profiles, info=info)


class _Layout:
    """Columns laid end to end on one mesh: their cells, faces and the shared operators.

    Parameters
    ----------
    columns : iterable of Column
    """

    def __init__(self, columns):
        self.cols = cols = list(columns)
        sizes = [c.rho0.size for c in cols]
        self.edges = np.concatenate([[0], np.cumsum(sizes)])
        self.n = int(self.edges[-1])
        self.dx = np.concatenate([np.full(c.rho0.size, float(c.dz)) for c in cols])
        self.rho0 = np.concatenate([np.asarray(c.rho0, dtype=np.float64) for c in cols])
        self.tau = min(c.dz / c.D for c in cols)
        self.z_cell = np.concatenate([(np.arange(1, c.rho0.size + 1) - 0.5) * c.dz
                                      for c in cols])

    def _spans(self):
        return zip(self.edges[:-1], self.edges[1:], strict=True)

    def velocities(self, state):
        """Face velocities of every column (the faces between columns keep v = 0)."""
        # faces of column k are edges[k] .. edges[k+1]
        v = np.zeros(self.n + 1)
        for c, (a, b) in zip(self.cols, self._spans(), strict=True):
            v[a:b + 1] += face_velocity(state[a:b], gamma=c.gamma, D=c.D, law=c.law)
        return v

    def weights(self, state):
        """|d rho_bar / d rho_i| = rho_bar z_i dz / H per column (rho_bar = B^2 / (2H)).

        So that ``tol`` is an error of the density the suite compares.
        """
        w = np.empty(self.n)
        for a, b in self._spans():
            seg, dzs = state[a:b], self.dx[a:b]
            mass = float(seg @ dzs)
            H = float(seg @ (self.z_cell[a:b] * dzs))
            w[a:b] = (mass * mass / (2.0 * H * H)) * self.z_cell[a:b] * dzs if H > 0 else 1.0
        return w

    def residual(self, new, old, dt):
        """max_i |new_i - old_i + (dt/dz)(Phi_top - Phi_bottom)| at the iterate ``new``."""
        v = self.velocities(new)
        phi = np.zeros(self.n + 1)
        phi[1:-1] = v[1:-1] * new[1:]  # upwind: the cell above each interior face
        return float(np.max(np.abs(new - old + (dt / self.dx) * np.diff(phi))))

    def curves(self, times, out, *, convention, keep, info):
        """One :class:`Curves` per column from the states ``out`` (times x cells)."""
        result = []
        for c, (a, b) in zip(self.cols, self._spans(), strict=True):
            label = c.name or f"fipy dz={c.dz:g}"
            result.append(Curves.from_profiles(label, times, out[:, a:b], dz=c.dz,
                                               convention=convention, keep=keep,
                                               info=dict(info)))
        return result


class _ImplicitEuler:
    """The FiPy objects of a solve and one implicit Euler step made of Picard sweeps.

    Parameters
    ----------
    fp : module
        ``fipy``.
    lay : _Layout
    rebuild, sweep_tol, max_sweeps, bound_tol
        As in :func:`solve_fipy_columns`.
    """

    def __init__(self, fp, lay, *, rebuild, sweep_tol, max_sweeps, bound_tol):
        self.fp, self.lay = fp, lay
        self.rebuild, self.sweep_tol = rebuild, sweep_tol
        self.max_sweeps, self.bound_tol = max_sweeps, bound_tol
        dx = lay.dx
        mesh = (fp.Grid1D(nx=lay.n, dx=float(dx[0])) if np.all(dx == dx[0])
                else fp.Grid1D(dx=dx))
        self.rho = fp.CellVariable(mesh=mesh, value=lay.rho0.copy(), hasOld=True, name="rho")
        self.vel = fp.FaceVariable(mesh=mesh, rank=1, value=0.0)
        self.solver = fp.LinearLUSolver(tolerance=LU_TOLERANCE, criterion="RHS", iterations=10)
        self.eq = self._make_eq()
        self.sweeps = 0

    def _make_eq(self):
        fp = self.fp
        return (fp.TransientTerm(var=self.rho)
                + fp.UpwindConvectionTerm(coeff=self.vel, var=self.rho) == 0)

    def __call__(self, start, guess, dt):
        """Sweeps of one step from ``start``; returns (state, converged, residual)."""
        lay, rho = self.lay, self.rho
        rho.setValue(start)
        rho.updateOld()
        current = np.array(guess)
        rho.setValue(current)
        res = lay.residual(current, start, dt)
        for _ in range(self.max_sweeps):
            if res <= self.sweep_tol:
                break
            self.vel.setValue(lay.velocities(current)[None, :])
            if self.rebuild:
                self.eq = self._make_eq()
            self.eq.sweep(var=rho, dt=dt, solver=self.solver)
            self.sweeps += 1
            current = np.array(rho.value)
            if not np.all(np.isfinite(current)):
                res = np.inf
                break
            res = lay.residual(current, start, dt)
        ok = bool(res <= self.sweep_tol and current.min() >= -self.bound_tol
                  and current.max() <= 1.0 + self.bound_tol)
        return current, ok, res
