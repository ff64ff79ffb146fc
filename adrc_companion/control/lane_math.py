"""Elementary functions as branch-free arithmetic, and the primitives that keep a loop of
them vectorisable.

The cascade kernel steps a block of vehicles one quantity at a time, in loops that LLVM
vectorises across the vehicles. A loop vectorises only if nothing in it is a call (libm's
``pow``, ``exp``, ``sin``, ``atan2`` are calls) and nothing branches; so ``exp``, ``pow``
(through a logarithm kept in two parts), ``sin``/``cos``, ``atan2`` and ``tanh`` are written
here as polynomial arithmetic after a Cody-Waite reduction, and every choice is a
``select``. Against glibc's libm (``tests/unit/test_lane_math.py``) ``exp`` and ``tanh`` are
within 1 ulp, ``pow_abs``, ``sincos`` and ``atan2`` within 2, over the ranges the controller
meets; ``exp``
is clamped to ``[-708, 709]``, ``pow_abs`` is 0 below |x| = 1e-300 and ``sincos`` is meant
for |x| < 1e6 rad. Where they differ from libm's last bit, so do the results.

Some take a ``tails`` flag that leaves out a part only some arguments need (``tanh``'s
``exp`` beyond its rational range): every call passes a constant, so that choice is made
when the loop is compiled, not in it.

``load``, ``store`` and ``select`` exist because numba's own forms defeat the vectoriser:
``a[k]`` checks for a negative ``k`` (a branch per access), ``x if c else y`` is lowered as
branches, and ``math.sqrt`` may become a call to libm.

Every function a loop calls (here and in the blocks) is compiled with ``forceinline=True``,
which has LLVM inline it, so the loop holds no call. Numba's own ``inline="always"`` gives
the same code but runs its front end again at every call site, nested: the cascade took
55-100 s to compile with it, 14 s without.
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


@intrinsic
def select(typingctx, condition, if_true, if_false):
    """``if_true if condition else if_false`` (float64) as one LLVM ``select``."""

    def codegen(context, builder, signature, args):
        return builder.select(args[0], args[1], args[2])

    return types.float64(types.boolean, types.float64, types.float64), codegen


@intrinsic
def load(typingctx, array, index):
    """``array[index]`` of a contiguous float64 array, for ``0 <= index < array.size``."""

    def codegen(context, builder, signature, args):
        a = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.load(builder.gep(a.data, [args[1]], inbounds=True))

    return types.float64(array, types.intp), codegen


@intrinsic
def store(typingctx, array, index, value):
    """``array[index] = value``, for ``0 <= index < array.size``."""

    def codegen(context, builder, signature, args):
        a = context.make_array(signature.args[0])(context, builder, args[0])
        builder.store(args[2], builder.gep(a.data, [args[1]], inbounds=True))
        return context.get_dummy_value()

    return types.void(array, types.intp, types.float64), codegen


@intrinsic
def sqrt(typingctx, x):
    """The square root as LLVM's intrinsic (one instruction)."""

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.sqrt", [ir.DoubleType()])
        return builder.call(fn, [args[0]])

    return types.float64(types.float64), codegen


@intrinsic
def _bits(typingctx, x):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _float(typingctx, n):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
#: 1.5 * 2^52: adding it rounds a double to an integer, kept in the low bits of its mantissa.
_ROUND = 6755399441055744.0
_SQRT2 = 1.4142135623730951


@njit(cache=True, forceinline=True, error_model="numpy")
def _horner(coefficients, x):
    """The polynomial with ``coefficients`` (highest power first) at ``x``."""
    p = coefficients[0]
    for c in coefficients[1:]:
        p = p * x + c
    return p


#: ``e^r``'s Taylor coefficients ``1/k!``, k = 13 .. 0.
_EXP_TAYLOR = tuple(1.0 / math.factorial(k) for k in range(13, -1, -1))
#: ``atanh(s) / s - 1 = sum s^2k / (2k + 1)``, k = 10 .. 1 (coefficients of ``z = s^2``,
#: divided by ``z``).
_ATANH_SERIES = tuple(1.0 / (2 * k + 1) for k in range(10, 0, -1))
#: ``(sin r - r) / r^3`` and ``(cos r - 1) / r^2`` in ``z = r^2``: Taylor to ``r^15``, ``r^16``.
_SIN_TAYLOR = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(7, 0, -1))
_COS_TAYLOR = tuple((-1) ** k / math.factorial(2 * k) for k in range(8, 0, -1))


@njit(cache=True, forceinline=True, error_model="numpy")
def exp(x: float) -> float:
    """``e^x``: ``2^n e^r``, ``|r| <= ln2 / 2``, ``e^r`` by its Taylor series to ``r^13``."""
    x = min(max(x, -708.0), 709.0)
    t = x * _LOG2E + _ROUND
    n = t - _ROUND
    r = (x - n * _LN2_HI) - n * _LN2_LO
    p = _horner(_EXP_TAYLOR, r)
    return p * _float((_bits(t) - _bits(_ROUND) + 1023) << 52)


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once."""

    def codegen(context, builder, signature, args):
        double = ir.DoubleType()
        fn = builder.module.declare_intrinsic(
            "llvm.fma", [double], ir.FunctionType(double, [double] * 3)
        )
        return builder.call(fn, list(args))

    return types.float64(types.float64, types.float64, types.float64), codegen


@njit(cache=True, forceinline=True, error_model="numpy")
def _log_parts(x: float) -> tuple[float, float, float]:
    """``(e, 2 s, tail)`` with ``ln x = e ln2 + 2 s + tail`` for a normal ``x > 0``:
    ``x = 2^e m``, ``m`` in ``[sqrt(1/2), sqrt(2))``, ``ln m = 2 atanh(s)``,
    ``s = (m - 1) / (m + 1)``, the series to ``s^21``."""
    bits = _bits(x)
    m = _float((bits & 0x000FFFFFFFFFFFFF) | 0x3FF0000000000000)
    big = m > _SQRT2
    m = select(big, 0.5 * m, m)
    e = float((bits >> 52) - 1023) + select(big, 1.0, 0.0)
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    p = _horner(_ATANH_SERIES, z)
    return e, 2.0 * s, 2.0 * s * z * p


@njit(cache=True, forceinline=True, error_model="numpy")
def pow_abs(x: float, a: float) -> float:
    """``|x|^a`` for ``a > 0`` (0 for ``|x| < 1e-300``): ``e^(a ln|x|)`` with ``ln|x|`` and
    its product by ``a`` carried in two parts (a single double would lose ``|a ln x|``
    times an ulp, 20 ulp of the result at ``x = 1e-8``)."""
    ax = abs(x)
    e, s2, tail = _log_parts(max(ax, 1e-300))
    head = e * _LN2_HI  # exact: _LN2_HI has 32 significant bits
    t = s2 + tail
    hi = head + t
    lo = ((head - hi) + t) + ((s2 - t) + tail) + e * _LN2_LO
    y = a * hi
    y_lo = _fma(a, hi, -y) + a * lo
    return select(ax >= 1e-300, exp(y) * (1.0 + y_lo), 0.0)


_TWO_OVER_PI = 0.6366197723675814
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624879595063154e-21


@njit(cache=True, forceinline=True, error_model="numpy")
def sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``: ``x = q pi/2 + r``, ``|r| <= pi/4``, Taylor series to ``r^16``."""
    t = x * _TWO_OVER_PI + _ROUND
    q = t - _ROUND
    r = ((x - q * _PIO2_1) - q * _PIO2_2) - q * _PIO2_3
    z = r * r
    s = _horner(_SIN_TAYLOR, z)
    sin_r = r + r * z * s
    c = _horner(_COS_TAYLOR, z)
    cos_r = 1.0 + z * c
    quadrant = _bits(t) - _bits(_ROUND)
    odd = (quadrant & 1) != 0
    sin_x = select(odd, cos_r, sin_r)
    cos_x = select(odd, sin_r, cos_r)
    sin_x = select((quadrant & 2) != 0, -sin_x, sin_x)
    cos_x = select(((quadrant + 1) & 2) != 0, -cos_x, cos_x)
    return sin_x, cos_x


#: Cephes ``atan.c``: ``atan x = x + x z P(z) / Q(z)``, ``z = x^2``, for ``|x| <= 0.66``.
_ATAN_P = (
    -8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
    -1.228866684490136173410e2, -6.485021904942025371773e1,
)  # fmt: skip
_ATAN_Q = (
    2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
    4.853903996359136964868e2, 1.945506571482613964425e2,
)  # fmt: skip
_PI_LO = 6.123233995736765886130e-17


@njit(cache=True, forceinline=True, error_model="numpy")
def atan2(y: float, x: float) -> float:
    """The angle of ``(x, y)`` in ``[-pi, pi]``: ``atan`` of the smaller over the larger of
    ``|x|, |y|`` (shifted by pi/4 above 0.66), then placed in its octant."""
    ax, ay = abs(x), abs(y)
    swap = ay > ax
    num = select(swap, ax, ay)
    den = select(swap, ay, ax)
    t = select(den > 0.0, num / den, 0.0)
    shifted = t > 0.66
    t = select(shifted, (t - 1.0) / (t + 1.0), t)
    z = t * t
    p = (((_ATAN_P[0] * z + _ATAN_P[1]) * z + _ATAN_P[2]) * z + _ATAN_P[3]) * z + _ATAN_P[4]
    q = ((((z + _ATAN_Q[0]) * z + _ATAN_Q[1]) * z + _ATAN_Q[2]) * z + _ATAN_Q[3]) * z + _ATAN_Q[4]
    a = t * (z * p / q) + t
    a = select(shifted, 0.25 * math.pi + (a + 0.5 * _PI_LO), a)
    a = select(swap, 0.5 * math.pi - a, a)
    a = select(x < 0.0, math.pi - a, a)
    return math.copysign(a, y)


#: Moshier's rational approximation of tanh on |x| <= 0.625 (Cephes ``tanh.c``):
#: ``tanh x = x + x^3 P(x^2) / Q(x^2)``.
_TANH_P = (-9.64399179425052238628e-1, -9.92877231001918586564e1, -1.61468768441708447952e3)
_TANH_Q = (1.12811678491632931402e2, 2.23548839060100448583e3, 4.84406305325125486048e3)


#: Where ``tanh``'s rational form ends and its ``exp`` form begins.
TANH_RATIONAL_MAX = 0.625


@njit(cache=True, forceinline=True, error_model="numpy")
def tanh(x: float, tails: bool = True) -> float:
    """``tanh x``: the rational form for ``|x| <= TANH_RATIONAL_MAX``, ``1 - 2 / (e^(2|x|) + 1)``
    beyond. ``tails=False`` (a constant) leaves the ``exp`` form out, for a caller that knows
    every ``|x|`` is within the rational range: the same value there, and no ``exp``."""
    z = abs(x)
    s = x * x
    p = (_TANH_P[0] * s + _TANH_P[1]) * s + _TANH_P[2]
    q = ((s + _TANH_Q[0]) * s + _TANH_Q[1]) * s + _TANH_Q[2]
    small = x + x * s * (p / q)
    if not tails:
        return small
    large = math.copysign(1.0 - 2.0 / (exp(2.0 * z) + 1.0), x)
    return select(z <= TANH_RATIONAL_MAX, small, large)
