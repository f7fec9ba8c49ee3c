"""Driver of the lattice equation Eq. (9) in continuous time (``solver = "ode"``).

Eq. (9), d rho(z)/dt = D (F(z+1) - F(z)), is integrated for each seed by the compiled
RODAS4 Rosenbrock integrator of :mod:`granlog.kernels.ode` (stiffly accurate, L-stable,
order 4 with an embedded order-3 error estimate) with the analytic tridiagonal
Jacobian and a pivoted O(L) tridiagonal LU. The step size is controlled by ``rtol`` and
``atol`` and each output time is landed on exactly: no work is spent at times nobody
asked for, and there is no interpolation error at the outputs. Python runs once per
output time and seed, never per step. With a schedule of gamma and D, each breakpoint
is landed on exactly too, and the parameters change there (the right-hand side has a
jump in time, which the integrator never steps across).

See ``docs/solvers.md`` for the measured work-precision data and limits.
"""

from __future__ import annotations

import math
from typing import NoReturn

import numpy as np
import numpy.typing as npt

from ..errors import SceneError
from ..kernels import ode as K
from ..observables import center_of_mass, gap, interface, mean_density
from .base import Problem, Progress, SolverFailure, SolverResult

__all__ = ["OdeSolver", "SOLVER", "solve_ode", "OdeIntegrator", "METHOD", "MASS_TOL",
           "MAX_STEPS"]

#: Short description stored in the dataset attrs.
METHOD = (
    "RODAS4 Rosenbrock (Hairer & Wanner), analytic tridiagonal Jacobian, pivoted "
    "tridiagonal LU, steps landing on the output times"
)
#: Largest relative drift of the mass B tolerated before the run is declared failed.
MASS_TOL = 1e-10
#: Largest number of attempted steps for one seed.
MAX_STEPS = 20_000_000
#: Work of one compiled call, in site-steps (attempted steps x L): ~0.1-0.2 s.
STEP_SITES_PER_CALL = 2_000_000
#: During the search of the gap origin the step is at most max(ORIGIN_HMAX / D,
#: ORIGIN_HREL * t), so that a short excursion of the gap above the threshold is not
#: stepped over (the map looks at every unit step).
ORIGIN_HMAX = 1.0
ORIGIN_HREL = 1e-3
#: Relative accuracy of the bisection that locates the gap origin.
ORIGIN_TOL = 1e-10


class OdeIntegrator:
    """State and scratch of one RODAS4 integration of Eq. (9) (one seed).

    Parameters
    ----------
    y0 : ndarray, shape (L,)
        Initial densities (copied).
    D, gamma : float
        Model parameters.
    mobility : {"exponential", "fermi"}
        Mobility law.
    rtol, atol : float
        Error tolerances of the step-size control.
    t0 : float
        Model time of ``y0``.
    schedule : (t, gamma, D), optional
        Piecewise-constant parameters (as :meth:`granlog.solvers.base.Problem.segments`;
        they replace ``D`` and ``gamma``): absolute breakpoints ``t`` (K,) and the values
        (K + 1,) in force on each segment. Every breakpoint is a time the integrator
        lands on exactly (like an output time); the parameters change there and the
        Jacobian is recomputed. A breakpoint within 16 ulp of a time that is landed on
        anyway (an output time) switches there.

    Attributes
    ----------
    y : ndarray
        Current state (updated in place).
    t : float
        Current model time.
    stats : ndarray of int64
        Counters, named by :data:`granlog.kernels.ode.STAT_NAMES`.
    """

    def __init__(self, y0: npt.ArrayLike, D: float, gamma: float, mobility: str, rtol: float,
                 atol: float, t0: float = 0.0,
                 schedule: tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike] | None = None
                 ) -> None:
        self.y = np.array(y0, dtype=np.float64, copy=True)
        L = self.y.shape[0]
        self.D = float(D)
        self.gamma = float(gamma)
        if schedule is None:
            schedule = ([], [gamma], [D])
        bt, gs, ds = (np.asarray(x, dtype=np.float64) for x in schedule)
        self.breaks = bt
        self.break_gamma = gs
        self.break_D = ds
        #: index of the segment in force at :attr:`t`
        self.segment = -1
        self.law = K.LAW_CODES[mobility]
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.t = float(t0)
        self.h = 1e-3 / self.D
        self.jac = np.zeros((4, L))
        self.work = np.zeros((K.N_WORK, L + 1))
        self.ipiv = np.zeros(L, dtype=np.int64)
        self.ynew = np.zeros(L)
        self.stats = np.zeros(K.N_STATS, dtype=np.int64)
        self.ctrl = np.zeros(K.N_CTRL)
        # attempted steps per compiled call: about 0.1-0.2 s of work, so that Ctrl-C
        # is seen between calls (the steps taken do not depend on it)
        self.steps_per_call = max(16, int(STEP_SITES_PER_CALL // max(L, 1)))
        self._switch()

    # ------------------------------------------------------------------ schedule
    def _close(self, a: float, b: float) -> bool:
        """Closer than float64 can step (16 ulp): the same time for the integrator."""
        return bool(abs(a - b) <= 16.0 * np.finfo(np.float64).eps * max(abs(a), abs(b)))

    def _switch(self) -> None:
        """Take the parameters in force at :attr:`t` (breakpoints <= t, or within 16 ulp)."""
        k = int(np.searchsorted(self.breaks, self.t, side="right"))
        while k < self.breaks.size and self._close(self.breaks[k], self.t):
            k += 1
        if k == self.segment:
            return
        first = self.segment < 0
        self.segment = k
        D, gamma = float(self.break_D[k]), float(self.break_gamma[k])
        if first:
            self.D, self.gamma = D, gamma
            return
        if D != self.D or gamma != self.gamma:
            self.D, self.gamma = D, gamma
            # the right-hand side changed: a new Jacobian, no rejection carried over; the
            # step size and the controller's history are kept (the error test decides)
            self.ctrl[3] = 0.0
            self.ctrl[4] = 0.0

    def next_break(self) -> float:
        """The first breakpoint after :attr:`t` (inf if none)."""
        k = self.segment
        return float(self.breaks[k]) if k < self.breaks.size else math.inf

    def _call(self, t_end: float, hmax: float, watch_gap: bool = False,
              gap_threshold: float = 1.0, threshold: float = 0.0) -> tuple[int, float, float]:
        """Integrate towards ``t_end`` in compiled calls of bounded work (see __init__)."""
        t, h = self.t, self.h
        while True:
            attempted = int(self.stats[0] + self.stats[1])
            budget = max(MAX_STEPS - attempted, 1)
            chunk = min(budget, self.steps_per_call)
            status, t, h = K.advance(
                self.y, t, float(t_end), h, float(hmax), self.D, self.gamma, self.law,
                self.rtol, self.atol, chunk, self.jac, self.work, self.ipiv, self.ynew,
                self.stats, self.ctrl, watch_gap, float(gap_threshold), float(threshold),
            )
            if status == 2 and chunk < budget:
                continue  # this call's share is done; Python sees Ctrl-C here
            return int(status), float(t), float(h)

    def _fail(self, status: int, t: float, h: float, what: str) -> NoReturn:
        y = self.y
        b = int(interface(y))
        raise SolverFailure(
            f"{what}: RODAS4 stopped at t = {t!r} ({K.STATUS.get(status, status)}; last "
            f"step size h = {h:.3g}, rtol = {self.rtol:g}, atol = {self.atol:g}; "
            f"{int(self.stats[0])} steps, {int(self.stats[1])} rejected, "
            f"{int(self.stats[5])} singular, {int(self.stats[6])} non-finite, "
            f"{int(self.stats[7])} out of [0, 1]; state: min rho = {y.min():.3g}, "
            f"max rho = {y.max():.6g}, interface b = {b})",
            time=t,
        )

    def advance_to(self, t_end: float, what: str = "ode") -> None:
        """Integrate to ``t_end`` exactly; raise :class:`SolverFailure` if it cannot.

        Lands on every breakpoint of the schedule on the way, and switches the
        parameters there (also at ``t_end`` itself, when it is a breakpoint).
        """
        while True:
            bp = self.next_break()
            if bp >= t_end or self._close(bp, t_end):
                break
            self._advance_plain(bp, what)
            self._switch()
        self._advance_plain(t_end, what)
        self._switch()

    def _advance_plain(self, t_end: float, what: str) -> None:
        if t_end <= self.t:
            return
        status, t, h = self._call(t_end, math.inf)
        if status != 0:
            self.t = t
            self._fail(status, t, h, what)
        self.t, self.h = float(t_end), h

    def find_gap_origin(self, gap_threshold: float, threshold: float, t_limit: float,
                        what: str = "ode") -> float:
        """Integrate until the interface gap first rises through ``gap_threshold``.

        The gap is rho(b) - rho(b+1) at the interface b, the top-most site with
        rho > ``threshold``. Accepted steps are watched for gap(t_n) < thr <= gap(t_n+1)
        (steps capped at max(ORIGIN_HMAX / D, ORIGIN_HREL t)); the crossing is then
        located by bisection on the step size of steps re-taken from the last accepted
        state, to ORIGIN_TOL relative. The state is left at the located time.

        Returns
        -------
        float
            The absolute model time of the origin.
        """
        t_limit = float(t_limit)
        while True:
            hmax = max(ORIGIN_HMAX / self.D, ORIGIN_HREL * self.t)
            # a search call never crosses a breakpoint: it stops there and switches
            t_end = min(t_limit, self.t + 50.0 * hmax, self.next_break())
            status, t, h = self._call(t_end, hmax, True, gap_threshold, threshold)
            if status == 3:
                self.t = t
                return self._bisect_origin(h, gap_threshold, threshold)
            if status != 0:
                self.t = t
                self._fail(status, t, h, what + " (gap origin search)")
            self.t, self.h = t, h
            self._switch()
            if self.t >= t_limit:
                raise SolverFailure(
                    f"{what}: the interface gap did not rise to gap_threshold = "
                    f"{gap_threshold} within origin_max = {t_limit:g}; lower gap_threshold "
                    "or raise origin_max",
                    time=self.t,
                )

    def _bisect_origin(self, h_cross: float, thr: float, threshold: float) -> float:
        lo, hi = 0.0, h_cross
        y_hi = self._trial(hi)
        tol = ORIGIN_TOL * max(1.0, self.t)
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            ym = self._trial(mid)
            b = int(interface(ym, threshold))
            g = float(gap(ym, b))
            if g >= thr:
                hi, y_hi = mid, ym
            else:
                lo = mid
        self.y[:] = y_hi
        self.t = self.t + hi
        self.h = h_cross
        self.ctrl[3:] = 0.0  # the trials used the scratch: start the next call fresh
        self._switch()
        return self.t

    def _trial(self, h: float) -> npt.NDArray[np.float64]:
        """One RODAS4 step of size ``h`` from the current state (state unchanged)."""
        y = self.y.copy()
        t_end = self.t + h
        ctrl = self.ctrl.copy()
        ctrl[3:] = 0.0  # a fresh start: not after a rejection, Jacobian to be computed
        stats = self.stats.copy()
        status, t, _ = K.advance(
            y, self.t, t_end, h, h, self.D, self.gamma, self.law, self.rtol, self.atol,
            1000, self.jac, self.work, self.ipiv, self.ynew, stats, ctrl, False, 1.0, 0.0,
        )
        if status != 0:
            self._fail(status, t, h, "ode (gap origin bisection)")
        return y


def _check_times(times: npt.NDArray[np.float64], t_base: float,
                 seed: int) -> npt.NDArray[np.float64]:

    """Absolute output times must be distinct in float64 and steppable."""
    ta = t_base + times
    if ta.size > 1:
        d = np.diff(ta)
        bad = np.flatnonzero(d <= 16 * np.finfo(np.float64).eps * np.abs(ta[1:]))
        if bad.size:
            k = int(bad[0])
            raise SceneError(
                f"times: output times {times[k]!r} and {times[k + 1]!r} (absolute "
                f"{ta[k]!r}, {ta[k + 1]!r} for seed {seed}) are closer than float64 "
                "can resolve at that time: allowed spacing > 16 ulp of the time"
            )
    return ta


def solve_ode(problem: Problem, progress: Progress | None = None) -> SolverResult:
    """Integrate the lattice equation Eq. (9) for every seed; observables at ``times``.

    Parameters
    ----------
    problem : Problem
        Uses ``rho0`` (copied), ``times`` (relative to the origin, sorted, >= 0),
        ``seeds``, ``t_start``, ``mass``, ``D, gamma, mobility, rtol, atol, origin,
        gap_threshold, interface_threshold, origin_max, profiles``.
    progress : callable, optional
        ``progress(dt)`` is called with the model time advanced (divided by the number
        of seeds, which run one after the other), so that the total is ``times[-1]``.

    Returns
    -------
    SolverResult
        ``density = B^2 / (2 H)`` (Eq. (12)), H, interface, gap at every output time,
        ``rho_last``/``t_last`` at the last one; ``t_origin`` when origin = "gap",
        located by bisection of re-taken RODAS4 steps to 1e-10 relative (see
        :meth:`OdeIntegrator.find_gap_origin`); attrs with the step statistics summed
        over seeds.

    Raises
    ------
    SolverFailure
        When the integrator cannot go on (step-size collapse, too many steps), when the
        gap origin is not reached within ``origin_max``, or when the mass drifts by more
        than ``MASS_TOL`` relative; the message gives the time reached and the
        diagnosis.
    SceneError
        When output times cannot be resolved in float64.

    Notes
    -----
    Positivity and rho <= 1 (see :mod:`granlog.kernels.ode`): the guarded flux is 0
    where rho(z) <= 0 or 1 - rho(z-1) <= 0; a step leaving [-max(1e-9, atol),
    1 + max(1e-9, atol)] is rejected; smaller excursions are moved to the neighbouring
    site after the step, which conserves the mass. RODAS4 conserves the mass exactly
    (every column of the Jacobian sums to zero), so B drifts only by round-off.
    """
    rho0, times = problem.rho0, problem.times
    n, L = rho0.shape
    T = times.size
    seeds = list(problem.seeds)
    base = problem.t_start
    B = problem.start_mass()

    H = np.empty((n, T))
    iface = np.empty((n, T), dtype=np.int64)
    gp = np.empty((n, T))
    prof = np.empty((n, T, L)) if problem.profiles else None
    rho_last = np.empty((n, L))
    t_last = np.empty(n)
    t_origin = np.empty(n) if problem.origin == "gap" else None
    stats = np.zeros((n, K.N_STATS), dtype=np.int64)
    bt, gs, ds = problem.segments()
    schedule = None if bt.size == 0 else (bt, gs, ds)
    drift = np.zeros(n)
    h_over_t = np.zeros(n)

    for j in range(n):
        what = f"ode, seed {seeds[j]}"
        it = OdeIntegrator(rho0[j], problem.D, problem.gamma, problem.mobility, problem.rtol,
                           problem.atol, t0=base[j], schedule=schedule)
        t0 = float(base[j])
        if t_origin is not None:
            t0 = it.find_gap_origin(problem.gap_threshold, problem.interface_threshold,
                                    base[j] + problem.origin_max, what=what)
            t_origin[j] = t0
        ta = _check_times(times, t0, seeds[j])
        prev = 0.0
        for k in range(T):
            it.advance_to(ta[k], what=what)
            y = it.y
            H[j, k] = center_of_mass(y)
            b = interface(y, problem.interface_threshold)
            iface[j, k] = b
            gp[j, k] = gap(y, b)
            if prof is not None:
                prof[j, k] = y
            if progress is not None and times[k] > prev:
                progress((times[k] - prev) / n)
                prev = times[k]
        mass_now = float(np.sum(it.y))
        drift[j] = abs(mass_now - B[j]) / max(B[j], 1e-300)
        if drift[j] > MASS_TOL:
            raise SolverFailure(
                f"{what}: the mass drifted by {drift[j]:.3g} relative (B = {B[j]!r} -> "
                f"{mass_now!r}) by t = {it.t!r}, above the tolerance {MASS_TOL:g}",
                seed=seeds[j], time=it.t,
            )
        rho_last[j] = it.y
        t_last[j] = ta[-1]
        stats[j] = it.stats
        h_over_t[j] = it.h / it.t if it.t > 0 else math.nan

    tot = stats.sum(axis=0)
    attrs = {"method": METHOD, "rtol": float(problem.rtol), "atol": float(problem.atol),
             "max_mass_drift": float(drift.max()),
             # next proposed step over the time reached (smallest over seeds): a
             # collapsing step size would show here
             "h_over_t_last": float(min((v for v in h_over_t if v == v), default=math.nan))}
    for name, v in zip(K.STAT_NAMES, tot, strict=True):
        attrs[name] = int(v)
    if t_origin is not None:
        attrs["t_origin_method"] = (
            "bisection of re-taken RODAS4 steps from the last accepted state, "
            f"relative accuracy {ORIGIN_TOL:g}"
        )
    return SolverResult(
        time=times.copy(),
        density=mean_density(B[:, None], H),
        H=H,
        interface=iface,
        gap=gp,
        mass=B,
        rho_last=rho_last,
        t_last=t_last,
        rho=prof,
        t_origin=t_origin,
        attrs=attrs,
        extra={
            "ode_steps": (("seed",), stats[:, 0].copy(),
                          {"long_name": "accepted RODAS4 steps", "units": "1"}),
            "ode_rejected": (("seed",), stats[:, 1].copy(),
                             {"long_name": "rejected RODAS4 steps", "units": "1"}),
        },
    )


class OdeSolver:
    """The lattice equation Eq. (9) by RODAS4 (``solver = "ode"``): see :func:`solve_ode`."""

    name = "ode"

    def solve(self, problem: Problem, progress: Progress | None = None) -> SolverResult:
        return solve_ode(problem, progress)


#: The registered instance.
SOLVER = OdeSolver()
