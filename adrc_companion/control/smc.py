"""Super-twisting sliding-mode control, Eqs. 48-51, with the law derived from sigma-dot.

For a channel ``x'' = a + d`` (``a`` the commanded acceleration, ``d`` the
lumped disturbance), error ``e = x_d - x`` and surface ``sigma = c e + e'``
(Eq. 48)::

    sigma' = c e' + x_d'' - a - d

Choosing ``a = c e' + x_d'' - d_hat - S`` with the super-twisting term
``S = -k sig^(1/2)(sigma) + eta``, ``eta' = -w sign(sigma)`` (Eqs. 50-51)
gives ``sigma' = -k sig^(1/2)(sigma) + eta - (d - d_hat)``: the standard
super-twisting form, which reaches ``sigma = 0`` in finite time for a
Lipschitz estimation error. Eq. 49 as printed omits the feed-forward
``c e' + x_d''`` and adds ``d_hat`` with the opposite sign (PAPER_NOTES 5).

An optional boundary layer ``delta`` (units of sigma) replaces ``sig^(1/2)`` and
``sign`` by their chords for ``|sigma| < delta`` (``nonlinear.fal``): there the law
is a PI on sigma with gains ``k / sqrt(delta)`` and ``w / delta``. Behind an
actuator that lags (the attitude chain, for the position loop) the unbounded
slope of ``sig^(1/2)`` at zero sustains a limit cycle; the layer removes it.
``delta = 0`` is the law above exactly.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._channels import as_channels, shaped
from .nonlinear import fal, zone_slope


@njit(cache=True, forceinline=True, error_model="numpy")
def super_twisting_update(
    p: np.ndarray,
    eta: float,
    e: float,
    de: float,
    acc_ref: float,
    d_hat: float,
    dt: float,
) -> tuple[float, float, float]:
    """Commanded acceleration, sigma and the new integrator ``eta``;
    ``p = super_twisting_params(c, k, w, f, delta)``.

    ``f = 1`` is the law derived above; ``f = 0`` drops the feed-forward
    ``c e' + x_d''`` as Eq. 49 prints it (Theorem 3 then treats it as a
    perturbation the super-twisting term must dominate). ``delta`` is the
    boundary layer (0: none).
    """
    c, k, w, delta = p[0], p[1], p[2], p[4]
    sigma = c * e + de
    s = -k * fal(sigma, 0.5, delta, p[5]) + eta
    return (
        p[3] * (c * de + acc_ref) - d_hat - s,
        sigma,
        eta - dt * w * fal(sigma, 0.0, delta, p[6]),
    )


def super_twisting_params(
    c: float, k: float, w: float, feedforward: bool = True, boundary_layer: float = 0.0
) -> np.ndarray:
    """The parameter vector of ``super_twisting_update`` (Table 3's gains, the law's form
    and the boundary layer with its two slopes)."""
    return np.array(
        [
            c, k, w, float(feedforward), boundary_layer,
            zone_slope(0.5, boundary_layer), zone_slope(0.0, boundary_layer),
        ]
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def _stw_batch(p, eta, e, de, acc_ref, d_hat, dt, acc, sigma):
    for j in range(e.shape[0]):
        acc[j], sigma[j], eta[j] = super_twisting_update(
            p, eta[j], e[j], de[j], acc_ref[j], d_hat[j], dt
        )


class SuperTwistingSMC:
    """STW-SMC over channels of shape ``shape``; Table 3: c = 2, k = 2 (position) or 6
    (attitude), w = 5.5625; ``boundary_layer`` in units of sigma (0: none)."""

    def __init__(
        self,
        c: float = 2.0,
        k: float = 2.0,
        w: float = 5.5625,
        shape: tuple[int, ...] = (),
        boundary_layer: float = 0.0,
    ) -> None:
        self.params = super_twisting_params(c, k, w, True, boundary_layer)
        self.shape = tuple(shape)
        n = int(np.prod(self.shape, dtype=int))
        self._eta = np.zeros(n)
        self._sigma = np.zeros(n)
        self._acc = np.zeros(n)

    def reset(self) -> None:
        self._eta[:] = 0.0
        self._sigma[:] = 0.0

    def step(self, e, de, acc_ref, d_hat, dt: float) -> float | np.ndarray:
        """Commanded acceleration for errors ``e``, ``de``, reference acceleration and ``d_hat``."""
        args = [as_channels(a, self.shape) for a in (e, de, acc_ref, d_hat)]
        _stw_batch(self.params, self._eta, *args, dt, self._acc, self._sigma)
        return shaped(self._acc.copy(), self.shape)

    @property
    def sigma(self) -> float | np.ndarray:
        """The sliding variable of the last step."""
        return shaped(self._sigma.copy(), self.shape)

    @property
    def eta(self) -> float | np.ndarray:
        """The super-twisting integrator."""
        return shaped(self._eta.copy(), self.shape)
