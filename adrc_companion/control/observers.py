"""Extended state observers: LESO (Eq. 62), FTESO (Eq. 63), FXESO (Eq. 64), VGFESO (Eqs. 29-30).

Each observes a channel ``y'' = b0 u + d`` from the measurement ``y`` and
the known input ``bu = b0 u`` (unit/s^2), estimating ``z1 ≈ y``, ``z2 ≈ y'``
and the extended state ``z3 ≈ d`` (the lumped disturbance, unit/s^2). The
error is ``e = z1 - y`` and every correction enters with a minus sign: the
signs printed in Eqs. 62-64 make the observers unstable for this error
convention, and the second line of Eqs. 63-64 is read with ``z3`` for ``z2``
(PAPER_NOTES 2). State per channel: ``[z1, z2, z3, L]`` (``L`` is used by
the VGFESO only). Explicit Euler at the caller's ``dt`` (s).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._channels import as_channels, block_params, shaped
from .lane_math import pow_abs, select, sqrt
from .nonlinear import fal, sig, sign, zone_slope

ESO_LINEAR, ESO_FINITE_TIME, ESO_FIXED_TIME, ESO_VARIABLE_GAIN = 0, 1, 2, 3
N_ESO_PARAMS = 10
#: VGFESO adaptation rules (PAPER_NOTES 3), see ``VariableGainESO``.
GAIN_RULES = ("inside", "outside", "closed_form")


@njit(cache=True, forceinline=True, error_model="numpy")
def vgfeso_gain(p: np.ndarray, L: float, e: float, dt: float) -> float:
    """The adapted ``L`` after one step of the configured rule (Eq. 30 and the text after it)."""
    k, eps, rule, floor = p[1], p[2], p[5], p[4]
    ae = abs(e)
    step = L + dt * k * ae
    inside = select(ae <= eps, step, L)
    outside = select(ae > eps, step, L)
    closed_form = 0.5 * p[9] * min(e * e, eps * eps)
    return max(select(rule == 0.0, inside, select(rule == 1.0, outside, closed_form)), floor)


@njit(cache=True, forceinline=True, error_model="numpy")
def eso_needs_tails(kind: int, p: np.ndarray, reach: float) -> bool:
    """Whether observers whose largest error ``|z1 - y|`` is ``reach`` need ``eso_update``'s
    ``tails``: all but a VGFESO with every error inside its linear zone."""
    return kind != ESO_VARIABLE_GAIN or not reach < p[6]


@njit(cache=True, forceinline=True, error_model="numpy")
def eso_update(
    kind: int,
    p: np.ndarray,
    z1: float,
    z2: float,
    z3: float,
    L: float,
    y: float,
    bu: float,
    dt: float,
    tails: bool = True,
) -> tuple[float, float, float, float]:
    """One Euler step of the observer at ``(z1, z2, z3, L)``; returns the new state.
    ``tails=False`` (a constant) is for a VGFESO whose error is inside its linear zone
    (``|z1 - y| < linear_zone``): there it needs none of its powers."""
    e = z1 - y
    if kind == ESO_LINEAR:
        c1, c2, c3 = p[0] * e, p[1] * e, p[2] * e
    elif kind == ESO_FINITE_TIME:
        a = p[3]
        c1 = p[0] * sig(e, 0.5 * (a + 1.0))
        c2 = p[1] * sig(e, 0.5 * (a + 1.0))
        c3 = p[2] * sig(e, a)
    elif kind == ESO_FIXED_TIME:
        al, be = p[3], p[4]
        c1 = p[0] * (sig(e, al) + sig(e, be))
        c2 = p[1] * (sig(e, 2.0 * al - 1.0) + sig(e, 2.0 * be - 1.0))
        c3 = p[2] * (sig(e, 3.0 * al - 2.0) + sig(e, 3.0 * be - 2.0)) + p[5] * sign(e)
    else:
        L = vgfeso_gain(p, L, e, dt)
        lam1, zone = p[0], p[6]
        s1 = fal(e, lam1, zone, p[7], tails)
        c1 = sqrt(L) * s1
        c2 = 0.5 * L * s1
        c3 = L * fal(e, 2.0 * lam1 - 1.0, zone, p[8], tails)
    return z1 + dt * (z2 - c1), z2 + dt * (z3 - c2 + bu), z3 - dt * c3, L


@njit(cache=True, error_model="numpy")
def eso_batch(kind, p, z, y, bu, dt):
    """``eso_update`` over flat channels: ``z`` (4n,), ``y`` and ``bu`` (n,)."""
    for i in range(y.shape[0]):
        o = 4 * i
        z[o], z[o + 1], z[o + 2], z[o + 3] = eso_update(
            kind, p, z[o], z[o + 1], z[o + 2], z[o + 3], y[i], bu[i], dt
        )


class ExtendedStateObserver:
    """An ESO over channels of shape ``shape`` (``()`` = one channel)."""

    kind: int

    def __init__(self, params: np.ndarray, shape: tuple[int, ...] = ()) -> None:
        self.params = block_params(params, N_ESO_PARAMS)  # one compiled signature for all kinds
        self.shape = tuple(shape)
        self._z = np.zeros(4 * int(np.prod(self.shape, dtype=int)))
        self.reset()

    def initial_gain(self) -> float:
        return 0.0

    def reset(
        self,
        y: float | np.ndarray = 0.0,
        rate: float | np.ndarray = 0.0,
        disturbance: float | np.ndarray = 0.0,
    ) -> None:
        """Start the estimates at ``[y, rate, disturbance]`` (Section 4.3 starts all at zero)."""
        self._z[0::4] = as_channels(y, self.shape)
        self._z[1::4] = as_channels(rate, self.shape)
        self._z[2::4] = as_channels(disturbance, self.shape)
        self._z[3::4] = self.initial_gain()

    def step(self, y: float | np.ndarray, bu: float | np.ndarray, dt: float) -> None:
        """Correct with measurement ``y`` and propagate with input ``bu`` over ``dt`` (s)."""
        eso_batch(
            self.kind,
            self.params,
            self._z,
            as_channels(y, self.shape),
            as_channels(bu, self.shape),
            dt,
        )

    def _column(self, k: int) -> float | np.ndarray:
        return shaped(self._z[k::4].copy(), self.shape)

    @property
    def estimate(self) -> float | np.ndarray:
        """z1, the estimate of the measured state."""
        return self._column(0)

    @property
    def rate(self) -> float | np.ndarray:
        """z2, the estimate of its derivative."""
        return self._column(1)

    @property
    def disturbance(self) -> float | np.ndarray:
        """z3, the lumped-disturbance estimate (unit/s^2)."""
        return self._column(2)

    @property
    def gain(self) -> float | np.ndarray:
        """L, the VGFESO's adapted gain (0 for the other observers)."""
        return self._column(3)


class LinearESO(ExtendedStateObserver):
    """LESO, Eq. 62 (Table 1: v = 5, 20, 50; the ADRC baseline uses 3w0, 3w0^2, w0^3)."""

    kind = ESO_LINEAR

    def __init__(self, v1=5.0, v2=20.0, v3=50.0, shape: tuple[int, ...] = ()) -> None:
        super().__init__(np.array([v1, v2, v3], dtype=float), shape)

    @classmethod
    def bandwidth(cls, omega0: float, shape: tuple[int, ...] = ()) -> LinearESO:
        """Gains ``3 w0, 3 w0^2, w0^3`` (Table 3, ADRC): all poles at ``-w0``."""
        return cls(3 * omega0, 3 * omega0**2, omega0**3, shape)


class FiniteTimeESO(ExtendedStateObserver):
    """FTESO, Eq. 63 as printed: exponents (a+1)/2, (a+1)/2, a (Table 1: 5, 20, 50, a = 0.4)."""

    kind = ESO_FINITE_TIME

    def __init__(self, k1=5.0, k2=20.0, k3=50.0, a=0.4, shape: tuple[int, ...] = ()) -> None:
        super().__init__(np.array([k1, k2, k3, a], dtype=float), shape)


class FixedTimeESO(ExtendedStateObserver):
    """FXESO, Eq. 64, the three gains read as mu1, mu2, mu3 = 5, 20, 50 (Table 1 repeats mu1)."""

    kind = ESO_FIXED_TIME

    def __init__(
        self, mu1=5.0, mu2=20.0, mu3=50.0, alpha=0.8, beta=1.2, gamma=2.0, shape=()
    ) -> None:
        super().__init__(np.array([mu1, mu2, mu3, alpha, beta, gamma], dtype=float), shape)


class VariableGainESO(ExtendedStateObserver):
    """VGFESO, Eq. 29: gains ``l1 = sqrt(L)``, ``l2 = L / 2``, ``l3 = L`` with exponents
    ``lambda1`` and ``lambda2 = 2 lambda1 - 1``; ``L(t)`` adapts by ``rule``:

    - ``inside`` (Eq. 30 as printed): ``dL/dt = k |e1|`` while ``|e1| <= eps``;
    - ``outside``: ``dL/dt = k |e1|`` while ``|e1| > eps`` (raise the gain until
      the error is inside the accuracy band);
    - ``closed_form`` (the text after Eq. 30): ``L = k' e1^2 / 2`` saturated at
      ``|e1| = eps``, ``k' = 2 (5 / ((lambda1 + 1) eps^3))^(2/3)``.

    ``L(0) = L0`` and ``L >= L_min`` always. Condition (34) needs
    ``lambda1 l1 l2 > l3``, i.e. ``L > (2 / lambda1)^2`` (11.1 for lambda1 = 0.6).

    ``linear_zone`` (units of ``y``, 0: none) makes both powers linear for
    ``|e1| < linear_zone`` (``nonlinear.fal``): ``sig^(2 lambda1 - 1)`` has an
    unbounded slope at zero, and stepped by explicit Euler at 1 ms it chatters
    (docs/paper-notes.md, point 5).
    """

    kind = ESO_VARIABLE_GAIN

    def __init__(
        self,
        lambda1: float = 0.6,
        k: float = 50.0,
        epsilon: float = 0.1,
        L0: float = 0.0,
        L_min: float = 0.0,
        rule: str = "inside",
        shape: tuple[int, ...] = (),
        linear_zone: float = 0.0,
    ) -> None:
        params = vgfeso_params(lambda1, k, epsilon, L0, L_min, rule, linear_zone)
        super().__init__(params, shape)

    def initial_gain(self) -> float:
        return max(self.params[3], self.params[4])


def vgfeso_params(
    lambda1: float, k: float, epsilon: float, L0: float, L_min: float, rule: str, zone: float
) -> np.ndarray:
    """The VGFESO's parameter vector (``VariableGainESO`` gives the defaults), with the linear
    zone's two slopes and the ``closed_form`` rule's ``k'``: constants computed here once,
    not in every vehicle's step."""
    return np.array(
        [
            lambda1, k, epsilon, L0, L_min, GAIN_RULES.index(rule), zone,
            zone_slope(lambda1, zone), zone_slope(2.0 * lambda1 - 1.0, zone),
            2.0 * pow_abs(5.0 / ((lambda1 + 1.0) * (epsilon * epsilon * epsilon)), 2.0 / 3.0),
        ]
    )  # fmt: skip
