"""Numba kernels of the lattice equation Eq. (9): flux, analytic Jacobian, Rodas4.

Eq. (9) on sites z = 1..L (0-based arrays: ``y[i]`` is site z = i + 1)::

    dy[i]/dt = D (F[i+1] - F[i]),   F[i] = y[i] m(y[i] / (1 - y[i-1])),

with walls rho(0) = 1, rho(L+1) = 0, so ``F[0] = F[L] = 0``, and the guard
(docs/model.md): ``F[i] = 0`` where ``1 - y[i-1] <= 0`` or ``y[i] <= 0`` (the smooth limit).
The same formulas in NumPy are :func:`granlog.mobility.flux`.

Analytic Jacobian (tridiagonal). With alpha = y[i] / (1 - y[i-1]) and m' = dm/dalpha,
the face flux has the partial derivatives::

    P[i] = dF[i]/dy[i]   = m + alpha m'
    Q[i] = dF[i]/dy[i-1] = alpha^2 m'

so that ``J[i, i] = D (Q[i+1] - P[i])``, ``J[i, i+1] = D P[i+1]``,
``J[i, i-1] = -D Q[i]``. Every column of J sums to zero (the fluxes telescope), which is
why the Rosenbrock stages below conserve the mass B = sum y exactly up to round-off.

Integrator: the stiffly accurate, L-stable Rosenbrock method RODAS4 of Hairer & Wanner
(Solving ODEs II, Sect. VI.4; coefficients of their ``rodas.f``, METH = 1), order 4
with an embedded order-3 solution for error control. Each step costs one Jacobian,
one tridiagonal LU factorisation with partial pivoting (LAPACK ``dgttrf`` / ``dgtts2``
algorithm, O(L)) and six right-hand sides and six O(L) solves. Steps are chosen by the
standard controller with Gustafsson's predictive correction (as in ``rodas.f``) and
shortened to land exactly on the requested output times.

Positivity and rho <= 1: the exact solution of Eq. (9) stays in [0, 1] (at y = 0 the
outflow vanishes, at y = 1 the inflow vanishes). A numerical step may undershoot by
round-off or by the local error; after every accepted step, excursions smaller than
``PROJECT_TOL`` are moved to the neighbouring site (a negative value is filled from
the site below, an excess over 1 is pushed to the site above), which keeps the mass
exactly and changes the state by less than the error tolerance. A step that leaves
[-PROJECT_TOL, 1 + PROJECT_TOL] is rejected and retried with a smaller step.

No I/O here: :mod:`granlog.solvers.ode` drives these kernels.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numba as nb

from .common import EXPONENTIAL, FERMI, LAW_CODES, interface_gap

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    F64 = NDArray[np.float64]
    I64 = NDArray[np.int64]

__all__ = [
    "EXPONENTIAL",
    "FERMI",
    "LAW_CODES",
    "STATUS",
    "N_STATS",
    "STAT_NAMES",
    "PROJECT_TOL",
    "TINY",
    "rhs",
    "rhs_jac",
    "gt_factor",
    "gt_solve",
    "N_WORK",
    "N_CTRL",
    "rodas_step",
    "advance",
    "interface_gap",
]


#: Return codes of :func:`advance`.
STATUS = {
    0: "reached the end time",
    1: "step size collapsed below 16 ulp of the time (no further progress possible)",
    2: "too many steps",
    3: "the gap crossed the threshold during the step (event)",
}
#: Counters of :func:`advance` (int64 array ``stats``).
STAT_NAMES = (
    "steps",  # accepted steps
    "rejected",  # rejected by the error test
    "jac_evals",  # Jacobian evaluations (one per attempted step)
    "rhs_evals",  # right-hand side evaluations (stage evaluations, Jacobian pass included)
    "lu",  # tridiagonal factorisations
    "singular",  # factorisations that met a zero pivot (step reduced)
    "nonfinite",  # steps rejected for a non-finite stage or error
    "range_rejected",  # steps rejected for leaving [-PROJECT_TOL, 1 + PROJECT_TOL]
    "projected",  # accepted steps whose state was projected back onto [0, 1]
    "pivoted",  # factorisations that needed row interchanges
)
N_STATS = len(STAT_NAMES)

#: Largest excursion outside [0, 1] corrected by the mass-conserving projection.
PROJECT_TOL = 1e-9
#: Densities below this magnitude are set to 0 after each step (see ``_project``).
TINY = 1e-150

# RODAS4 (Hairer & Wanner, rodas.f METH = 1)
_GAMMA = 0.25
_A21 = 1.544
_A31 = 0.9466785280815826
_A32 = 0.2557011698983284
_A41 = 3.314825187068521
_A42 = 2.896124015972201
_A43 = 0.9986419139977817
_A51 = 1.221224509226641
_A52 = 6.019134481288629
_A53 = 12.53708332932087
_A54 = -0.6878860361058950
_C21 = -5.6688
_C31 = -2.430093356833875
_C32 = -0.2063599157091915
_C41 = -0.1073529058151375
_C42 = -9.594562251023355
_C43 = -20.47028614809616
_C51 = 7.496443313967647
_C52 = -10.24680431464352
_C53 = -33.99990352819905
_C54 = 11.70890893206160
_C61 = 8.083246795921522
_C62 = -7.981132988064893
_C63 = -31.52159432874371
_C64 = 16.31930543123136
_C65 = -6.058818238834054

_SAFE = 0.9
_FAC_MIN = 0.2  # smallest ratio h_new / h
_FAC_MAX = 6.0  # largest ratio h_new / h

_jit = nb.njit(cache=True, nogil=True, error_model="numpy")


# --------------------------------------------------------------------- model
@_jit
def _mob(alpha: float, inv_gamma: float, law: int) -> tuple[float, float]:
    """Mobility m(alpha) and its derivative m'(alpha)."""
    if law == EXPONENTIAL:
        m = math.exp(-alpha * inv_gamma)
        return m, -m * inv_gamma
    x = (alpha - 1.0) * inv_gamma
    if x > 0.0:
        e = math.exp(-x)
        m = e / (1.0 + e)
        omm = 1.0 / (1.0 + e)
    else:
        e = math.exp(x)
        m = 1.0 / (1.0 + e)
        omm = e / (1.0 + e)
    return m, -m * omm * inv_gamma


@_jit
def rhs(y: F64, D: float, inv_gamma: float, law: int, F: F64, f: F64) -> None:
    """Right-hand side of Eq. (9): ``f = D (F[1:] - F[:-1])``; face fluxes left in ``F``."""
    L = y.shape[0]
    F[0] = 0.0
    F[L] = 0.0
    if law == EXPONENTIAL:
        for i in range(1, L):
            r = y[i]
            s = 1.0 - y[i - 1]
            if r > 0.0 and s > 0.0:
                F[i] = r * math.exp(-(r / s) * inv_gamma)
            else:
                F[i] = 0.0
    else:
        for i in range(1, L):
            r = y[i]
            s = 1.0 - y[i - 1]
            if r > 0.0 and s > 0.0:
                F[i] = r * _mob(r / s, inv_gamma, law)[0]
            else:
                F[i] = 0.0
    for i in range(L):
        f[i] = D * (F[i + 1] - F[i])


@_jit
def rhs_jac(y: F64, D: float, inv_gamma: float, law: int, F: F64, P: F64, Q: F64, f: F64,
            jd: F64, jl: F64, ju: F64) -> None:
    """Right-hand side ``f`` and the three diagonals of the analytic Jacobian.

    ``jd[i] = J[i, i]``, ``ju[i] = J[i, i+1]``, ``jl[i] = J[i+1, i]`` (i = 0..L-2).
    ``F``, ``P``, ``Q`` (length L + 1) receive the face fluxes and their partials.
    """
    L = y.shape[0]
    F[0] = 0.0
    P[0] = 0.0
    Q[0] = 0.0
    F[L] = 0.0
    P[L] = 0.0
    Q[L] = 0.0
    for i in range(1, L):
        r = y[i]
        s = 1.0 - y[i - 1]
        if r > 0.0 and s > 0.0:
            alpha = r / s
            m, mp = _mob(alpha, inv_gamma, law)
            F[i] = r * m
            P[i] = m + alpha * mp
            Q[i] = alpha * alpha * mp
        else:
            F[i] = 0.0
            P[i] = 0.0
            Q[i] = 0.0
    for i in range(L):
        f[i] = D * (F[i + 1] - F[i])
        jd[i] = D * (Q[i + 1] - P[i])
    for i in range(L - 1):
        ju[i] = D * P[i + 1]
        jl[i] = -D * Q[i + 1]


# --------------------------------------------------------------------- linear algebra
@_jit
def gt_factor(dl: F64, d: F64, du: F64, du2: F64, ipiv: I64) -> tuple[int, int]:
    """LU factorisation with partial pivoting of a tridiagonal matrix, in place.

    Same algorithm as LAPACK ``dgttrf``: ``dl`` (n-1) sub-, ``d`` (n) main, ``du`` (n-1)
    super-diagonal; ``du2`` (n-2) receives the second super-diagonal of U, ``ipiv``
    the row interchanges. On return ``d`` holds the *reciprocals* of the pivots, so
    that :func:`gt_solve` multiplies instead of dividing.

    Returns
    -------
    info, npiv : int, int
        ``info`` is 0, or k + 1 when the pivot U[k, k] is exactly zero (singular);
        ``npiv`` the number of row interchanges (0 lets :func:`gt_solve` take the
        plain Thomas path).
    """
    n = d.shape[0]
    npiv = 0
    for i in range(n):
        ipiv[i] = i
    for i in range(n - 2):
        du2[i] = 0.0
    for i in range(n - 1):
        if abs(d[i]) >= abs(dl[i]):
            if d[i] != 0.0:
                fact = dl[i] / d[i]
                dl[i] = fact
                d[i + 1] = d[i + 1] - fact * du[i]
        else:
            fact = d[i] / dl[i]
            d[i] = dl[i]
            dl[i] = fact
            temp = du[i]
            du[i] = d[i + 1]
            d[i + 1] = temp - fact * d[i + 1]
            if i < n - 2:
                du2[i] = du[i + 1]
                du[i + 1] = -fact * du[i + 1]
            ipiv[i] = i + 1
            npiv += 1
    for i in range(n):
        if d[i] == 0.0:
            return i + 1, npiv
        d[i] = 1.0 / d[i]
    return 0, npiv


@_jit
def gt_solve(dl: F64, dinv: F64, du: F64, du2: F64, ipiv: I64, npiv: int,
             b: F64) -> None:
    """Solve A x = b in place with the factors of :func:`gt_factor` (LAPACK ``dgtts2``)."""
    n = dinv.shape[0]
    if npiv == 0:
        for i in range(n - 1):
            b[i + 1] -= dl[i] * b[i]
        b[n - 1] *= dinv[n - 1]
        for i in range(n - 2, -1, -1):
            b[i] = (b[i] - du[i] * b[i + 1]) * dinv[i]
        return
    for i in range(n - 1):
        if ipiv[i] == i:
            b[i + 1] -= dl[i] * b[i]
        else:
            temp = b[i]
            b[i] = b[i + 1]
            b[i + 1] = temp - dl[i] * b[i]
    b[n - 1] *= dinv[n - 1]
    if n > 1:
        b[n - 2] = (b[n - 2] - du[n - 2] * b[n - 1]) * dinv[n - 2]
    for i in range(n - 3, -1, -1):
        b[i] = (b[i] - du[i] * b[i + 1] - du2[i] * b[i + 2]) * dinv[i]


# --------------------------------------------------------------------- one step
#: Rows of the float scratch array ``work`` (shape (N_WORK, L + 1)) of :func:`rodas_step`.
N_WORK = 13


@_jit
def rodas_step(y: F64, h: float, D: float, inv_gamma: float, law: int, rtol: float,
               atol: float, jac: F64, work: F64, ipiv: I64, ynew: F64, stats: I64) -> float:
    """One RODAS4 step of size ``h`` from ``y``.

    Parameters
    ----------
    y : (L,) state at the start of the step.
    h : step size.
    jac : (4, L) ``[J[i, i], J[i+1, i], J[i, i+1], f(y)]`` from :func:`rhs_jac`.
    work : (N_WORK, L + 1) float scratch; ``ipiv`` (L,) int64 scratch.
    ynew : (L,) receives the order-4 solution.
    stats : int64 counters (see ``STAT_NAMES``).

    Returns
    -------
    float
        Scaled RMS norm of the error estimate ``u6`` (Hairer & Wanner's norm with
        ``sk = atol + rtol max(|y|, |ynew|)``); ``inf`` when non-finite; ``-1.0`` when
        the matrix ``I / (h gamma) - J`` has a zero pivot.
    """
    L = y.shape[0]
    F = work[0]
    fs = work[1, :L]
    yt = work[2, :L]
    u1 = work[3, :L]
    u2 = work[4, :L]
    u3 = work[5, :L]
    u4 = work[6, :L]
    u5 = work[7, :L]
    u6 = work[8, :L]
    dl = work[9, : L - 1]
    dd = work[10, :L]
    du = work[11, : L - 1]
    du2 = work[12, : max(L - 2, 0)]
    jd = jac[0]
    jl = jac[1]
    ju = jac[2]
    f0 = jac[3]

    fac = 1.0 / (h * _GAMMA)
    for i in range(L):
        dd[i] = fac - jd[i]
    for i in range(L - 1):
        dl[i] = -jl[i]
        du[i] = -ju[i]
    stats[4] += 1
    info, npiv = gt_factor(dl, dd, du, du2, ipiv)
    if info != 0:
        stats[5] += 1
        return -1.0
    if npiv > 0:
        stats[9] += 1
    inv_h = 1.0 / h
    # stage 1
    for i in range(L):
        u1[i] = f0[i]
    gt_solve(dl, dd, du, du2, ipiv, npiv, u1)
    # stage 2
    for i in range(L):
        yt[i] = y[i] + _A21 * u1[i]
    rhs(yt, D, inv_gamma, law, F, fs)
    for i in range(L):
        u2[i] = fs[i] + (_C21 * inv_h) * u1[i]
    gt_solve(dl, dd, du, du2, ipiv, npiv, u2)
    # stage 3
    for i in range(L):
        yt[i] = y[i] + _A31 * u1[i] + _A32 * u2[i]
    rhs(yt, D, inv_gamma, law, F, fs)
    for i in range(L):
        u3[i] = fs[i] + inv_h * (_C31 * u1[i] + _C32 * u2[i])
    gt_solve(dl, dd, du, du2, ipiv, npiv, u3)
    # stage 4
    for i in range(L):
        yt[i] = y[i] + _A41 * u1[i] + _A42 * u2[i] + _A43 * u3[i]
    rhs(yt, D, inv_gamma, law, F, fs)
    for i in range(L):
        u4[i] = fs[i] + inv_h * (_C41 * u1[i] + _C42 * u2[i] + _C43 * u3[i])
    gt_solve(dl, dd, du, du2, ipiv, npiv, u4)
    # stage 5
    for i in range(L):
        yt[i] = y[i] + _A51 * u1[i] + _A52 * u2[i] + _A53 * u3[i] + _A54 * u4[i]
    rhs(yt, D, inv_gamma, law, F, fs)
    for i in range(L):
        u5[i] = fs[i] + inv_h * (_C51 * u1[i] + _C52 * u2[i] + _C53 * u3[i] + _C54 * u4[i])
    gt_solve(dl, dd, du, du2, ipiv, npiv, u5)
    # stage 6: the embedded order-3 solution is yt + u5
    for i in range(L):
        yt[i] = yt[i] + u5[i]
    rhs(yt, D, inv_gamma, law, F, fs)
    for i in range(L):
        u6[i] = fs[i] + inv_h * (
            _C61 * u1[i] + _C62 * u2[i] + _C63 * u3[i] + _C64 * u4[i] + _C65 * u5[i]
        )
    gt_solve(dl, dd, du, du2, ipiv, npiv, u6)
    stats[3] += 5
    # order-4 solution; u6 is the difference to the order-3 one
    err = 0.0
    for i in range(L):
        yn = yt[i] + u6[i]
        ynew[i] = yn
        sk = atol + rtol * max(abs(y[i]), abs(yn))
        e = u6[i] / sk
        err += e * e
    err = math.sqrt(err / L)
    if not math.isfinite(err):
        return math.inf
    return err


@_jit
def _active(y: F64) -> int:
    """Number of sites up to the top-most non-zero one (at least 2)."""
    for i in range(y.shape[0] - 1, -1, -1):
        if y[i] != 0.0:
            return max(i + 1, min(2, y.shape[0]))
    return min(2, y.shape[0])


@_jit
def _in_range(y: F64, tol: float) -> bool:
    for i in range(y.shape[0]):
        v = y[i]
        if not (v >= -tol and v <= 1.0 + tol):
            return False
    return True


@_jit
def _project(y: F64) -> bool:
    """Move small excursions outside [0, 1] to a neighbour; mass kept. True if any.

    Also flushes |y| < TINY to 0 (a change of the mass below L * 1e-150): decayed tails
    above the interface would otherwise become subnormal numbers, which are slow.
    """
    L = y.shape[0]
    moved = False
    for i in range(L):
        if abs(y[i]) < TINY:
            y[i] = 0.0
    # negative values are filled from below (top to bottom sweep, deficits cascade down
    # until a site with mass absorbs them)
    for i in range(L - 1, 0, -1):
        if y[i] < 0.0:
            y[i - 1] += y[i]
            y[i] = 0.0
            moved = True
    # excess over 1 is pushed upwards
    for i in range(L - 1):
        if y[i] > 1.0:
            y[i + 1] += y[i] - 1.0
            y[i] = 1.0
            moved = True
    return moved


#: Length of the ``ctrl`` array of :func:`advance`.
N_CTRL = 5


@_jit
def _keep(ctrl: F64, reject: bool, need_jac: bool) -> None:
    """Store the loop state of :func:`advance` in ``ctrl`` for the next call."""
    ctrl[3] = 1.0 if reject else 0.0
    ctrl[4] = 0.0 if need_jac else 1.0


@_jit
def advance(y: F64, t: float, t_end: float, h: float, hmax: float, D: float, gamma: float,
            law: int, rtol: float, atol: float, max_steps: int, jac: F64, work: F64,
            ipiv: I64, ynew: F64, stats: I64, ctrl: F64, watch_gap: bool,
            gap_threshold: float, threshold: float) -> tuple[int, float, float]:
    """Integrate Eq. (9) from ``t`` to ``t_end`` with RODAS4, updating ``y`` in place.

    Parameters
    ----------
    y : (L,) float64 state at time ``t``; on return the state at the returned time.
    t, t_end : start and end time (model time).
    h : proposed step size; ``hmax`` the largest step allowed.
    D, gamma, law : model parameters (``law`` one of ``LAW_CODES``).
    rtol, atol : error tolerances.
    max_steps : limit on attempted steps within this call.
    jac, work, ipiv, ynew : scratch arrays, shapes (4, L), (N_WORK, L + 1), (L,), (L,).
    stats : int64 counters (``STAT_NAMES``), accumulated.
    ctrl : float64 (N_CTRL,) state kept across calls: ``[h_acc, err_acc, n_acc,
        rejected, jac_valid]`` (last accepted step and its error for Gustafsson's
        predictive controller; whether the last attempt was rejected, and whether the
        Jacobian in ``jac`` is that of the current ``y``), so that integrating in
        several calls (budgets of ``max_steps``) takes exactly the steps of one call.
    watch_gap : if true, stop before a step across which the interface gap rises through
        ``gap_threshold`` from below (status 3); the interface is the top-most site with
        y > ``threshold``.

    Returns
    -------
    status, t, h : int, float, float
        ``status`` as in ``STATUS``; ``t`` the time reached (``t_end`` on success, the
        start of the crossing step for status 3); ``h`` the next proposed step size
        (for status 3, the size of the step that crosses).
    """
    L = y.shape[0]
    inv_gamma = 1.0 / gamma
    eps = 2.220446049250313e-16
    reject = ctrl[3] != 0.0
    need_jac = ctrl[4] == 0.0
    n = _active(y)  # the active part (recomputed with the Jacobian after every step)
    ya = y[:n]
    yna = ynew[:n]
    prev_gap = 0.0
    if watch_gap:
        prev_gap = interface_gap(y, threshold)[1]
    range_tol = max(PROJECT_TOL, atol)
    attempts = 0
    while t < t_end:
        if attempts >= max_steps:
            _keep(ctrl, reject, need_jac)
            return 2, t, h
        attempts += 1
        hmin = 16.0 * eps * abs(t)
        if h <= hmin or not (h > 0.0):
            _keep(ctrl, reject, need_jac)
            return 1, t, h
        hh = min(h, hmax)
        last = False
        if t + 1.0001 * hh >= t_end:
            hh = t_end - t
            last = True
        if need_jac:
            # sites above the top-most non-zero one are exactly stationary (no inflow,
            # nothing to lose): integrate only the active part y[:n]
            n = _active(y)
            ya = y[:n]
            yna = ynew[:n]
            rhs_jac(ya, D, inv_gamma, law, work[0], work[1], work[2], jac[3], jac[0],
                    jac[1, : n - 1], jac[2, : n - 1])
            stats[2] += 1
            stats[3] += 1
            need_jac = False
        err = rodas_step(ya, hh, D, inv_gamma, law, rtol, atol, jac, work, ipiv, yna, stats)
        if err < 0.0:  # zero pivot: shrink the step (the matrix tends to I/(h gamma))
            h = 0.25 * hh
            reject = True
            continue
        if not math.isfinite(err):
            stats[6] += 1
            h = 0.25 * hh
            reject = True
            continue
        if err <= 1.0 and not _in_range(yna, range_tol):
            stats[7] += 1
            h = 0.5 * hh
            reject = True
            continue
        fac = max(1.0 / _FAC_MAX, min(1.0 / _FAC_MIN, err**0.25 / _SAFE))
        hnew = hh / fac
        if err <= 1.0:
            for i in range(n, L):
                ynew[i] = y[i]
            if watch_gap:
                g = interface_gap(ynew, threshold)[1]
                if prev_gap < gap_threshold <= g:
                    _keep(ctrl, reject, need_jac)
                    return 3, t, hh
                prev_gap = g
            if ctrl[2] > 0.0:
                facgus = (ctrl[0] / hh) * (err * err / ctrl[1]) ** 0.25 / _SAFE
                facgus = max(1.0 / _FAC_MAX, min(1.0 / _FAC_MIN, facgus))
                fac = max(fac, facgus)
                hnew = hh / fac
            ctrl[0] = hh
            ctrl[1] = max(1e-2, err)
            ctrl[2] += 1.0
            stats[0] += 1
            for i in range(n):
                y[i] = ynew[i]
            if _project(ya):
                stats[8] += 1
            need_jac = True
            if reject:
                hnew = min(hnew, hh)
            reject = False
            if last:
                t = t_end
                if hh < h:  # the step was cut to land on t_end: keep the longer proposal
                    hnew = max(hnew, h)
            else:
                t = t + hh
            h = hnew
        else:
            stats[1] += 1
            if ctrl[2] == 0.0:
                hnew = 0.1 * hh
            reject = True
            h = hnew
    _keep(ctrl, reject, need_jac)
    return 0, t, h
