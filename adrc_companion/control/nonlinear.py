"""The shared nonlinearities of the paper, as compiled scalar functions.

Every block of ``adrc_companion.control`` builds on these, inside compiled
loops over a batch of channels, so one implementation serves one vehicle and
N vehicles.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def sign(x: float) -> float:
    """sign(x) with sign(0) = 0 (Section 3.1)."""
    return (x > 0.0) - (x < 0.0)


@njit(cache=True, inline="always")
def sig(x: float, a: float) -> float:
    """``sig^a(x) = sign(x) |x|^a``, written ``⌊x⌉^a`` in Eqs. 29, 50 and 63-64."""
    if x == 0.0:
        return 0.0
    if a == 0.5:
        # The super-twisting exponent: sqrt (correctly rounded, far cheaper) gives the same
        # bits as glibc's pow(x, 0.5) (checked on 4.5e8 arguments).
        return math.copysign(math.sqrt(abs(x)), x)
    return math.copysign(math.pow(abs(x), a), x)


def zone_slope(a: float, delta: float) -> float:
    """``delta^(a-1)``, the slope of ``fal(., a, delta)`` inside its zone (0 without one)."""
    return delta ** (a - 1.0) if delta > 0.0 else 0.0


@njit(cache=True, inline="always")
def fal(x: float, a: float, delta: float, slope: float) -> float:
    """``sig^a(x)`` with a linear zone: ``x delta^(a-1)`` for ``|x| < delta`` (Han's ``fal``).

    ``slope`` is ``zone_slope(a, delta)``, computed once with the parameters rather than a
    ``pow`` per call. Continuous at ``|x| = delta``; ``delta = 0`` is ``sig^a`` itself. For
    ``a < 1`` the slope of ``sig^a`` is unbounded at zero; the zone bounds it, which is what
    keeps a sampled or lagged loop around it from cycling (docs/paper-notes.md, point 5).
    ``a = 0`` gives ``sign`` with a saturated ramp, ``sat(x / delta)``.
    """
    if abs(x) < delta:
        return x * slope
    if a == 0.0:
        return sign(x)
    return sig(x, a)


#: Moshier's rational approximation of tanh on |x| <= 0.625 (Cephes ``tanh.c``):
#: ``tanh x = x + x^3 P(x^2) / Q(x^2)``, within 1 ulp of the exact value there.
_TANH_P = (-9.64399179425052238628e-1, -9.92877231001918586564e1, -1.61468768441708447952e3)
_TANH_Q = (1.12811678491632931402e2, 2.23548839060100448583e3, 4.84406305325125486048e3)


@njit(cache=True, inline="always")
def tanh(x: float) -> float:
    """``tanh(x)`` within 1.4 ulp (libm's: 1.2), inlined: a rational function for
    ``|x| <= 0.625`` and ``1 - 2 / (exp(2|x|) + 1)`` beyond.

    The TDs' arguments are almost always in the rational range, where this costs a third
    of a call to libm's ``tanh``: twelve of them a control step were a fifth of the
    cascade's time (docs/results.md, speed).
    """
    z = abs(x)
    if z > 0.625:
        r = 1.0 - 2.0 / (math.exp(2.0 * z) + 1.0)
        return r if x > 0.0 else -r
    s = x * x
    p = (_TANH_P[0] * s + _TANH_P[1]) * s + _TANH_P[2]
    q = ((s + _TANH_Q[0]) * s + _TANH_Q[1]) * s + _TANH_Q[2]
    return x + x * s * (p / q)


@njit(cache=True, inline="always")
def isig(x: float) -> float:
    """Improved sigmoid ``2 / (1 + exp(-x)) - 1`` of Eq. 18, as ``tanh(x / 2)``.

    The two are equal; the tanh form keeps its relative accuracy near zero, where the
    printed form loses it to cancellation. Near zero ``isig(x) ≈ x / 2`` (Eq. 21 drops
    the factor 1/2).
    """
    return tanh(0.5 * x)


@njit(cache=True, inline="always")
def sat(x: float, lo: float, hi: float) -> float:
    """Clamp ``x`` to ``[lo, hi]``."""
    return min(max(x, lo), hi)
