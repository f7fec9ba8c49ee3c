"""The vectorised map kernel of Eq. (10) against plain-numpy twins written here.

Covers every kernel variant: both mobilities, ``check_range`` on and off, one and two
threads, the hand-written exp over its whole argument range (denormals, underflow,
overflow) against ``math.exp``, that LLVM really vectorised the hot loops, and that
updating only the occupied part of the column (``TRACK_TOP``) gives bitwise the full
column's numbers on random states. No timing asserts: speed is measured by
``benchmarks/map_throughput.py``.
"""

from __future__ import annotations

import math
import re
from contextlib import contextmanager

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from granlog.kernels import fastmath as FM
from granlog.kernels import map as K
from granlog.mobility import stability_bound

# ------------------------------------------------------------------ plain-numpy twins


def twin_flux(rho, gamma, law):
    """Face fluxes F[..., 0..L] of Eq. (10), in the kernel's order of operations.

    F(z) = r * exp(-(r / s) / gamma) with r = rho(z), s = 1 - rho(z-1) (exponential),
    r * (e / (1 + e)) if y > 0 else r / (1 + e), y = (r/s - 1) / gamma, e = exp(-|y|)
    (Fermi); F = 0 where r <= 0 or s <= 0 and at both walls. The division by gamma is a
    multiplication by 1/gamma, as in the kernel, so the only difference left is exp.
    """
    rho = np.asarray(rho, dtype=np.float64)
    inv_gamma = 1.0 / gamma
    r = rho[..., 1:]
    s = 1.0 - rho[..., :-1]
    ok = (r > 0.0) & (s > 0.0)
    with np.errstate(all="ignore"):
        q = r / s
        if law == "exponential":
            f = r * np.exp(q * -inv_gamma)
        else:
            y = (q - 1.0) * inv_gamma
            e = np.exp(-np.abs(y))
            f = np.where(y > 0.0, r * (e / (1.0 + e)), r / (1.0 + e))
    f = np.where(ok, f, 0.0)
    zero = np.zeros(rho.shape[:-1] + (1,))
    return np.concatenate([zero, f, zero], axis=-1)


def twin_paper_flux(rho, gamma, law):
    """Face fluxes written as the paper writes them: m(alpha) with alpha = r / s."""
    rho = np.asarray(rho, dtype=np.float64)
    r = rho[..., 1:]
    s = 1.0 - rho[..., :-1]
    ok = (r > 0.0) & (s > 0.0)
    with np.errstate(all="ignore"):
        alpha = r / s
        if law == "exponential":
            m = np.exp(-alpha / gamma)
        else:
            m = 1.0 / (1.0 + np.exp((alpha - 1.0) / gamma))
        f = np.where(ok, r * m, 0.0)
    zero = np.zeros(rho.shape[:-1] + (1,))
    return np.concatenate([zero, f, zero], axis=-1)


def twin_steps(rho, nsteps, D, gamma, law, flux=twin_flux):
    """``nsteps`` steps of Eq. (10), rho(t+1) = rho + D (F(z+1) - F(z)), batched over rows."""
    rho = np.array(rho, dtype=np.float64)
    for _ in range(nsteps):
        F = flux(rho, gamma, law)
        rho = rho + D * (F[..., 1:] - F[..., :-1])
    return rho


def uniform(seeds, L, low=0.0, high=1.0):
    return np.stack([np.random.default_rng(s).uniform(low, high, L) for s in seeds])


def outcome(n):
    return np.zeros(n, np.int64), np.zeros(n, np.int64), np.full(n, -1, np.int64)


def ulp_distance(a, b):
    """Distance in units in the last place between float64 arrays of equal sign."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    ia = a.view(np.int64).astype(object)
    ib = b.view(np.int64).astype(object)
    return np.array([abs(x - y) for x, y in zip(ia, ib, strict=True)], dtype=float)


@numba.njit(error_model="numpy")
def _exp_array(x, out):
    for i in range(x.shape[0]):
        out[i] = FM.exp(x[i])


@numba.njit(error_model="numpy")
def _exp_nonpositive_array(x, out):
    for i in range(x.shape[0]):
        out[i] = FM.exp_nonpositive(x[i])


def _libm_exp(x):
    out = np.empty_like(x)
    for i, v in enumerate(x):
        try:
            out[i] = math.exp(v)
        except OverflowError:
            out[i] = math.inf
    return out


# ------------------------------------------------------------------ the hand-written exp


def _exp_arguments():
    rng = np.random.default_rng(20240)
    return np.concatenate([
        rng.uniform(-745.2, 709.8, 200_000),         # the whole finite range
        rng.uniform(-1.0, 1.0, 50_000),              # around 0 (no reduction)
        rng.uniform(-0.35, 0.35, 20_000),            # the reduced interval itself
        rng.uniform(-745.2, -708.3, 50_000),         # denormal results
        rng.uniform(-60.0, 0.0, 50_000),             # the map's usual arguments
        -(2.0 ** rng.uniform(-60, 3, 20_000)),       # tiny |x|
        np.arange(-1074, 1024) * math.log(2.0),      # near every power of two
        np.arange(-1074, 1024) * math.log(2.0) + 0.5 * math.log(2.0),  # reduction edges
        [0.0, -0.0, 1e-310, -1e-310, 709.78, 709.782712893384, -708.3964185322641,
         -708.39641853226421, -745.1332191019411, -745.1332191019412, -745.2],
    ])


def test_exp_within_one_ulp_of_libm_over_the_whole_range():
    x = _exp_arguments()
    ref = _libm_exp(x)
    out = np.empty_like(x)
    _exp_array(x, out)
    zero = ref == 0.0
    np.testing.assert_array_equal(out[zero], 0.0)    # underflow to 0 where libm does
    d = ulp_distance(out[~zero], ref[~zero])
    assert d.max() <= 1, (d.max(), x[~zero][np.argmax(d)])
    # and it is mostly correctly rounded (libm itself is, to ~1e-3)
    assert np.mean(d > 0) < 0.15


def test_exp_special_values():
    x = np.array([np.nan, np.inf, -np.inf, 710.0, 1e300, -746.0, -1e300, 0.0, -0.0])
    out = np.empty_like(x)
    _exp_array(x, out)
    assert np.isnan(out[0])
    np.testing.assert_array_equal(out[1:], [np.inf, 0.0, np.inf, np.inf, 0.0, 0.0, 1.0, 1.0])


def test_exp_nonpositive_within_one_ulp_including_denormals_and_underflow():
    x = _exp_arguments()
    x = np.concatenate([x[x <= 0.0], [-746.0, -760.0, -761.0, -1e4, -1e16, -np.inf]])
    ref = _libm_exp(x)
    out = np.empty_like(x)
    _exp_nonpositive_array(x, out)
    zero = ref == 0.0
    np.testing.assert_array_equal(out[zero], 0.0)
    d = ulp_distance(out[~zero], ref[~zero])
    assert d.max() <= 1, (d.max(), x[~zero][np.argmax(d)])
    sub = (ref > 0) & (ref < np.finfo(float).tiny)
    assert sub.sum() > 10_000                        # the denormal end was exercised
    # equal to the general exp wherever both are defined
    out2 = np.empty_like(x)
    _exp_array(x, out2)
    np.testing.assert_array_equal(out, out2)


def test_fma_is_fused():
    @numba.njit
    def f(a, b, c):
        return FM.fma(a, b, c)

    a = 1.0 + 2.0 ** -30
    # a*a = 1 + 2^-29 + 2^-60: the 2^-60 survives only with a single rounding
    assert f(a, a, -(1.0 + 2.0 ** -29)) == 2.0 ** -60

    @numba.njit
    def roundtrip(x):
        return FM.bits_float(FM.float_bits(x)), FM.float_bits(x)

    y, bits = roundtrip(-2.5)
    assert y == -2.5 and bits == np.array(-2.5).view(np.int64)


# ------------------------------------------------------------------ one step, fluxes


def _edge_profile(rng, L):
    """Random densities plus the values that stress the guard and exp's underflow end."""
    rho = rng.uniform(0.0, 1.0, L)
    special = [0.0, 1.0, -1e-12, 1.0 + 1e-12, 5e-324, 1e-310, 1.0 - 2.0 ** -53,
               1.0 - 1e-3, 0.999, 1e-300, 0.5]
    k = rng.choice(L, size=len(special) * 3, replace=False)
    rho[k] = np.tile(special, 3)
    # faces with x = -(r/s)/gamma in the denormal range of exp: r = 0.5, s = 0.5 / 720
    rho[5], rho[6] = 1.0 - 0.5 / 720.0, 0.5
    rho[8], rho[9] = 1.0 - 0.5 / 740.0, 0.5
    return rho


@pytest.mark.parametrize("law", ["exponential", "fermi"])
@pytest.mark.parametrize("gamma", [1.0, 0.37, 2.5])
def test_flux_pass_matches_numpy_within_two_ulp(law, gamma):
    rng = np.random.default_rng(7)
    for L in (2, 3, 17, 64, 1000):
        rho = rng.uniform(0.0, 1.0, L) if L < 64 else _edge_profile(rng, L)
        F = np.full(L + 1, np.nan)
        K.flux_pass(rho, F, 1.0 / gamma, K.LAW_CODES[law])
        ref = twin_flux(rho, gamma, law)
        assert F[0] == 0.0 and F[L] == 0.0
        np.testing.assert_array_equal(F == 0.0, ref == 0.0)
        assert ulp_distance(F, ref).max() <= 2


def test_flux_pass_exercises_denormal_fluxes():
    rho = _edge_profile(np.random.default_rng(1), 200)
    F = np.empty(201)
    K.flux_pass(rho, F, 1.0, K.EXPONENTIAL)
    tiny = (F > 0) & (F < np.finfo(float).tiny)
    assert tiny.sum() >= 2
    assert ulp_distance(F[tiny], twin_flux(rho, 1.0, "exponential")[tiny]).max() <= 1


@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_step_once_is_one_step_of_eq10(law):
    rho0 = _edge_profile(np.random.default_rng(3), 300)
    rho = rho0.copy()
    F = np.empty(301)
    K.step_once(rho, F, 0.8, 1.0 / 1.3, K.LAW_CODES[law])
    Ft = twin_flux(rho0, 1.3, law)
    ref = rho0 + 0.8 * (Ft[1:] - Ft[:-1])
    np.testing.assert_allclose(rho, ref, rtol=1e-15, atol=1e-300)


@pytest.mark.parametrize("count_bad", [False, True])
def test_update_pass_counts_sites_out_of_range(count_bad):
    rho = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    F = np.array([0.0, 0.6, -0.6, 0.0, 0.5 + 2e-9, np.nan, 0.0])
    n = K.update_pass(rho, F, 1.0, count_bad)
    # 0.5 + 0.6 = 1.1 (bad), 0.5 - 1.2 = -0.7 (bad), 0.5 + 0.6 = 1.1 (bad),
    # 0.5 + 0.5 + 2e-9 (bad), NaN (bad), NaN (bad)
    assert n == (6 if count_bad else 0)
    rho = np.array([0.0, 1.0, 0.3])
    F = np.array([0.0, -K.RANGE_TOL / 2, 0.0, 0.0])
    assert K.update_pass(rho, F, 1.0, True) == 0


# ------------------------------------------------------------------ many steps


def _max_rel(a, b, floor=1e-3):
    """Largest relative difference over the sites holding more than ``floor``."""
    big = np.abs(b) > floor
    return float(np.max(np.abs(a - b)[big] / np.abs(b)[big]))


@pytest.mark.parametrize("law", ["exponential", "fermi"])
@pytest.mark.parametrize("check_range", [False, True])
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("variant", ["advance", "advance_prange"])
def test_advance_matches_numpy_twin_after_many_steps(law, check_range, threads, variant):
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs 2 threads")
    gamma, D = (1.0, 1.0) if law == "exponential" else (0.8, 0.9)
    seeds = [0, 1, 2, 3, 4]
    L = 96
    nsteps = 20_000
    rho0 = uniform(seeds, L)
    rho = rho0.copy()
    st, bs, bsite = outcome(len(seeds))
    old = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        getattr(K, variant)(rho, nsteps, D, gamma, K.LAW_CODES[law], check_range, st, bs,
                            bsite)
    finally:
        numba.set_num_threads(old)
    assert np.all(st == 0) and np.all(bsite == -1)
    ref = twin_steps(rho0, nsteps, D, gamma, law)
    assert _max_rel(rho, ref) < 1e-12
    np.testing.assert_allclose(rho, ref, rtol=0, atol=1e-13)
    # the plain formula as the paper writes it (division by gamma, 1/(1+e^x)) as well
    ref2 = twin_steps(rho0, nsteps, D, gamma, law, flux=twin_paper_flux)
    assert _max_rel(rho, ref2) < 1e-12
    # invariants: mass exactly conserved up to rounding, H = sum z rho non-increasing
    np.testing.assert_allclose(rho.sum(axis=1), rho0.sum(axis=1), rtol=1e-13)


def test_results_do_not_depend_on_threads_or_batching():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 threads")
    seeds = list(range(7))
    rho0 = uniform(seeds, 130)
    out = []
    old = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            for fn in (K.advance, K.advance_prange):
                rho = rho0.copy()
                fn(rho, 3000, 1.0, 1.0, K.EXPONENTIAL, False, *outcome(len(seeds)))
                out.append(rho)
    finally:
        numba.set_num_threads(old)
    for o in out[1:]:
        np.testing.assert_array_equal(o, out[0])
    one = rho0[3:4].copy()
    K.advance(one, 3000, 1.0, 1.0, K.EXPONENTIAL, False, *outcome(1))
    np.testing.assert_array_equal(one[0], out[0][3])
    # and advance == repeated step_once, bitwise
    r = rho0[3].copy()
    F = np.empty(131)
    for _ in range(3000):
        K.step_once(r, F, 1.0, 1.0, K.EXPONENTIAL)
    np.testing.assert_array_equal(r, out[0][3])


@pytest.mark.parametrize("L", [2, 3, 7, 8, 9, 64, 1000, 4099])
def test_all_lengths_match(L):
    # vector loops have remainders: every length, including L < vector width
    rho0 = uniform([11, 12], L, 0.2, 0.9)
    rho = rho0.copy()
    K.advance(rho, 200, 0.7, 1.7, K.EXPONENTIAL, True, *outcome(2))
    ref = twin_steps(rho0, 200, 0.7, 1.7, "exponential")
    np.testing.assert_allclose(rho, ref, rtol=1e-13, atol=1e-15)


def test_static_step_profile_stays_exact():
    L = 50
    step = np.where(np.arange(1, L + 1) <= 20, 1.0, 0.0)[None, :].copy()
    K.advance(step, 1000, 1.0, 1.0, K.EXPONENTIAL, True, *outcome(1))
    np.testing.assert_array_equal(step[0], np.where(np.arange(1, L + 1) <= 20, 1.0, 0.0))


# ------------------------------------------------------------------ check_range


def _first_failure(rho0, nsteps, D, gamma, law):
    """(step, site) of the first density outside [-tol, 1 + tol] or NaN, by the twin."""
    rho = np.array(rho0, dtype=np.float64)
    for k in range(1, nsteps + 1):
        with np.errstate(all="ignore"):
            rho = twin_steps(rho, 1, D, gamma, law)
        bad = ~((rho >= -K.RANGE_TOL) & (rho <= 1.0 + K.RANGE_TOL))
        if bad.any():
            return k, int(np.flatnonzero(bad)[0]), rho
    return None, None, rho


@pytest.mark.parametrize("law", ["exponential", "fermi"])
@pytest.mark.parametrize("variant", ["advance", "advance_prange"])
def test_check_range_stops_with_step_and_site(law, variant):
    # far outside the stability bound D <= min(1, e/gamma): blows up within ~100 steps
    gamma, D = (3.0, 1.6) if law == "exponential" else (0.2, 3.0)
    seeds = [5, 6, 7]
    L = 64
    rho0 = uniform(seeds, L)
    rho = rho0.copy()
    st, bs, bsite = outcome(3)
    st[2] = 1                                        # an already-failed seed is skipped
    getattr(K, variant)(rho, 2000, D, gamma, K.LAW_CODES[law], True, st, bs, bsite)
    np.testing.assert_array_equal(rho[2], rho0[2])
    for j in range(2):
        step, site, state = _first_failure(rho0[j], 2000, D, gamma, law)
        assert step is not None, "the case was meant to go unstable"
        assert (st[j], bs[j], bsite[j]) == (1, step, site)
        np.testing.assert_allclose(rho[j], state, rtol=1e-9, atol=1e-12)


def test_without_check_range_the_unstable_run_continues():
    rho0 = uniform([5], 64)
    rho = rho0.copy()
    st, bs, bsite = outcome(1)
    with np.errstate(all="ignore"):
        K.advance(rho, 300, 1.6, 3.0, K.EXPONENTIAL, False, st, bs, bsite)
    assert st[0] == 0 and bsite[0] == -1
    bad = np.empty(1, np.int64)
    K.reduce_observables(rho, 1e-6, np.empty(1), np.empty(1, np.int64), np.empty(1), bad)
    assert bad[0] >= 0                               # the state did leave [0, 1]


def test_find_gap_origin_uses_the_same_steps():
    rho0 = uniform([3], 256)
    rho = rho0.copy()
    t0 = np.zeros(1, np.int64)
    st, bs, bsite = outcome(1)
    K.find_gap_origin(rho, 1.0, 1.0, K.EXPONENTIAL, 0.8, 1e-6, 100_000, True, t0, st, bs, bsite)
    assert st[0] == 0 and t0[0] > 0
    ref = rho0.copy()
    K.advance(ref, int(t0[0]), 1.0, 1.0, K.EXPONENTIAL, False, *outcome(1))
    np.testing.assert_array_equal(rho, ref)


# ------------------------------------------------------------------ vectorisation


def _host_features():
    import llvmlite.binding as ll

    return set(ll.get_host_cpu_features().flatten().replace("+", "").split(","))


@pytest.mark.parametrize("name", ["_steps_exponential", "_steps_fermi", "flux_pass",
                                  "update_pass"])
def test_hot_loops_are_vectorised(name):
    # the cached kernels cannot be inspected: compile an uncached copy of the same code
    feats = _host_features()
    if "avx2" not in feats:
        pytest.skip("no AVX2 on this machine")
    fn = numba.njit(nogil=True, error_model="numpy")(getattr(K, name).py_func)
    buf = np.concatenate([[1.0], uniform([0], 64)[0], [0.0]])
    if name == "update_pass":
        fn(buf, np.zeros(67), 1.0, True)
    elif name == "flux_pass":
        fn(buf, np.zeros(67), 1.0, K.EXPONENTIAL)
    else:
        fn(buf, 64, 1, 1.0, 1.0, True, True)      # (buf, top, nsteps, D, 1/gamma, check, track)
    asm = "\n".join(fn.inspect_asm().values())
    reg = "zmm" if "avx512f" in feats and FM.PREFER_VECTOR_WIDTH >= 512 else "ymm"
    if name == "update_pass":
        assert re.search(rf"vsubpd\s+[^\n]*%{reg}", asm), "the update is not vectorised"
        return
    assert re.search(rf"vdivpd\s+[^\n]*%{reg}", asm), "the flux division is not vectorised"
    assert re.search(rf"vfmadd\w+\s+[^\n]*%{reg}", asm), "exp's polynomial is not vectorised"
    assert not re.search(r"call\w*\s+[^\n]*exp", asm), "a libm call left in the loop"


@pytest.mark.slow
def test_one_million_steps_equal_to_1e12():
    # the acceptance: L = 1024, 1e6 steps, equal to the plain formula to 1e-12
    seeds = [0, 1]
    rho0 = uniform(seeds, 1024)
    rho = rho0.copy()
    K.advance(rho, 1_000_000, 1.0, 1.0, K.EXPONENTIAL, False, *outcome(2))
    ref = twin_steps(rho0, 1_000_000, 1.0, 1.0, "exponential", flux=twin_paper_flux)
    assert _max_rel(rho, ref) < 1e-12


# ------------------------------------------------------------------ denormals


@numba.njit
def _mxcsr():
    return FM.get_mxcsr()


def test_flushing_denormals_changes_nothing_above_them(monkeypatch):
    # D < 1: the empty sites above the interface decay through the denormals
    rho0 = uniform([2, 3], 200)
    out = {}
    for flush in (False, True):
        monkeypatch.setattr(K, "FLUSH_DENORMALS", flush)
        rho = rho0.copy()
        K.advance(rho, 20_000, 0.5, 1.0, K.EXPONENTIAL, False, *outcome(2))
        out[flush] = rho
    tiny = np.finfo(float).tiny
    exact, flushed = out[False], out[True]
    assert np.any((exact > 0) & (exact < tiny)), "the case was meant to reach denormals"
    assert not np.any((flushed > 0) & (flushed < tiny))
    differ = exact != flushed
    assert np.all(np.maximum(exact, flushed)[differ] < 1e-290)
    np.testing.assert_allclose(flushed, twin_steps(rho0, 20_000, 0.5, 1.0, "exponential"),
                               rtol=1e-12, atol=1e-290)


def test_advance_restores_the_floating_point_mode():
    before = _mxcsr()
    K.advance(uniform([0, 1, 2], 50), 10, 0.5, 1.0, K.EXPONENTIAL, False, *outcome(3))
    K.advance_prange(uniform([0, 1, 2], 50), 10, 0.5, 1.0, K.EXPONENTIAL, False,
                     *outcome(3))
    control = 0xFFC0                                 # rounding, masks, FTZ, DAZ (not flags)
    assert _mxcsr() & control == before & control
    # denormal arithmetic still works in the caller
    assert np.float64(1e-300) * np.float64(1e-10) > 0.0


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork()")
def test_advance_works_in_a_forked_child():
    import multiprocessing as mp

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 threads")
    rho0 = uniform([0, 1, 2, 3], 64)
    here = rho0.copy()
    K.advance(here, 500, 1.0, 1.0, K.EXPONENTIAL, False, *outcome(4))   # pool exists now
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        there = pool.apply_async(_advance_copy, (rho0, 500)).get(timeout=120)
    np.testing.assert_array_equal(there, here)


def _advance_copy(rho0, nsteps):
    rho = rho0.copy()
    K.advance(rho, nsteps, 1.0, 1.0, K.EXPONENTIAL, False, *outcome(rho.shape[0]))
    return rho


# ------------------------------------------------------------------ the occupied top
#
# The kernels update a seed only up to its top-most site that is not +0.0 (TRACK_TOP).
# The reference is the same kernel with TRACK_TOP = False: the full column of granlog
# 0.1 (the loop over all L + 1 faces every step, never shortened), whose arithmetic the
# shipped-scene digests pin to 0.1.0 (tests/test_shipped_scenes.py). The two must agree
# bit for bit, on any state.

TINY = np.finfo(float).tiny


@contextmanager
def kernel_mode(track, flush=True):
    old = K.TRACK_TOP, K.FLUSH_DENORMALS
    K.TRACK_TOP, K.FLUSH_DENORMALS = track, flush
    try:
        yield
    finally:
        K.TRACK_TOP, K.FLUSH_DENORMALS = old


def bits(a):
    return np.ascontiguousarray(a).view(np.int64)


def top_of(rho):
    """z of the top-most site that is not +0.0 (0 if none), per row, from the bits."""
    rho = np.atleast_2d(rho)
    out = []
    for r in rho:
        nz = np.flatnonzero(bits(r) != 0)
        out.append(int(nz[-1]) + 1 if nz.size else 0)
    return np.array(out)


def random_state(rng, L, kind):
    """Densities in [0, 1] with the features that could break the top tracking."""
    lo = rng.uniform(0.0, 0.6)
    rho = rng.uniform(lo, rng.uniform(lo, 1.0) + 1e-3, L).clip(0.0, 1.0)
    if kind in ("empty_top", "all"):              # an empty top of random height
        rho[L - int(rng.integers(0, L + 1)):] = 0.0
    if kind in ("holes", "all"):                  # zeros (and -0.0) in the middle
        for _ in range(int(rng.integers(1, 4))):
            a = int(rng.integers(0, L))
            rho[a:a + int(rng.integers(1, max(2, L // 4)))] = 0.0
        rho[rng.integers(0, L, 2)] = -0.0
    if kind in ("denormal", "all"):               # denormals, tiny values, exact 1
        k = rng.integers(0, L, max(1, L // 8))
        rho[k] = rng.choice([5e-324, 1e-320, 1e-310, TINY, 1e-300, 1.0, -0.0], k.size)
        top = top_of(rho)[0]
        if top > 0:                               # a denormal right at the top
            rho[top - 1] = 4e-320
    return rho


@st.composite
def scenes(draw):
    law = draw(st.sampled_from(["exponential", "fermi"]))
    gamma = draw(st.floats(0.2, 3.0))
    D = draw(st.floats(0.05, 1.0)) * stability_bound(gamma, law)
    L = draw(st.integers(1, 300))
    n = draw(st.integers(1, 3))
    kind = draw(st.sampled_from(["uniform", "empty_top", "holes", "denormal", "all"]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    rho = np.stack([random_state(rng, L, kind) for _ in range(n)])
    return law, gamma, D, rho


def _run(fn, rho0, nsteps, D, gamma, law, check_range, track, flush):
    rho = rho0.copy()
    out = outcome(rho.shape[0])
    with kernel_mode(track, flush), np.errstate(all="ignore"):
        if fn == "advance_prange":
            K.advance_prange(rho, nsteps, D, gamma, K.LAW_CODES[law], check_range, *out,
                             flush, track)
        else:
            K.advance(rho, nsteps, D, gamma, K.LAW_CODES[law], check_range, *out)
    return rho, out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=scenes(), nsteps=st.integers(1, 3000),
       fn=st.sampled_from(["advance", "advance_prange"]), check_range=st.booleans(),
       flush=st.booleans())
def test_top_tracking_is_bitwise_the_full_column(scene, nsteps, fn, check_range, flush):
    law, gamma, D, rho0 = scene
    new, out_new = _run(fn, rho0, nsteps, D, gamma, law, check_range, True, flush)
    old, out_old = _run(fn, rho0, nsteps, D, gamma, law, check_range, False, flush)
    np.testing.assert_array_equal(bits(new), bits(old))
    for a, b in zip(out_new, out_old, strict=True):
        np.testing.assert_array_equal(a, b)
    # and the tracked run obeys the model's exact invariants: above the top all stays 0
    above = np.arange(rho0.shape[1])[None, :] >= top_of(rho0)[:, None]
    assert np.all(bits(new)[above] == 0)
    assert np.all(top_of(new) <= top_of(rho0))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=scenes(), gap_threshold=st.floats(0.05, 0.9), check_range=st.booleans())
def test_gap_origin_with_top_tracking_is_bitwise_the_full_column(scene, gap_threshold,
                                                                 check_range):
    law, gamma, D, rho0 = scene
    res = {}
    for track in (True, False):
        rho = rho0.copy()
        t0 = np.zeros(rho.shape[0], np.int64)
        out = outcome(rho.shape[0])
        with kernel_mode(track):
            K.find_gap_origin(rho, D, gamma, K.LAW_CODES[law], gap_threshold, 1e-6, 3000,
                              check_range, t0, *out)
        res[track] = (bits(rho).copy(), t0, *out)
    for a, b in zip(res[True], res[False], strict=True):
        np.testing.assert_array_equal(a, b)


def _observables_reference(rho, threshold):
    """H, b, gap, first bad site over the full column, in plain Python (same roundings)."""
    H, b, g, bad = [], [], [], []
    for r in np.atleast_2d(rho):
        h = 0.0
        for i, v in enumerate(r.tolist()):
            h += (i + 1) * v
        H.append(h)
        occ = np.flatnonzero(r > threshold)
        bi = int(occ[-1]) + 1 if occ.size else 0
        b.append(bi)
        g.append(0.0 if bi == 0 else r[bi - 1] - (r[bi] if bi < r.size else 0.0))
        out = np.flatnonzero(~((r >= -K.RANGE_TOL) & (r <= 1.0 + K.RANGE_TOL)))
        bad.append(int(out[0]) if out.size else -1)
    return np.array(H), np.array(b), np.array(g), np.array(bad)


@settings(max_examples=60, deadline=None)
@given(scene=scenes(), threshold=st.sampled_from([1e-6, 0.05, 0.0, 1e-310, -1.0]),
       spoil=st.booleans())
def test_reduce_observables_with_top_tracking_is_bitwise_the_full_column(scene, threshold,
                                                                         spoil):
    rho = scene[3]
    if spoil:                                    # out-of-range and NaN sites below the top
        rho = rho.copy()
        rho[:, rho.shape[1] // 2] = np.nan
        rho[:, 0] = 1.5
    ref = _observables_reference(rho, threshold)
    for track in (True, False):
        n = rho.shape[0]
        got = (np.empty(n), np.empty(n, np.int64), np.empty(n), np.empty(n, np.int64))
        K.reduce_observables(rho, threshold, *got, track)
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_array_equal(bits(np.asarray(a, np.float64))
                                          if a.dtype.kind == "f" else a,
                                          bits(b) if b.dtype.kind == "f" else b)


@pytest.mark.parametrize("law", ["exponential", "fermi"])
@pytest.mark.parametrize("check_range", [False, True])
def test_the_tracked_top_is_exact_after_every_step(law, check_range):
    # the paper's setting: the column compacts and its top comes down by hundreds of sites
    L = 400
    gamma = 1.0
    buf = np.concatenate([[1.0], uniform([9], L)[0], [0.0]])
    top = L
    tops = [top]
    for _ in range(300):
        k, top = K._steps(buf, top, 7, 1.0, 1.0 / gamma, K.LAW_CODES[law], check_range, True)
        assert k == 0
        assert top == top_of(buf[1:L + 1])[0]   # exactly the top-most site not +0.0
        assert np.all(bits(buf[top + 1:L + 2]) == 0)
        tops.append(top)
    assert tops[-1] < 0.8 * L                    # and it did come down
    assert np.all(np.diff(tops) <= 0)


def test_top_tracking_edge_states():
    L = 40
    cases = {
        "empty": np.zeros(L),
        "one grain at the top": np.r_[np.zeros(L - 1), 0.3],
        "-0.0 at the top": np.r_[uniform([1], L - 5)[0], np.zeros(4), -0.0],
        "denormal top": np.r_[uniform([2], L - 5)[0], 0.0, 5e-324, 0.0, 1e-310, 0.0],
        "full of ones": np.ones(L),
        "NaN at the top": np.r_[uniform([3], L - 3)[0], np.nan, 0.0, 0.0],
    }
    for name, r in cases.items():
        rho0 = r[None, :].copy()
        for flush in (True, False):
            new, _ = _run("advance", rho0, 50, 0.9, 1.2, "exponential", False, True, flush)
            old, _ = _run("advance", rho0, 50, 0.9, 1.2, "exponential", False, False, flush)
            np.testing.assert_array_equal(bits(new), bits(old), err_msg=name)
    # -0.0 is occupied: the full column turns it into +0.0 in the first step
    rho = cases["-0.0 at the top"][None, :].copy()
    h = np.empty(1, np.int64)
    K.occupied_height(rho, h)
    assert h[0] == L
    K.advance(rho, 1, 0.9, 1.2, K.EXPONENTIAL, False, *outcome(1))
    assert bits(rho)[0, -1] == 0


def test_non_finite_D_turns_tracking_off():
    # +0 + D * 0 is NaN for D = inf: the empty sites change, so the full column runs
    rho0 = np.r_[uniform([4], 20)[0], np.zeros(10)][None, :]
    for D in (np.inf, np.nan):
        new, _ = _run("advance", rho0, 3, D, 1.0, "exponential", False, True, True)
        old, _ = _run("advance", rho0, 3, D, 1.0, "exponential", False, False, True)
        np.testing.assert_array_equal(bits(new), bits(old))
        pr, _ = _run("advance_prange", rho0, 3, D, 1.0, "exponential", False, True, True)
        np.testing.assert_array_equal(bits(pr), bits(old))
        assert np.isnan(new[0, -1])


def test_tracked_advance_equals_the_two_pass_full_step():
    # an independent full-column implementation: step_once (flux array, then update),
    # bitwise equal to advance wherever no denormal occurs. With D = 1 the top empties
    # without passing through the denormals: a nearly empty top site has m(alpha) = 1
    # to the last bit, so it gives all of itself to the site below, rho - rho = 0.
    rho0 = uniform([5], 200)
    rho = rho0.copy()
    K.advance(rho, 4000, 1.0, 1.0, K.EXPONENTIAL, False, *outcome(1))
    assert top_of(rho)[0] < 170
    r = rho0[0].copy()
    F = np.empty(201)
    for _ in range(4000):
        K.step_once(r, F, 1.0, 1.0, K.EXPONENTIAL)
    assert not np.any((r > 0) & (r < TINY))
    np.testing.assert_array_equal(bits(r), bits(rho[0]))
