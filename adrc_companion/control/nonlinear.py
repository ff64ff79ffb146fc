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


@njit(cache=True, inline="always")
def isig(x: float) -> float:
    """Improved sigmoid ``2 / (1 + exp(-x)) - 1`` of Eq. 18, as ``tanh(x / 2)``.

    The two are equal; the tanh form cannot overflow for large ``|x|``.
    Near zero ``isig(x) ≈ x / 2`` (Eq. 21 drops the factor 1/2).
    """
    return math.tanh(0.5 * x)


@njit(cache=True, inline="always")
def sat(x: float, lo: float, hi: float) -> float:
    """Clamp ``x`` to ``[lo, hi]``."""
    return min(max(x, lo), hi)
