"""Attitude P loop (PX4's AttitudeControl, without its yaw de-prioritisation)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..frames import dcm_to_quat, quat_conjugate, quat_multiply


@dataclass(frozen=True)
class AttitudeGains:
    """``p`` (roll, pitch, yaw) in 1/s (MC_*_P); ``rate_max`` (3,) in rad/s (MC_*RATE_MAX)."""

    p: tuple[float, float, float]
    rate_max: tuple[float, float, float]


class AttitudeControl:
    """Quaternion error -> FRD body-rate setpoint: ``w_sp = 2 sign(qe_w) qe_xyz * P + ff``."""

    def __init__(self, gains: AttitudeGains) -> None:
        self.gains = gains

    def step(self, q: np.ndarray, q_sp: np.ndarray, yaw_rate_ff: float = 0.0) -> np.ndarray:
        """Body-rate setpoint (3,) rad/s for attitude ``q`` and ``q_sp`` ([w,x,y,z], FRD->NED)."""
        qe = quat_multiply(quat_conjugate(q), q_sp)
        sign = 1.0 if qe[0] >= 0.0 else -1.0
        rate_sp = 2.0 * sign * qe[1:] * np.asarray(self.gains.p)
        rate_sp[2] += yaw_rate_ff
        lim = np.asarray(self.gains.rate_max)
        return np.clip(rate_sp, -lim, lim)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs ~100 µs of axis juggling for 3-vectors; this runs at the plant rate.
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def attitude_from_thrust_vector(thrust_ned: np.ndarray, yaw: float) -> np.ndarray:
    """Attitude (quaternion FRD->NED) with -z body along ``thrust_ned``, heading ``yaw`` (rad)."""
    norm = math.sqrt(float(thrust_ned @ thrust_ned))
    body_z = np.array([0.0, 0.0, 1.0]) if norm < 1e-9 else -thrust_ned / norm
    body_x = _cross(np.array([-math.sin(yaw), math.cos(yaw), 0.0]), body_z)
    size = math.sqrt(float(body_x @ body_x))
    if size < 1e-6:
        body_x, size = np.array([math.cos(yaw), math.sin(yaw), 0.0]), 1.0
    body_x /= size
    return dcm_to_quat(np.column_stack([body_x, _cross(body_z, body_x), body_z]))
