"""The onboard flight stack: a setpoint and the vehicle's state -> the plant's wrench.

Runs at the plant rate. External actuator setpoints bypass every loop:
``wrench = denormalise(controls)`` converted FRD -> FLU, nothing else, so an
offline simulation with the same zero-order hold reproduces it exactly.
"""

from __future__ import annotations

import math

import numpy as np

from .frames import NedState, wrench_frd_to_flu
from .onboard import (
    AttitudeControl,
    AttitudeGains,
    PositionControl,
    PositionGains,
    PositionSetpoint,
    RateControl,
    RateGains,
    ThrustCurve,
)
from .params import ParamTable
from .setpoints import ActuatorSetpoint, AttitudeSetpoint, Setpoint

#: How far (m) the height target of a GUIDED climb rate may run from the vehicle.
CLIMB_LEASH_M = 1.0


def denormalise(controls: np.ndarray, params: ParamTable) -> np.ndarray:
    """Plant wrench (FLU) of actuator controls [roll, pitch, yaw in -1..1, throttle 0..1].

    ``torque_frd = controls[:3] * MOCK_TRQ_FS_{R,P,Y}`` (N m) and
    ``thrust = controls[3] * MOCK_THR_FS`` (N); values outside the ranges are clipped.
    """
    # Floats, not arrays: this runs at every plant step. FRD -> FLU negates pitch and yaw.
    roll, pitch, yaw, throttle = np.asarray(controls, dtype=float).tolist()
    return np.array([
        min(max(throttle, 0.0), 1.0) * params["MOCK_THR_FS"],
        min(max(roll, -1.0), 1.0) * params["MOCK_TRQ_FS_R"],
        -(min(max(pitch, -1.0), 1.0) * params["MOCK_TRQ_FS_P"]),
        -(min(max(yaw, -1.0), 1.0) * params["MOCK_TRQ_FS_Y"]),
    ])  # fmt: skip


def torque_full_scale(params: ParamTable) -> np.ndarray:
    """Roll, pitch, yaw torque (N m) at normalised control 1."""
    return np.array([params["MOCK_TRQ_FS_R"], params["MOCK_TRQ_FS_P"], params["MOCK_TRQ_FS_Y"]])


def _gains(p: ParamTable) -> tuple[RateGains, AttitudeGains, PositionGains]:
    axes = ("ROLL", "PITCH", "YAW")
    rate = RateGains(
        p=tuple(p[f"MC_{a}RATE_P"] for a in axes),
        i=tuple(p[f"MC_{a}RATE_I"] for a in axes),
        d=tuple(p[f"MC_{a}RATE_D"] for a in axes),
        int_limit=(p["MC_RR_INT_LIM"], p["MC_PR_INT_LIM"], p["MC_YR_INT_LIM"]),
    )
    attitude = AttitudeGains(
        p=(p["MC_ROLL_P"], p["MC_PITCH_P"], p["MC_YAW_P"]),
        rate_max=tuple(math.radians(p[f"MC_{a}RATE_MAX"]) for a in axes),
    )
    position = PositionGains(
        xy_p=p["MPC_XY_P"],
        z_p=p["MPC_Z_P"],
        xy_vel_p=p["MPC_XY_VEL_P_ACC"],
        xy_vel_i=p["MPC_XY_VEL_I_ACC"],
        z_vel_p=p["MPC_Z_VEL_P_ACC"],
        z_vel_i=p["MPC_Z_VEL_I_ACC"],
        xy_vel_max=p["MPC_XY_VEL_MAX"],
        z_vel_max_up=p["MPC_Z_VEL_MAX_UP"],
        z_vel_max_dn=p["MPC_Z_VEL_MAX_DN"],
        tilt_max=math.radians(p["MPC_TILTMAX_AIR"]),
        hover=p["MPC_THR_HOVER"],
        gravity=p["MOCK_GRAVITY"],
    )
    return rate, attitude, position


class Autopilot:
    """Position, attitude and rate loops with the thrust curve, configured from parameters."""

    def __init__(self, params: ParamTable) -> None:
        self.params = params
        rate, attitude, position = _gains(params)
        self.rate = RateControl(rate)
        self.attitude = AttitudeControl(attitude)
        self.position = PositionControl(position)
        self._thrust = 0.0
        self._climb_target: float | None = None  # NED z (m) a climb-rate setpoint integrates
        self.configure()

    def configure(self) -> None:
        """(Re)read gains, thrust curve and full scales from the parameters (after a PARAM_SET)."""
        p = self.params
        self.rate.gains, self.attitude.gains, self.position.gains = _gains(p)
        weight = p["MOCK_MASS"] * p["MOCK_GRAVITY"]
        self.curve = ThrustCurve(p["MPC_THR_HOVER"], weight, p["MOCK_THR_FS"])
        self.torque_fs = torque_full_scale(p)

    def reset(self) -> None:
        """Clear every integrator (motors off)."""
        self.rate.reset()
        self.position.reset()
        self._thrust = 0.0
        self._climb_target = None

    def wrench(self, sp: Setpoint | None, ned: NedState, landed: bool, dt: float) -> np.ndarray:
        """Plant wrench [u_T (N), tau (N m) x3] in FLU for setpoint ``sp`` (None: motors off)."""
        if sp is None:
            self.reset()
            return np.zeros(4)
        if isinstance(sp, ActuatorSetpoint):
            self._climb_target = None
            return denormalise(sp.controls, self.params)
        if isinstance(sp, PositionSetpoint):
            self._climb_target = None
            q_sp, thrust = self.position.step(sp, ned.position, ned.velocity, ned.euler[2], dt)
            rate_sp = self.attitude.step(ned.q, q_sp, sp.yaw_rate)
        else:
            rate_sp, thrust = self._attitude_target(sp, ned, dt)
        self._thrust = thrust
        torque = self.rate.step(rate_sp, ned.rates, dt, landed) * self.torque_fs
        return wrench_frd_to_flu(self.curve.newtons(thrust), torque)

    def _attitude_target(
        self, sp: AttitudeSetpoint, ned: NedState, dt: float
    ) -> tuple[np.ndarray, float]:
        rates = np.nan_to_num(sp.rates)
        if sp.q is not None:
            rate_sp = self.attitude.step(ned.q, sp.q, float(rates[2]))
        else:
            rate_sp = rates
        if sp.climb_rate is not None:
            return rate_sp, self._climb(sp.climb_rate, ned, dt)
        self._climb_target = None
        if sp.thrust is None:
            return rate_sp, self._thrust
        if self.params.flavour == "ardupilot" and self.params["ATC_ANGLE_BOOST"]:
            return rate_sp, angle_boost(sp.thrust, ned.euler[0], ned.euler[1])
        return rate_sp, sp.thrust

    def _climb(self, climb_rate: float, ned: NedState, dt: float) -> float:
        """ArduCopter's GUIDED climb rate (AC_PosControl::set_pos_target_z_from_climb_rate_cm):
        the rate moves a height target (kept within CLIMB_LEASH_M of the vehicle) that the
        height loop holds with the rate as feedforward, so 0.5 holds a height without drift."""
        z = float(ned.position[2])
        target = z if self._climb_target is None else self._climb_target - climb_rate * dt
        target = min(max(target, z - CLIMB_LEASH_M), z + CLIMB_LEASH_M)
        self._climb_target = target
        sp = PositionSetpoint(
            position=np.array([np.nan, np.nan, target]),
            velocity=np.array([np.nan, np.nan, -climb_rate]),
        )
        _, vertical = self.position.step(sp, ned.position, ned.velocity, ned.euler[2], dt)
        if self.params["ATC_ANGLE_BOOST"]:
            return angle_boost(vertical, ned.euler[0], ned.euler[1])
        return vertical


def angle_boost(thrust: float, roll: float, pitch: float) -> float:
    """ArduCopter's angle boost (AC_AttitudeControl_Multi::get_throttle_boosted) of a GUIDED
    thrust: ``thrust * min(10 c, 1) / max(c, 0.1)`` with ``c = cos roll cos pitch``, at most 1."""
    c = math.cos(roll) * math.cos(pitch)
    return min(thrust * min(max(10.0 * c, 0.0), 1.0) / max(c, 0.1), 1.0)
