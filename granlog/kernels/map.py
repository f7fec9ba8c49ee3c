"""Numba kernels of the exact lattice map, Eq. (10).

    rho(z, t+1) = rho(z, t) + D (F(z+1, t) - F(z, t)),   F(z) = rho(z) m(rho(z) / (1 - rho(z-1)))

with walls rho(0) = 1 and rho(L+1) = 0 (so F(1) = F(L+1) = 0) and the guard
F = 0 where 1 - rho(z-1) <= 0 or rho(z) <= 0. Arrays are 0-based: ``rho[i]`` is
site z = i + 1 and ``F[i]`` the flux through the bottom face of site i + 1.

The kernels work on a batch of seeds ``rho[n, L]`` in place, blocks of seeds spread
over ``numba.get_num_threads()`` threads; each seed is independent, so results do not
depend on the number of threads. The Python driver (:mod:`granlog.solvers.map`) calls
:func:`advance` once per output interval (in calls of bounded work), never per step.
A ``schedule`` of gamma and D (piecewise constant in absolute step) is applied inside
the compiled call: the steps of each segment run as one call of the step loop with that
segment's constants, so a run with a schedule has the throughput of a plain run
(``benchmarks/map_throughput.py``) and a schedule of one segment is bitwise plain.

How the step is made fast (``docs/benchmarks.md`` has the measurements)
----------------------------------------------------------------------
* :func:`advance` splits the seeds over threads (a pool of Python threads running the
  compiled kernel without the GIL; :func:`advance_prange` is the ``prange`` twin),
  copies each seed into a buffer with the two walls as sites,
  ``buf = [1, rho(1), ..., rho(L), 0]``, and runs all ``nsteps`` steps in one compiled
  function (no call per step, constants hoisted out of the step loop).
* One step is one fused, branch-free loop over the faces i = 0..L (0..top, see below):
  the flux F_i = flux(buf[i+1], buf[i]) is computed from old values and site i is updated
  at once, ``buf[i] += D (F_i - F_{i-1})``, with F_{i-1} carried in a register. The wall
  faces need no special case: s = 1 - 1 = 0 at the bottom and r = 0 at the top give
  F = 0 through the guard, and buf[0] stays exactly 1. LLVM vectorises the loop
  (512-bit vectors where the machine has AVX-512, see
  :func:`granlog.kernels.fastmath.prefer_wide_vectors`); only ``rho`` is streamed, so
  the working set is 8 L bytes per seed.
* The mobility uses the hand-written :func:`granlog.kernels.fastmath.exp_nonpositive`
  (within 1 ulp of libm, denormals and underflow included) instead of libm ``exp``,
  an opaque call that LLVM cannot vectorise.
* The guard is a select (``F = r e`` where ``r > 0`` and ``1 - rho(z-1) > 0``, else 0)
  computed on every site, so no branch depends on the data; divisions by a zero or
  negative void happen in lanes that the select discards (``error_model="numpy"``).
* Only the occupied part of the column is updated (:data:`TRACK_TOP`). Matter only
  flows down, so a site that is +0.0 under +0.0 sites has F = 0 on both faces (the guard
  r > 0) and stays +0.0 bit for bit: ``+0 + D * (0 - 0)`` is +0 for every finite D. Each
  seed keeps ``top``, the top-most site that is not +0.0 (bits all zero: -0.0, denormals,
  negative values and NaN count as occupied), found once per call by a scan from z = L
  down; a step runs the fused loop over the faces 0..top only (the last face reads the
  +0.0 above: F = 0), and after each step one scalar test lowers ``top`` while
  ``buf[top]`` is +0.0. That test costs one load per step (~1 ns against ~500 ns of
  the step), keeps ``top`` exact at every step (a recount every K steps would update up
  to K steps of sites already empty) and its downward moves total at most L per call.
  The loop bound ``top + 1`` is a runtime trip count like L was, so the loop is
  vectorised the same way (same 512-bit body, a scalar or masked remainder whose
  arithmetic is the same IEEE operations, no fast-math); every site at or below ``top``
  sees exactly the operations of the full column, those above none, and the results
  are bitwise those of granlog 0.1 (``tests/test_kernel_map.py`` compares against
  ``TRACK_TOP = False``, the full column, on random states; the shipped scenes are
  checked against digests written by 0.1.0). The same top bounds the gap-origin search
  (the interface scan starts at ``top``) and :func:`reduce_observables` (H, interface,
  range check). On the paper scene (L = 1024, uniform [0, 1], gamma = D = 1) the top is
  617-645 sites at the gap origin and 553-576 at t = 1e5 (seeds 0-3): a step of that
  state costs 0.56-0.58 of a step of a full column.
* The range check of ``check_range`` is a vectorised count, inside the same loop, of
  sites outside [-RANGE_TOL, 1 + RANGE_TOL] (NaN included); only when it is non-zero
  is the first bad site searched.
* No fast-math flags: every rounding is the one written in the source, so the result
  is the plain formula's up to the 1-ulp differences of ``exp`` (measured: ~4e-13
  relative after 1e6 steps at L = 1024, ``benchmarks/map_throughput.py``).

The operations per site are those of the plain formula: ``s = 1 - rho(z-1)``,
``q = rho(z) / s``, ``F = rho(z) * exp(q * (-1/gamma))`` (Fermi:
``y = (q - 1) * (1/gamma)``, ``e = exp(-|y|)``, ``F = rho(z) * (e / (1 + e))`` for
y > 0 and ``rho(z) / (1 + e)`` otherwise) and ``rho + D * (F(z+1) - F(z))``.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any, NamedTuple, TypeAlias

import numba as nb
import numpy as np

from .common import EXPONENTIAL, FERMI, LAW_CODES
from .common import interface_gap as _interface_gap
from .fastmath import (
    FTZ_DAZ,
    exp_nonpositive,
    float_bits,
    get_mxcsr,
    prefer_wide_vectors,
    set_mxcsr,
)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

    F64 = NDArray[np.float64]
    I64 = NDArray[np.int64]
    #: A schedule as :func:`prepare_schedule` takes it.
    ScheduleLike: TypeAlias = "KernelSchedule | tuple[ArrayLike, ArrayLike, ArrayLike]"

__all__ = [
    "EXPONENTIAL",
    "FERMI",
    "FLUSH_DENORMALS",
    "KernelSchedule",
    "LAW_CODES",
    "RANGE_TOL",
    "TRACK_TOP",
    "advance",
    "advance_prange",
    "find_gap_origin",
    "flux_pass",
    "occupied_height",
    "prepare_schedule",
    "reduce_observables",
    "step_once",
    "update_pass",
]


#: A density further than this outside [0, 1] counts as unstable.
RANGE_TOL = 1e-9

#: Flush denormals to zero inside :func:`advance`, :func:`advance_prange` and
#: :func:`find_gap_origin` (the MXCSR FTZ and DAZ bits, set for the duration of the
#: kernel on its own threads and restored after). Densities and fluxes below 2.2e-308
#: become 0, which changes no value above that; without it, states of D < 1 runs, whose
#: empty sites decay through the denormals, run ~40x slower (every implementation does,
#: numpy and libm loops included: ``docs/benchmarks.md``). Set to False for
#: IEEE-denormal arithmetic; :func:`step_once`, :func:`flux_pass` and
#: :func:`update_pass` never flush.
FLUSH_DENORMALS = True

#: Update each seed only up to its top-most occupied site (and the face above it) in
#: :func:`advance`, :func:`advance_prange`, :func:`find_gap_origin` and
#: :func:`reduce_observables`. Bitwise the same results (the sites above stay exactly 0
#: in the full loop as well); False runs the full column of granlog 0.1 (for tests and
#: the benchmark's old-against-new comparison).
TRACK_TOP = True
_FTZ_DAZ = np.uint32(FTZ_DAZ)
_LO = -RANGE_TOL
_HI = 1.0 + RANGE_TOL

_jit = nb.njit(cache=True, nogil=True, error_model="numpy")
_ijit = nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
_pjit = nb.njit(cache=True, nogil=True, parallel=True, error_model="numpy")


# ---------------------------------------------------------------- fluxes of one face


@_ijit
def _face_exponential(r: float, below: float, neg_inv_gamma: float) -> float:
    """Guarded F = r exp(-(r / s) / gamma), s = 1 - below (Eq. (5) mobility)."""
    s = 1.0 - below
    q = r / s
    f = r * exp_nonpositive(q * neg_inv_gamma)
    return f if (r > 0.0) & (s > 0.0) else 0.0


@_ijit
def _face_fermi(r: float, below: float, inv_gamma: float) -> float:
    """Guarded F = r / (1 + exp((r / s - 1) / gamma)), s = 1 - below (Fermi mobility)."""
    s = 1.0 - below
    y = (r / s - 1.0) * inv_gamma
    pos = y > 0.0
    e = exp_nonpositive(-abs(y))
    # y > 0: r * (e / (1 + e));  y <= 0: r / (1 + e), with e = exp(-|y|)
    a = (e if pos else r) / (1.0 + e)
    f = r * a if pos else a
    return f if (r > 0.0) & (s > 0.0) else 0.0


@_ijit
def _in_range(v: float) -> bool:
    return (v >= _LO) & (v <= _HI)


# ---------------------------------------------------------------- many steps, one seed


@_ijit
def _lower_top(buf: F64, top: int) -> int:
    """Move ``top`` down past the sites of ``buf`` that are +0.0 exactly (bits all 0).

    -0.0, denormals, negative values and NaN count as occupied: only a +0.0 site under
    +0.0 sites stays +0.0 bit for bit in the full-column step.
    """
    while top > 0 and float_bits(buf[top]) == 0:
        top -= 1
    return top


@_jit
def _steps_exponential(buf: F64, top: int, nsteps: int, D: float, neg_inv_gamma: float,
                       check_range: bool, track: bool) -> tuple[int, int]:
    """``nsteps`` fused steps on ``buf = [1, rho(1..L), 0]`` up to site ``top``.

    ``buf[top + 1:]`` must be +0.0 (and the wall): faces 0..top are updated, the last
    one reading the +0.0 above. With ``track`` the top is lowered after every step to
    the top-most site that is not +0.0; without, it stays (``top = L`` is the full
    column). Returns (first step with a bad site or 0, top).
    """
    prefer_wide_vectors()
    for k in range(nsteps):
        n = top + 1
        fp = 0.0
        if check_range:
            nbad = 0
            for i in range(n):
                c = buf[i]
                f = _face_exponential(buf[i + 1], c, neg_inv_gamma)
                v = c + D * (f - fp)
                buf[i] = v
                nbad += 0 if _in_range(v) else 1
                fp = f
            if nbad > 0:
                return k + 1, top
        else:
            for i in range(n):
                c = buf[i]
                f = _face_exponential(buf[i + 1], c, neg_inv_gamma)
                buf[i] = c + D * (f - fp)
                fp = f
        if track:
            top = _lower_top(buf, top)
    return 0, top


@_jit
def _steps_fermi(buf: F64, top: int, nsteps: int, D: float, inv_gamma: float,
                 check_range: bool, track: bool) -> tuple[int, int]:
    """As :func:`_steps_exponential`, Fermi mobility."""
    prefer_wide_vectors()
    for k in range(nsteps):
        n = top + 1
        fp = 0.0
        if check_range:
            nbad = 0
            for i in range(n):
                c = buf[i]
                f = _face_fermi(buf[i + 1], c, inv_gamma)
                v = c + D * (f - fp)
                buf[i] = v
                nbad += 0 if _in_range(v) else 1
                fp = f
            if nbad > 0:
                return k + 1, top
        else:
            for i in range(n):
                c = buf[i]
                f = _face_fermi(buf[i + 1], c, inv_gamma)
                buf[i] = c + D * (f - fp)
                fp = f
        if track:
            top = _lower_top(buf, top)
    return 0, top


@_jit
def _steps(buf: F64, top: int, nsteps: int, D: float, inv_gamma: float, law: int,
           check_range: bool, track: bool) -> tuple[int, int]:
    if law == EXPONENTIAL:
        return _steps_exponential(buf, top, nsteps, D, -inv_gamma, check_range, track)
    return _steps_fermi(buf, top, nsteps, D, inv_gamma, check_range, track)


@_jit
def _top_site(rho: F64, hi: int) -> int:
    """z of the top-most of the sites ``rho[0..hi-1]`` that is not +0.0 (0 if none)."""
    for i in range(hi - 1, -1, -1):
        if float_bits(rho[i]) != 0:
            return i + 1
    return 0


@_jit
def _start_top(rho: F64, track: bool) -> int:
    """The top the steps start from: the top-most site not +0.0, or L (full column)."""
    L = rho.shape[0]
    return _top_site(rho, L) if track else L


@_jit
def occupied_height(rho: F64, out: I64) -> None:
    """Occupied height of each seed: ``out[j]`` = z of the top-most site with rho != +0.0.

    Parameters
    ----------
    rho : ndarray, shape (n, L)
        Profiles.
    out : ndarray, shape (n,), int64
        Output: the top site z (1..L), or 0 for an empty column. Sites above it are
        +0.0 exactly; the kernels update a seed only up to it (:data:`TRACK_TOP`).
    """
    for j in range(rho.shape[0]):
        out[j] = _top_site(rho[j], rho.shape[1])


@_jit
def _fill_walled(buf: F64, rho: F64) -> None:
    """Fill ``buf[L + 2]`` with ``[1, rho(1), ..., rho(L), 0]``: the walls as sites."""
    L = rho.shape[0]
    buf[0] = 1.0
    for i in range(L):          # explicit loops: array slice assignment compiles slowly
        buf[i + 1] = rho[i]
    buf[L + 1] = 0.0


@_jit
def _unwall(buf: F64, rho: F64) -> None:
    """Copy the sites of ``buf`` back into ``rho``."""
    for i in range(rho.shape[0]):
        rho[i] = buf[i + 1]


# ---------------------------------------------------------------- one step, two passes


@_jit
def flux_pass(rho: F64, F: F64, inv_gamma: float, law: int) -> None:
    """Face fluxes ``F[0..L]`` of one profile for Eq. (10) (``F[0] = F[L] = 0``, the walls).

    Parameters
    ----------
    rho : ndarray, shape (L,)
        Densities of sites 1..L (read only).
    F : ndarray, shape (L + 1,)
        Output: ``F[i]`` is the flux F(z = i + 1) through the bottom face of site i + 1,
        guarded (0 where ``rho(z) <= 0`` or ``1 - rho(z-1) <= 0``).
    inv_gamma : float
        1 / gamma.
    law : int
        :data:`EXPONENTIAL` or :data:`FERMI`.
    """
    prefer_wide_vectors()
    L = rho.shape[0]
    F[0] = 0.0
    F[L] = 0.0
    if law == EXPONENTIAL:
        neg_inv_gamma = -inv_gamma
        for i in range(1, L):
            F[i] = _face_exponential(rho[i], rho[i - 1], neg_inv_gamma)
    else:
        for i in range(1, L):
            F[i] = _face_fermi(rho[i], rho[i - 1], inv_gamma)


@_jit
def update_pass(rho: F64, F: F64, D: float, count_bad: bool) -> int:
    """``rho += D (F[1:] - F[:-1])`` in place, the update of Eq. (10).

    Parameters
    ----------
    rho : ndarray, shape (L,)
        Densities, updated in place.
    F : ndarray, shape (L + 1,)
        Face fluxes from :func:`flux_pass`.
    D : float
        Model parameter D.
    count_bad : bool
        Count the updated sites outside ``[-RANGE_TOL, 1 + RANGE_TOL]`` or not finite.

    Returns
    -------
    int
        That count (a vectorised reduction) when ``count_bad``, else 0.
    """
    prefer_wide_vectors()
    L = rho.shape[0]
    if count_bad:
        nbad = 0
        for i in range(L):
            v = rho[i] + D * (F[i + 1] - F[i])
            rho[i] = v
            nbad += 0 if _in_range(v) else 1
        return nbad
    for i in range(L):
        rho[i] = rho[i] + D * (F[i + 1] - F[i])
    return 0


@_jit
def step_once(rho: F64, F: F64, D: float, inv_gamma: float, law: int) -> None:
    """One step of Eq. (10) on one profile, in place.

    Parameters
    ----------
    rho : ndarray, shape (L,)
        Densities, advanced in place.
    F : ndarray, shape (L + 1,)
        Scratch for the face fluxes.
    D, inv_gamma : float
        D and 1 / gamma.
    law : int
        :data:`EXPONENTIAL` or :data:`FERMI`.

    Notes
    -----
    Two passes (:func:`flux_pass`, :func:`update_pass`), IEEE denormals (no flushing);
    bitwise equal to one step of :func:`advance` (which fuses them) wherever no
    denormal occurs.
    """
    flux_pass(rho, F, inv_gamma, law)
    update_pass(rho, F, D, False)


@_jit
def _first_bad_site(rho: F64, hi: int) -> int:
    """First 0-based site among ``rho[0..hi-1]`` outside the range (or NaN), or -1."""
    for i in range(hi):
        r = rho[i]
        if not (r >= _LO and r <= _HI):
            return i
    return -1


# ---------------------------------------------------------------- batches of seeds


@_jit
def _segment(sched_t: I64, a: int) -> int:
    """Segment in force at step ``a``: the number of breakpoints ``sched_t`` <= a."""
    lo = 0
    hi = sched_t.shape[0]
    while lo < hi:  # binary search (sched_t is strictly increasing)
        mid = (lo + hi) // 2
        if sched_t[mid] <= a:
            lo = mid + 1
        else:
            hi = mid
    return lo


@_jit
def _steps_scheduled(buf: F64, top: int, nsteps: int, a: int, sched_t: I64, sched_D: F64,
                     sched_ig: F64, law: int, check_range: bool,
                     track: bool) -> tuple[int, int]:
    """:func:`_steps` from absolute step ``a``, the parameters switching at breakpoints.

    The step from t to t + 1 uses ``sched_D[k]``, ``sched_ig[k]`` of the segment k in
    force at t (:func:`_segment`); the steps of one segment run in one call of
    :func:`_steps`, so a schedule of one segment is bitwise the plain steps. Returns
    (first step with a bad site or 0, counted from ``a``; top).
    """
    K = sched_t.shape[0]
    k = _segment(sched_t, a)
    done = 0
    while done < nsteps:
        m = nsteps - done
        if k < K:
            m = min(m, sched_t[k] - (a + done))
        bad, top = _steps(buf, top, m, sched_D[k], sched_ig[k], law, check_range, track)
        if bad != 0:
            return done + bad, top
        done += m
        if k < K and a + done >= sched_t[k]:
            k += 1
    return 0, top


@_jit
def _advance_rows(rho: F64, lo: int, hi: int, nsteps: int, sched_t: I64, sched_D: F64,
                  sched_ig: F64, t0: I64, law: int, check_range: bool, status: I64,
                  bad_step: I64, bad_site: I64, flush: bool, track: bool) -> None:
    """Advance seeds ``lo..hi-1`` of ``rho[n, L]`` in place (one thread, no GIL)."""
    L = rho.shape[1]
    mxcsr = get_mxcsr()
    if flush:
        set_mxcsr(mxcsr | _FTZ_DAZ)
    buf = np.empty(L + 2)
    for j in range(lo, hi):
        if status[j] != 0:
            continue
        _fill_walled(buf, rho[j])
        top = _start_top(rho[j], track)
        k, top = _steps_scheduled(buf, top, nsteps, t0[j], sched_t, sched_D, sched_ig, law,
                                  check_range, track)
        _unwall(buf, rho[j])
        if k != 0:
            status[j] = 1
            bad_step[j] = k
            bad_site[j] = _first_bad_site(rho[j], L)
    set_mxcsr(mxcsr)


_POOL: ThreadPoolExecutor | None = None
_POOL_LOCK = threading.Lock()


def _pool() -> ThreadPoolExecutor:
    """The process-wide worker threads of :func:`advance` (created on first use)."""
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            # NUMBA_NUM_THREADS is set at import from the environment (unknown to mypy)
            threads = nb.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
            _POOL = ThreadPoolExecutor(max_workers=max(1, threads - 1),
                                       thread_name_prefix="granlog-map")
        return _POOL


def _forget_pool() -> None:
    # threads do not survive fork(): a child process starts its own pool
    global _POOL, _POOL_LOCK
    _POOL = None
    _POOL_LOCK = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def _in_blocks(kernel: Callable[..., None], rho: F64, args: tuple[Any, ...]) -> None:
    """Run ``kernel(rho, lo, hi, *args)`` on ``numba.get_num_threads()`` blocks of seeds."""
    n = rho.shape[0]
    threads = max(1, min(nb.get_num_threads(), n))
    if threads == 1:
        kernel(rho, 0, n, *args)
        return
    bounds = [n * t // threads for t in range(threads + 1)]
    pool = _pool()
    futures = [pool.submit(kernel, rho, bounds[t], bounds[t + 1], *args)
               for t in range(1, threads)]
    try:
        kernel(rho, bounds[0], bounds[1], *args)
    finally:
        for f in futures:
            f.result()


def _tracking(D: float) -> bool:
    """Track the top? :data:`TRACK_TOP`, and D finite (+0 + D * 0 is +0 for finite D only)."""
    return bool(TRACK_TOP) and math.isfinite(float(D))


class KernelSchedule(NamedTuple):
    """A schedule as the kernels take it (:func:`prepare_schedule`)."""

    t: np.ndarray  #: (K,) int64 breakpoints, strictly increasing
    D: np.ndarray  #: (K + 1,) D on each segment
    inv_gamma: np.ndarray  #: (K + 1,) 1 / gamma on each segment
    track: bool  #: every D finite (top tracking allowed)


def prepare_schedule(schedule: ScheduleLike) -> KernelSchedule:
    """The kernels' form of ``(t (K,), gamma (K + 1,), D (K + 1,))``, checked once.

    Pass the result as ``schedule=`` to :func:`advance` and :func:`find_gap_origin`
    (a plain tuple is prepared on every call, which costs O(K)).
    """
    if isinstance(schedule, KernelSchedule):
        return schedule
    bt_f, gs, Ds = (np.asarray(x, dtype=np.float64) for x in schedule)
    if bt_f.ndim != 1 or gs.shape != (bt_f.size + 1,) or Ds.shape != gs.shape:
        raise ValueError("schedule must be (t (K,), gamma (K + 1,), D (K + 1,))")
    bt = np.asarray(bt_f, dtype=np.int64)
    if np.any(bt != bt_f) or np.any(np.diff(bt) <= 0):
        raise ValueError("schedule breakpoints must be strictly increasing integers")
    return KernelSchedule(np.ascontiguousarray(bt), np.ascontiguousarray(Ds),
                          np.ascontiguousarray(1.0 / gs), bool(np.all(np.isfinite(Ds))))


_NO_BREAKS = np.zeros(0, np.int64)


def _schedule_args(n: int, D: float, gamma: float, schedule: ScheduleLike | None,
                   t0: ArrayLike | None) -> tuple[I64, F64, F64, I64, bool]:
    """Kernel arrays (breakpoints, D and 1/gamma per segment, start step per seed)."""
    if schedule is None:
        ks = KernelSchedule(_NO_BREAKS, np.array([float(D)]), np.array([1.0 / float(gamma)]),
                            math.isfinite(float(D)))
    else:
        ks = prepare_schedule(schedule)
    start = (np.zeros(n, np.int64) if t0 is None
             else np.ascontiguousarray(np.broadcast_to(np.asarray(t0, np.int64), (n,))))
    return ks.t, ks.D, ks.inv_gamma, start, bool(TRACK_TOP) and ks.track


def advance(rho: F64, nsteps: int, D: float, gamma: float, law: int, check_range: bool,
            status: I64, bad_step: I64, bad_site: I64, *,
            schedule: ScheduleLike | None = None, t0: ArrayLike | None = None) -> None:
    """Advance every seed of ``rho[n, L]`` by ``nsteps`` steps of Eq. (10), in place.

    The seeds are split into ``numba.get_num_threads()`` contiguous blocks, one per
    thread; each block runs the compiled kernel without the GIL. A seed's result does
    not depend on the number of threads or on the other seeds of the batch.

    Parameters
    ----------
    rho : ndarray, shape (n, L), float64, C-contiguous
        Profiles, advanced in place.
    nsteps : int
        Number of steps of Eq. (10).
    D, gamma : float
        Model parameters (without ``schedule``).
    law : int
        :data:`EXPONENTIAL` or :data:`FERMI` (see :data:`LAW_CODES`).
    check_range : bool
        Check every step for densities outside [0, 1] (beyond :data:`RANGE_TOL`) or not
        finite; the first failure of a seed sets ``status = 1``, ``bad_step`` (steps into
        this call) and ``bad_site`` (0-based), and stops that seed at that step.
    status, bad_step, bad_site : ndarray, shape (n,), int64
        Per-seed outcome; seeds whose ``status`` is already non-zero are skipped.
    schedule : (t, gamma, D) or KernelSchedule, optional
        Piecewise-constant parameters (they replace ``D`` and ``gamma``; prepare them
        once with :func:`prepare_schedule` for repeated calls): integer
        breakpoints ``t`` (K,), strictly increasing, and the values ``gamma``, ``D``
        (K + 1,) in force on each segment (as
        :meth:`granlog.solvers.base.Problem.segments`): the step from absolute step a to
        a + 1 uses the values of the segment that holds a. Switching happens inside the
        compiled call (no Python per step); one segment is bitwise the plain call.
    t0 : int or ndarray of int, shape (n,), optional
        Absolute step of each seed's state (default 0): where it is on the schedule.

    Notes
    -----
    Each seed is updated only up to its top-most site that is not +0.0 (the sites above
    stay +0.0 in the full step too, bit for bit; :data:`TRACK_TOP`), and that top is
    lowered after every step.

    Threads come from a small pool of Python threads rather than numba's ``prange``
    (:func:`advance_prange`, same results): numba's OpenMP layer spin-waits at its
    barrier, and on a machine shared with other processes the two-thread speed-up of
    ``prange`` was erratic (0.7x to 2x), that of the pool steady at 1.8-1.9x
    (``benchmarks/map_throughput.py`` measures both).
    """
    bt, Ds, igs, start, track = _schedule_args(rho.shape[0], D, gamma, schedule, t0)
    args = (int(nsteps), bt, Ds, igs, start, int(law), bool(check_range),
            status, bad_step, bad_site, bool(FLUSH_DENORMALS), track)
    _in_blocks(_advance_rows, rho, args)


@_pjit
def advance_prange(rho: F64, nsteps: int, D: float, gamma: float, law: int,
                   check_range: bool, status: I64, bad_step: I64, bad_site: I64,
                   flush: bool = True, track: bool = True) -> None:
    """:func:`advance` with the seeds spread over numba's threading layer (``prange``).

    Same arguments (``flush`` plays :data:`FLUSH_DENORMALS`, ``track`` :data:`TRACK_TOP`)
    and, bitwise, the same results; kept for jitted callers and for the thread-scaling
    comparison of ``benchmarks/map_throughput.py``. Constant D and gamma only (no
    ``schedule``).
    """
    n, L = rho.shape
    inv_gamma = 1.0 / gamma
    track = track and np.isfinite(D)
    for j in nb.prange(n):
        if status[j] != 0:
            continue
        mxcsr = get_mxcsr()
        if flush:
            set_mxcsr(mxcsr | _FTZ_DAZ)
        buf = np.empty(L + 2)
        _fill_walled(buf, rho[j])
        top = _start_top(rho[j], track)
        k, top = _steps(buf, top, nsteps, D, inv_gamma, law, check_range, track)
        _unwall(buf, rho[j])
        set_mxcsr(mxcsr)
        if k != 0:
            status[j] = 1
            bad_step[j] = k
            bad_site[j] = _first_bad_site(rho[j], L)


@_jit
def _interface_gap_below(rho: F64, threshold: float, top: int) -> tuple[int, float]:
    """:func:`_interface_gap` of the sites up to ``top``; ``rho[top:]`` must be +0.0.

    Bitwise that of the whole column for a threshold >= 0: +0.0 is not above it, and an
    interface at ``top`` subtracts the 0.0 of the cut end instead of the +0.0 above.
    With a negative (or NaN) threshold the whole column is scanned.
    """
    if threshold >= 0.0:
        return _interface_gap(rho[:top], threshold)
    return _interface_gap(rho, threshold)


@_jit
def _gap_origin_rows(rho: F64, lo: int, hi: int, sched_t: I64, sched_D: F64, sched_ig: F64,
                     t0: I64, law: int, gap_threshold: float, threshold: float,
                     max_steps: int, check_range: bool, t_origin: I64, status: I64,
                     bad_step: I64, bad_site: I64, flush: bool, track: bool) -> None:
    L = rho.shape[1]
    K = sched_t.shape[0]
    mxcsr = get_mxcsr()
    if flush:
        set_mxcsr(mxcsr | _FTZ_DAZ)
    buf = np.empty(L + 2)
    for j in range(lo, hi):
        _fill_walled(buf, rho[j])
        r = buf[1:L + 1]
        top = _start_top(rho[j], track)
        prev = _interface_gap_below(r, threshold, top)[1]
        a = t0[j]
        seg = _segment(sched_t, a)
        t = 0
        found = False
        while t < max_steps:
            while seg < K and sched_t[seg] <= a + t:
                seg += 1
            bad, top = _steps(buf, top, 1, sched_D[seg], sched_ig[seg], law, check_range,
                              track)
            t += 1
            if bad != 0:
                status[j] = 1
                bad_step[j] = t
                bad_site[j] = _first_bad_site(r, L)
                break
            g = _interface_gap_below(r, threshold, top)[1]
            if prev < gap_threshold <= g:
                found = True
                break
            prev = g
        _unwall(buf, rho[j])
        t_origin[j] = t
        if not found and status[j] == 0:
            status[j] = 2
    set_mxcsr(mxcsr)


def find_gap_origin(rho: F64, D: float, gamma: float, law: int, gap_threshold: float,
                    threshold: float, max_steps: int | np.integer[Any], check_range: bool,
                    t_origin: I64,
                    status: I64, bad_step: I64, bad_site: I64, *,
                    schedule: ScheduleLike | None = None,
                    t0: ArrayLike | None = None) -> None:
    """Step each seed until its interface gap first rises to ``gap_threshold`` from below.

    The gap is rho(b) - rho(b+1) at the interface b (top-most site above ``threshold``).
    The origin is the first step t >= 1 with gap(t - 1) < gap_threshold <= gap(t); the
    state is left at that step and ``t_origin`` set. A seed that does not reach it within
    ``max_steps`` gets ``status = 2``; a range failure (with ``check_range``) sets
    ``status = 1``, ``bad_step`` and ``bad_site`` as in :func:`advance`. The steps are
    those of :func:`advance` (Eq. (10)), bitwise, updating only up to the top-most site
    that is not +0.0, from where the interface scan starts too; seeds are spread over
    threads likewise. ``schedule`` and ``t0`` as in :func:`advance` (the parameters
    switch at the breakpoints during the search too).
    """
    bt, Ds, igs, start, track = _schedule_args(rho.shape[0], D, gamma, schedule, t0)
    args = (bt, Ds, igs, start, int(law), float(gap_threshold), float(threshold),
            int(max_steps), bool(check_range), t_origin, status, bad_step, bad_site,
            bool(FLUSH_DENORMALS), track)
    _in_blocks(_gap_origin_rows, rho, args)


@_jit
def reduce_observables(rho: F64, threshold: float, H: F64, interface: I64, gap: F64,
                       bad_site: I64, track: bool = True) -> None:
    """Observables of the state of Eq. (10) for every seed, at an output time.

    Parameters
    ----------
    rho : ndarray, shape (n, L)
        Profiles.
    threshold : float
        The interface b is the top-most site with ``rho > threshold`` (0 if none).
    H, interface, gap, bad_site : ndarray, shape (n,)
        Outputs: H = sum_z z rho(z), b, the gap rho(b) - rho(b+1), and the first 0-based
        site outside [0, 1] (beyond :data:`RANGE_TOL`) or not finite, or -1.
    track : bool, optional
        Sum and scan only up to the top-most site that is not +0.0 (default; the sites
        above add +0.0 to H and are neither above a threshold >= 0 nor out of range, so
        the results are bitwise those of the full column, ``track=False``).

    Notes
    -----
    One thread: O(n L) work per output time takes microseconds, while a parallel region
    cost milliseconds to start on the loaded benchmark machine.
    """
    n, L = rho.shape
    for j in range(n):
        r = rho[j]
        top = _start_top(r, track)
        h = 0.0
        for i in range(top):
            h += (i + 1) * r[i]
        H[j] = h
        b, g = _interface_gap_below(r, threshold, top)
        interface[j] = b
        gap[j] = g
        bad_site[j] = _first_bad_site(r, top)
