"""The shared nonlinearities of the paper, as compiled scalar functions.

Every block of ``adrc_companion.control`` builds on these, inside compiled
loops over a batch of channels, so one implementation serves one vehicle and
N vehicles. They are branch-free and call no libm function (``lane_math``), so that
the cascade kernel's loops over vehicles vectorise.
"""

from __future__ import annotations

import math

from numba import njit

from .lane_math import pow_abs, select, sqrt, tanh


@njit(cache=True, forceinline=True, error_model="numpy")
def sign(x: float) -> float:
    """sign(x) with sign(0) = 0 (Section 3.1)."""
    return select(x > 0.0, 1.0, select(x < 0.0, -1.0, 0.0))


@njit(cache=True, forceinline=True, error_model="numpy")
def sig(x: float, a: float) -> float:
    """``sig^a(x) = sign(x) |x|^a``, written ``⌊x⌉^a`` in Eqs. 29, 50 and 63-64 (``a > 0``).

    ``a = 0.5`` (the super-twisting exponent) is a square root, exact and far cheaper; a
    caller whose ``a`` is a constant compiles only the form it uses.
    """
    power = select(a == 0.5, sqrt(abs(x)), pow_abs(x, a))
    return select(x == 0.0, 0.0, math.copysign(power, x))


def zone_slope(a: float, delta: float) -> float:
    """``delta^(a-1)``, the slope of ``fal(., a, delta)`` inside its zone (0 without one)."""
    return delta ** (a - 1.0) if delta > 0.0 else 0.0


@njit(cache=True, forceinline=True, error_model="numpy")
def fal(x: float, a: float, delta: float, slope: float, tails: bool = True) -> float:
    """``sig^a(x)`` with a linear zone: ``x delta^(a-1)`` for ``|x| < delta`` (Han's ``fal``).

    ``slope`` is ``zone_slope(a, delta)``, computed once with the parameters rather than a
    ``pow`` per call. Continuous at ``|x| = delta``; ``delta = 0`` is ``sig^a`` itself. For
    ``a < 1`` the slope of ``sig^a`` is unbounded at zero; the zone bounds it, which is what
    keeps a sampled or lagged loop around it from cycling (docs/paper-notes.md, point 5).
    ``a = 0`` gives ``sign`` with a saturated ramp, ``sat(x / delta)``. ``tails=False`` (a
    constant) leaves the power out, for a caller that knows ``|x| < delta``.
    """
    inside = x * slope
    if not tails:
        return inside
    outside = select(a == 0.0, sign(x), sig(x, a))
    return select(abs(x) < delta, inside, outside)


@njit(cache=True, forceinline=True, error_model="numpy")
def isig(x: float, tails: bool = True) -> float:
    """Improved sigmoid ``2 / (1 + exp(-x)) - 1`` of Eq. 18, as ``tanh(x / 2)``.

    The two are equal; the tanh form keeps its relative accuracy near zero, where the
    printed form loses it to cancellation. Near zero ``isig(x) ≈ x / 2`` (Eq. 21 drops
    the factor 1/2). ``tails`` as in ``tanh``; ``isig_reach`` tells when it matters.
    """
    return tanh(0.5 * x, tails)


@njit(cache=True, forceinline=True, error_model="numpy")
def isig_reach(x: float) -> float:
    """How far ``isig(x)``'s ``tanh`` argument is from zero: ``isig`` needs its tails where
    this exceeds ``TANH_RATIONAL_MAX``."""
    return abs(0.5 * x)


@njit(cache=True, forceinline=True, error_model="numpy")
def sat(x: float, lo: float, hi: float) -> float:
    """Clamp ``x`` to ``[lo, hi]``."""
    return min(max(x, lo), hi)
