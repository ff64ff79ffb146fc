"""Position and velocity loops (a reduced PX4 PositionControl) in NED.

Position P -> velocity setpoint (limited) -> velocity PI -> acceleration
setpoint -> thrust vector, tilt-limited, scaled so that the hover thrust
MPC_THR_HOVER holds the weight -> attitude and normalised collective thrust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .attitude import attitude_from_thrust_vector


@dataclass(frozen=True)
class PositionGains:
    """Gains and limits: ``xy_p``, ``z_p`` (1/s); velocity ``*_vel_p`` (1/s), ``*_vel_i`` (1/s^2);
    speed limits (m/s), ``tilt_max`` (rad), ``hover`` (normalised), ``gravity`` (m/s^2)."""

    xy_p: float
    z_p: float
    xy_vel_p: float
    xy_vel_i: float
    z_vel_p: float
    z_vel_i: float
    xy_vel_max: float
    z_vel_max_up: float
    z_vel_max_dn: float
    tilt_max: float
    hover: float
    gravity: float


@dataclass
class PositionSetpoint:
    """NED position (m) and/or velocity (m/s); NaN components are not controlled.

    A NaN position axis with a finite velocity is velocity-controlled; when
    both are finite the velocity is a feedforward. ``yaw`` (rad) NaN keeps the
    current heading; ``yaw_rate`` (rad/s) is a feedforward.
    """

    position: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    velocity: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    yaw: float = math.nan
    yaw_rate: float = 0.0


class PositionControl:
    """Reduced PX4 multicopter position controller producing (q_sp, thrust 0..1)."""

    def __init__(self, gains: PositionGains) -> None:
        self.gains = gains
        self.reset()

    def reset(self) -> None:
        """Clear the velocity integrator."""
        self._vel_int = np.zeros(3)

    def velocity_setpoint(self, sp: PositionSetpoint, position: np.ndarray) -> np.ndarray:
        """Limited velocity setpoint (3,) NED from the position error and the feedforward."""
        g = self.gains
        kp = np.array([g.xy_p, g.xy_p, g.z_p])
        ff = np.nan_to_num(sp.velocity)
        v = np.where(np.isfinite(sp.position), kp * (sp.position - position), 0.0) + ff
        horizontal = math.hypot(v[0], v[1])
        if horizontal > g.xy_vel_max:
            v[:2] *= g.xy_vel_max / horizontal
        v[2] = min(max(v[2], -g.z_vel_max_up), g.z_vel_max_dn)
        return v

    def step(
        self,
        sp: PositionSetpoint,
        position: np.ndarray,
        velocity: np.ndarray,
        yaw: float,
        dt: float,
    ) -> tuple[np.ndarray, float]:
        """Attitude setpoint (quaternion, FRD->NED) and normalised thrust for the setpoint."""
        g = self.gains
        v_sp = self.velocity_setpoint(sp, position)
        controlled = np.isfinite(sp.position) | np.isfinite(sp.velocity)
        err = np.where(controlled, v_sp - velocity, 0.0)
        kp = np.array([g.xy_vel_p, g.xy_vel_p, g.z_vel_p])
        ki = np.array([g.xy_vel_i, g.xy_vel_i, g.z_vel_i])
        acc = kp * err + self._vel_int
        self._vel_int = np.clip(self._vel_int + ki * err * dt, -g.gravity, g.gravity)
        # Specific force the rotors must produce, in units of g (hover: [0, 0, -1]).
        thrust = (acc - np.array([0.0, 0.0, g.gravity])) / g.gravity
        thrust[2] = min(thrust[2], -0.1)
        horizontal = math.hypot(thrust[0], thrust[1])
        max_h = -thrust[2] * math.tan(g.tilt_max)
        if horizontal > max_h:
            thrust[:2] *= max_h / horizontal
        heading = yaw if not math.isfinite(sp.yaw) else sp.yaw
        q_sp = attitude_from_thrust_vector(thrust, heading)
        return q_sp, min(math.sqrt(float(thrust @ thrust)) * g.hover, 1.0)
