"""Tracking differentiators: ISTD (Eq. 22), Han's TD (Eq. 60), sigmoid TD (Eq. 61).

Each filters an input ``v`` (any unit) into a tracked signal ``x1``, its
derivative ``x2`` (unit/s) and the derivative of ``x2`` (unit/s^2), the
second-order form of Lemma 1::

    dx1/dt = x2,    dx2/dt = f(x1 - v, x2)

integrated by explicit Euler at the caller's ``dt`` (s). The compiled pure
function ``td_update`` (state in, state out) is the implementation; ``td_batch``
and the cascade kernel loop it over channels, the classes hold state for one
channel or an array of channels.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._channels import as_channels, shaped
from .lane_math import pow_abs, select
from .nonlinear import isig, isig_reach, sign, tanh

TD_HAN, TD_SIGMOID, TD_ISTD = 0, 1, 2
N_TD_PARAMS = 6
#: ISTD attractor forms (PAPER_NOTES 1): ``sigmoid`` = a|e|^s isig(b e); ``terminal`` = a sig^s(e).
ISTD_ATTRACTORS = ("sigmoid", "terminal")


@njit(cache=True, forceinline=True, error_model="numpy")
def _sigmoid_arguments(kind: int, p: np.ndarray, x1: float, x2: float, v: float):
    """The error and the arguments of the kind's two sigmoids (``isig`` for the ISTD,
    ``tanh`` for the sigmoid TD; zeros for Han's, which has none)."""
    e = x1 - v
    r = p[0]
    if kind == TD_ISTD:
        return e, p[2] * e, x2 / r
    if kind == TD_HAN:
        return e, 0.0, 0.0
    return e, 0.5 * p[2] * e, 0.5 * p[4] * x2 / r


@njit(cache=True, forceinline=True, error_model="numpy")
def td_tail_reach(kind: int, p: np.ndarray, x1: float, x2: float, v: float) -> float:
    """The largest ``tanh`` argument ``td_acceleration`` meets at this state: above
    ``TANH_RATIONAL_MAX`` it needs ``tanh``'s tails (``tails=True``)."""
    _, a, b = _sigmoid_arguments(kind, p, x1, x2, v)
    if kind == TD_ISTD:
        return max(isig_reach(a), isig_reach(b))
    return max(abs(a), abs(b))


@njit(cache=True, forceinline=True, error_model="numpy")
def td_acceleration(
    kind: int, p: np.ndarray, x1: float, x2: float, v: float, tails: bool = True
) -> float:
    """``dx2/dt`` of the tracking differentiator ``kind`` with parameters ``p``; ``tails``
    as in ``lane_math.tanh`` (``False`` only where ``td_tail_reach`` is within range)."""
    e, a, b = _sigmoid_arguments(kind, p, x1, x2, v)
    r = p[0]
    if kind == TD_ISTD:
        alpha, gamma, sigma = p[1], p[3], p[4]
        power = pow_abs(e, sigma)
        sigmoid = alpha * power * isig(a, tails)
        terminal = alpha * select(e == 0.0, 0.0, math.copysign(power, e))
        pull = select(p[5] == 0.0, sigmoid, terminal)
        return -r * r * (pull + gamma * isig(b, tails))
    if kind == TD_HAN:
        return -r * sign(e + x2 * abs(x2) / (2.0 * r))
    mu0, mu2 = p[1], p[3]
    return -r * r * (0.5 * mu0 * tanh(a, tails) + 0.5 * mu2 * tanh(b, tails))


@njit(cache=True, forceinline=True, error_model="numpy")
def td_update(
    kind: int, p: np.ndarray, x1: float, x2: float, v: float, dt: float, tails: bool = True
) -> tuple[float, float, float]:
    """One Euler step of the TD at ``(x1, x2)`` towards ``v``: the new ``(x1, x2)`` and dx2/dt."""
    acc = td_acceleration(kind, p, x1, x2, v, tails)
    return x1 + dt * x2, x2 + dt * acc, acc


@njit(cache=True, error_model="numpy")
def td_batch(kind, p, x, v, dt, acc):
    """``td_update`` over flat channels: ``x`` (2n,), ``v`` and ``acc`` (n,)."""
    for i in range(v.shape[0]):
        x[2 * i], x[2 * i + 1], acc[i] = td_update(kind, p, x[2 * i], x[2 * i + 1], v[i], dt)


class TrackingDifferentiator:
    """A tracking differentiator over channels of shape ``shape`` (``()`` = one signal)."""

    kind: int

    def __init__(self, params: np.ndarray, shape: tuple[int, ...] = ()) -> None:
        self.params = np.asarray(params, dtype=float)
        self.shape = tuple(shape)
        n = int(np.prod(self.shape, dtype=int))
        self._x = np.zeros(2 * n)
        self._acc = np.zeros(n)

    def reset(self, value: float | np.ndarray = 0.0, rate: float | np.ndarray = 0.0) -> None:
        """Start at ``x1 = value``, ``x2 = rate`` (PAPER_NOTES 12: start on the reference)."""
        self._x[0::2] = as_channels(value, self.shape)
        self._x[1::2] = as_channels(rate, self.shape)
        self._acc[:] = 0.0

    def step(self, v: float | np.ndarray, dt: float) -> float | np.ndarray:
        """Advance by ``dt`` (s) towards input ``v``; returns the tracked signal x1."""
        td_batch(self.kind, self.params, self._x, as_channels(v, self.shape), dt, self._acc)
        return self.value

    @property
    def value(self) -> float | np.ndarray:
        """x1, the tracked signal."""
        return shaped(self._x[0::2].copy(), self.shape)

    @property
    def rate(self) -> float | np.ndarray:
        """x2, the derivative estimate (unit/s)."""
        return shaped(self._x[1::2].copy(), self.shape)

    @property
    def acceleration(self) -> float | np.ndarray:
        """dx2/dt of the last step (unit/s^2)."""
        return shaped(self._acc.copy(), self.shape)


def istd_params(
    R: float = 30.0,
    alpha: float = 8.0,
    beta: float = 10.0,
    gamma: float = 10.0,
    sigma: float = 0.9,
    attractor: str = "sigmoid",
) -> np.ndarray:
    """Parameter vector of the ISTD (defaults: Section 4.1)."""
    return np.array([R, alpha, beta, gamma, sigma, ISTD_ATTRACTORS.index(attractor)], dtype=float)


class ImprovedSigmoidTD(TrackingDifferentiator):
    """ISTD, Eq. 22 read as ``-R^2 [a |e|^s isig(b e) + g isig(x2 / R)]`` (PAPER_NOTES 1).

    Near ``e = 0`` the pull is ``(a b / 2) sign(e) |e|^(1 + s)``, weaker than
    linear: the sigmoid form is not a terminal attractor. ``attractor =
    "terminal"`` uses ``a sig^s(e)`` instead, which is.
    """

    kind = TD_ISTD

    def __init__(self, shape: tuple[int, ...] = (), **params: float | str) -> None:
        super().__init__(istd_params(**params), shape)


class HanTD(TrackingDifferentiator):
    """Han's TD, Eq. 60: ``dx2/dt = -R sign(e + x2 |x2| / (2R))``."""

    kind = TD_HAN

    def __init__(self, R: float = 30.0, shape: tuple[int, ...] = ()) -> None:
        super().__init__(np.array([R, 0, 0, 0, 0, 0], dtype=float), shape)


class SigmoidTD(TrackingDifferentiator):
    """Sigmoid TD of Eq. 61 with ``sig(x; a, b) = a / (1 + exp(-b x)) - a / 2``."""

    kind = TD_SIGMOID

    def __init__(
        self,
        R: float = 30.0,
        mu0: float = 5.0,
        mu1: float = 5.0,
        mu2: float = 2.0,
        mu3: float = 2.0,
        shape: tuple[int, ...] = (),
    ) -> None:
        super().__init__(np.array([R, mu0, mu1, mu2, mu3, 0], dtype=float), shape)
