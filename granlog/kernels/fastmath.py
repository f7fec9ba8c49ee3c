"""A vectorisable ``exp`` for the map kernel of Eq. (10), written with explicit FMAs.

libm ``exp`` is an opaque call, so LLVM cannot vectorise a loop that contains it (the
PyPI llvmlite has no SVML). The functions here are plain arithmetic on float64 and
int64 with no branches (only selects), so the loops of :mod:`granlog.kernels.map`
that use them are vectorised (AVX2 / AVX-512) by LLVM.

Algorithm (Cody-Waite range reduction, minimax polynomial, exponent built with
integer operations):

1. ``k = round(x / ln 2)`` with the shifter trick: ``kd = fma(x, 1/ln2, 1.5 * 2**52)``
   holds k in its low mantissa bits, ``n = kd - 1.5 * 2**52`` is k as a float.
2. ``r = x - n ln2`` in two FMAs with ``ln2 = LN2_HI + LN2_LO``; the first is exact,
   so ``|r| <= ln2 / 2`` to within half an ulp of r.
3. ``exp(r) = 1 + r + r^2 q(r)`` with q of degree 9 (near-minimax Chebyshev fit of
   ``(exp(r) - 1 - r) / r^2`` on [-ln2/2, ln2/2], made with mpmath at 50 digits; the
   polynomial error is 0.14 ulp of exp).
4. ``2**k`` is built from the bits of kd: ``(bits(kd) + 1023) << 52``. To reach the
   denormal range without a branch the scale is split in two normal factors, so the last
   multiplication rounds once into the denormal (or to 0) exactly as libm does.

No fast-math flags are used: every rounding is the one written here, so the result
does not depend on compiler choices. Measured accuracy (``tests/test_kernel_map.py``):
within 1 ulp of ``math.exp`` over the whole double range, including the denormal end
and underflow to 0 below -745.13 and overflow to inf above 709.78.
"""

from __future__ import annotations

import platform
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Concatenate, ParamSpec, cast

import numba as nb
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

if TYPE_CHECKING:
    from numba.core.extending import _Intrinsic

__all__ = [
    "EXP_NEG_MIN",
    "PREFER_VECTOR_WIDTH",
    "bits_float",
    "exp",
    "exp_nonpositive",
    "float_bits",
    "fma",
    "prefer_wide_vectors",
    "FTZ_DAZ",
    "get_mxcsr",
    "set_mxcsr",
]

# ---------------------------------------------------------------- LLVM intrinsics

_P = ParamSpec("_P")
#: What an ``@intrinsic`` definition returns: (signature, codegen), or None to decline.
_Typed = tuple[Any, Callable[[Any, Any, Any, Any], Any]] | None


def _called_as(fn: _Intrinsic[Callable[Concatenate[Any, _P], _Typed]]) -> Callable[_P, Any]:
    """The intrinsic ``fn`` itself, typed as jitted code calls it (without ``typingctx``).

    numba's stubs type an intrinsic with the parameters of its definition, the typing
    context first; a static type only: at run time this returns ``fn`` unchanged.
    """
    return cast("Callable[_P, Any]", fn)


@_called_as

@intrinsic
def fma(typingctx: Any, a: Any, b: Any, c: Any) -> _Typed:
    """Fused multiply-add ``a * b + c`` with one rounding (``llvm.fma.f64``).

    Vectorises to ``vfmadd`` on AVX2 / AVX-512 machines; on a machine without FMA
    LLVM calls the correctly rounded libm ``fma`` (slow, but still exact).
    """
    if not all(isinstance(t, types.Float) for t in (a, b, c)):
        return None
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        args = [context.cast(builder, v, t, types.float64)
                for v, t in zip(args, signature.args, strict=True)]
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@_called_as
@intrinsic
def float_bits(typingctx: Any, x: Any) -> _Typed:
    """The IEEE-754 bits of a float64 as an int64 (an LLVM ``bitcast``, no memory)."""
    if not isinstance(x, types.Float):
        return None
    sig = types.int64(types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        v = context.cast(builder, args[0], signature.args[0], types.float64)
        return builder.bitcast(v, ir.IntType(64))

    return sig, codegen


@_called_as
@intrinsic
def bits_float(typingctx: Any, i: Any) -> _Typed:
    """The float64 whose IEEE-754 bits are the int64 ``i`` (an LLVM ``bitcast``)."""
    if not isinstance(i, types.Integer):
        return None
    sig = types.float64(types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        v = context.cast(builder, args[0], signature.args[0], types.int64)
        return builder.bitcast(v, ir.DoubleType())

    return sig, codegen


# ---------------------------------------------------------------- constants

_INV_LN2 = 1.4426950408889634        # RN(1 / ln 2)
_LN2_HI = 0.6931471805599453         # RN(ln 2)           0x1.62e42fefa39efp-1
_LN2_LO = 2.3190468138462996e-17     # RN(ln 2 - LN2_HI)  0x1.abc9e3b39803fp-56
_SHIFT = 6755399441055744.0          # 1.5 * 2**52: x + SHIFT rounds x to an integer
_TWO_M512 = 2.0 ** -512              # the fixed half of the split scale

# q(r) = (exp(r) - 1 - r) / r^2 on [-ln2/2, ln2/2], ascending powers (mpmath chebyfit).
_Q0 = 0.5000000000000001
_Q1 = 0.16666666666666669
_Q2 = 0.041666666666624164
_Q3 = 0.008333333333330065
_Q4 = 0.0013888888917196719
_Q5 = 0.00019841269863040545
_Q6 = 2.4801521322368692e-05
_Q7 = 2.7557268480310024e-06
_Q8 = 2.7620075879983367e-07
_Q9 = 2.5100375832561234e-08

#: Arguments below this are clamped in :func:`exp_nonpositive` (exp(-760) rounds to 0).
EXP_NEG_MIN = -760.0
_EXP_MAX = 1100.0                    # |x| clamp of :func:`exp` (exp(+-1100) is inf / 0)

#: Vector width (bits) requested from LLVM by :func:`prefer_wide_vectors`; 0 leaves
#: LLVM's own choice (256 bit on recent Intel cores). Read at compile time: after a
#: change, delete numba's cache of granlog/kernels (``__pycache__/*.nbi, *.nbc``).
PREFER_VECTOR_WIDTH = 512

_jit = nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")


@_jit
def _reduced(x: float) -> tuple[float, float]:
    """(kd, exp(r) - 1) for the reduced argument r of x (steps 1-3 above).

    q is evaluated by a second-order Horner scheme (even and odd powers in two
    independent chains of r^2): the same operation count as Horner, half the latency.
    """
    kd = fma(x, _INV_LN2, _SHIFT)
    n = kd - _SHIFT
    r = fma(n, -_LN2_HI, x)
    r = fma(n, -_LN2_LO, r)
    r2 = r * r
    qe = fma(_Q8, r2, _Q6)
    qo = fma(_Q9, r2, _Q7)
    qe = fma(qe, r2, _Q4)
    qo = fma(qo, r2, _Q5)
    qe = fma(qe, r2, _Q2)
    qo = fma(qo, r2, _Q3)
    qe = fma(qe, r2, _Q0)
    qo = fma(qo, r2, _Q1)
    q = fma(qo, r, qe)
    return kd, fma(r2, q, r)


@_jit
def exp(x: float) -> float:
    """``exp(x)`` for any float64, branch-free and vectorisable; within 1 ulp of libm.

    Parameters
    ----------
    x : float
        Any float64.

    Returns
    -------
    float
        exp(x): ``inf`` above 709.78, rounded into the denormals below -708.40 and to
        0 below -745.13, NaN for NaN.
    """
    xc = x if x > -_EXP_MAX else -_EXP_MAX
    xc = xc if xc < _EXP_MAX else _EXP_MAX
    kd, em1 = _reduced(xc)
    k = float_bits(kd) - float_bits(_SHIFT)     # k as int64, |k| <= 1587
    k1 = k >> 1
    k2 = k - k1
    s1 = bits_float((k1 + 1023) << 52)
    s2 = bits_float((k2 + 1023) << 52)
    # fma(em1, s1, s1) = s1 * RN(1 + em1) exactly, since s1 is a normal power of 2
    y = fma(em1, s1, s1) * s2
    return y if x == x else x


@_jit
def exp_nonpositive(x: float) -> float:
    """``exp(x)`` for the arguments of the mobility in Eq. (10), x <= 0; within 1 ulp.

    Parameters
    ----------
    x : float
        x <= 354, not NaN (NaN gives a meaningless finite value: the map never uses
        it there, its guards select 0); -inf and x < -760 give 0.

    Returns
    -------
    float
        exp(x), equal to :func:`exp` on this range.

    Notes
    -----
    One scale ``s = 2**(k + 512)`` (normal for -1097 <= k <= 511) and a final product
    with 2**-512 that is exact for normal results and rounds once into the denormals,
    as libm does: one operation fewer than :func:`exp`'s split scale.
    """
    xc = x if x > EXP_NEG_MIN else EXP_NEG_MIN
    kd, em1 = _reduced(xc)
    # bits(kd) = bits(SHIFT) + k, and the low 12 bits of bits(SHIFT) are 0, so the
    # biased exponent k + 1023 + 512 is (bits(kd) + 1535) << 52 after the shift.
    s = bits_float((float_bits(kd) + 1535) << 52)
    return fma(em1, s, s) * _TWO_M512


@_called_as
@intrinsic
def prefer_wide_vectors(typingctx: Any) -> _Typed:
    """Ask LLVM to vectorise the calling function with the widest vectors (512 bit).

    LLVM's tuning for recent Intel cores prefers 256-bit vectors (a guard against the
    AVX-512 frequency drop of older Xeons); on this kernel 512-bit vectors are faster
    (``benchmarks/map_throughput.py`` measures both). Sets the LLVM function attribute
    ``"prefer-vector-width"="512"`` on the function being compiled; a no-op on
    machines without AVX-512 (LLVM never uses wider vectors than the target has).
    Call it in every jitted function whose loops (or inlined callees' loops) are hot.
    """
    sig = types.none()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        attrs = builder.function.attributes
        if isinstance(attrs, set) and PREFER_VECTOR_WIDTH:
            # llvmlite only whitelists keyword attributes; a string attribute is written
            # verbatim into the ``define`` line, which LLVM accepts.
            set.add(attrs, f'"prefer-vector-width"="{PREFER_VECTOR_WIDTH}"')
        return context.get_dummy_value()

    return sig, codegen


# ---------------------------------------------------------------- denormal control

#: MXCSR bits "flush to zero" (denormal results become 0) and "denormals are zero"
#: (denormal inputs read as 0).
FTZ_DAZ = 0x8040
_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686", "x86")


@_called_as
@intrinsic
def get_mxcsr(typingctx: Any) -> _Typed:
    """The SSE control/status register of the calling thread (0 off x86)."""
    sig = types.uint32()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        i32 = ir.IntType(32)
        if not _X86:
            return ir.Constant(i32, 0)
        slot = cgutils.alloca_once(builder, i32)
        fnty = ir.FunctionType(ir.VoidType(), [slot.type])
        fn = builder.module.declare_intrinsic("llvm.x86.sse.stmxcsr", (), fnty)
        builder.call(fn, [slot])
        return builder.load(slot)

    return sig, codegen


@_called_as
@intrinsic
def set_mxcsr(typingctx: Any, value: Any) -> _Typed:
    """Load ``value`` into the SSE control/status register of the calling thread.

    With ``old | FTZ_DAZ`` the arithmetic that follows flushes denormals to 0: on x86
    every vector instruction that meets a denormal otherwise takes a microcode assist
    (~100x slower), and states with many near-empty sites (D < 1) are full of them.
    Restore ``old`` before returning to Python. A no-op off x86.
    """
    if not isinstance(value, types.Integer):
        return None
    sig = types.none(value)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        if _X86:
            i32 = ir.IntType(32)
            v = context.cast(builder, args[0], signature.args[0], types.uint32)
            slot = cgutils.alloca_once(builder, i32)
            builder.store(v, slot)
            fnty = ir.FunctionType(ir.VoidType(), [slot.type])
            fn = builder.module.declare_intrinsic("llvm.x86.sse.ldmxcsr", (), fnty)
            builder.call(fn, [slot])
        return context.get_dummy_value()

    return sig, codegen
