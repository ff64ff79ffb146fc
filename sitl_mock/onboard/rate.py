"""Body-rate PID (PX4's RateControl): rate error -> normalised torque in FRD."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RateGains:
    """Per-axis (roll, pitch, yaw) gains in normalised torque units (MC_*RATE_P/I/D).

    ``p`` per rad/s, ``i`` per rad, ``d`` per rad/s^2, ``int_limit`` bounds the
    integrator (MC_*R_INT_LIM); the output is clipped to [-1, 1].
    """

    p: tuple[float, float, float]
    i: tuple[float, float, float]
    d: tuple[float, float, float]
    int_limit: tuple[float, float, float]


class RateControl:
    """``u = P e + I int(e) - D d(rate)/dt`` per axis; the D term acts on the measured rate."""

    def __init__(self, gains: RateGains) -> None:
        self.gains = gains
        self.reset()

    def reset(self) -> None:
        """Clear the integrator and the derivative memory."""
        self._integral = np.zeros(3)
        self._last_rate: np.ndarray | None = None

    def step(self, rate_sp: np.ndarray, rate: np.ndarray, dt: float, landed: bool) -> np.ndarray:
        """Normalised FRD torque (3,) in [-1, 1] for setpoint and measured body rates (rad/s)."""
        g = self.gains
        error = rate_sp - rate
        d_rate = np.zeros(3) if self._last_rate is None else (rate - self._last_rate) / dt
        self._last_rate = rate.copy()
        out = np.asarray(g.p) * error + self._integral - np.asarray(g.d) * d_rate
        if landed:
            self._integral[:] = 0.0
        else:
            # Anti-windup: integrate only while the output is not saturated in the same direction.
            grow = ~((np.abs(out) >= 1.0) & (np.sign(out) == np.sign(error)))
            lim = np.asarray(g.int_limit)
            self._integral = np.clip(
                self._integral + np.where(grow, np.asarray(g.i) * error * dt, 0.0), -lim, lim
            )
        return np.clip(out, -1.0, 1.0)
