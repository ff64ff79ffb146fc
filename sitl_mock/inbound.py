"""Decoding of incoming setpoint messages into ``setpoints`` objects, with validation.

A setpoint whose used fields are not finite, or whose frame or group is not
supported, decodes to None and changes nothing. Each decoded setpoint also
carries the sample time it names (µs): SET_ACTUATOR_CONTROL_TARGET's
``time_usec``, or ``time_boot_ms * 1000`` for the other two; in lockstep the
setpoint whose time equals the last published sample answers it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from .onboard import PositionSetpoint
from .params import ParamTable
from .setpoints import ActuatorSetpoint, AttitudeSetpoint, Setpoint

#: GUID_OPTIONS bit that makes ArduCopter read SET_ATTITUDE_TARGET.thrust as thrust.
GUID_THRUST_BIT = 8
#: ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET (development.xml, not in pymavlink's common yet).
THRUST_BODY_SET = 32
_RATE_IGNORE = (
    mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
    mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
    mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
)


def _finite(values: Any) -> bool:
    return all(map(math.isfinite, np.asarray(values, dtype=float).ravel().tolist()))


def attitude_target(msg: Any, params: ParamTable) -> tuple[AttitudeSetpoint, int] | None:
    """SET_ATTITUDE_TARGET -> setpoint (type_mask honoured; thrust per flavour)."""
    mask = msg.type_mask
    rates = np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate], dtype=float)
    used = np.array([not mask & bit for bit in _RATE_IGNORE])
    if not _finite(rates[used]):
        return None
    rates[~used] = np.nan
    q = None
    if not mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
        q = np.asarray(msg.q, dtype=float)
        norm = float(np.linalg.norm(q)) if _finite(q) else 0.0
        if not 0.5 < norm < 1.5:
            return None
        q = q / norm
    elif np.all(np.isnan(rates)):
        return None
    thrust, climb = None, None
    if not mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
        body = getattr(msg, "thrust_body", None)
        raw = -float(body[2]) if mask & THRUST_BODY_SET and body else float(msg.thrust)
        if not math.isfinite(raw):
            return None
        thrust = min(max(raw, 0.0), 1.0)
        if params.flavour == "ardupilot" and not int(params["GUID_OPTIONS"]) & GUID_THRUST_BIT:
            thrust, climb = None, _climb_rate(min(max(raw, 0.0), 1.0), params)
    return AttitudeSetpoint(q, rates, thrust, climb), msg.time_boot_ms * 1000


def _climb_rate(thrust: float, params: ParamTable) -> float:
    """ArduCopter (GCS_Mavlink.cpp): 0.5 holds height, 1 climbs at WPNAV_SPEED_UP, 0 sinks at
    WPNAV_SPEED_DN (m/s up)."""
    speed = params["WPNAV_SPEED_UP"] if thrust >= 0.5 else params["WPNAV_SPEED_DN"]
    return (thrust - 0.5) * 2.0 * speed / 100.0


def position_target_local_ned(msg: Any) -> tuple[PositionSetpoint, int] | None:
    """SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED; position and/or velocity)."""
    if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
        return None
    mask = msg.type_mask
    pos = np.array([msg.x, msg.y, msg.z], dtype=float)
    vel = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
    use_pos = np.array([not mask & (1 << a) for a in range(3)])
    use_vel = np.array([not mask & (8 << a) for a in range(3)])
    if not (use_pos.any() or use_vel.any()) or not _finite([*pos[use_pos], *vel[use_vel]]):
        return None
    pos[~use_pos], vel[~use_vel] = np.nan, np.nan
    yaw = math.nan if mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE else float(msg.yaw)
    yaw_rate = 0.0 if mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE else msg.yaw_rate
    if (not math.isnan(yaw) and not math.isfinite(yaw)) or not math.isfinite(yaw_rate):
        return None
    return PositionSetpoint(pos, vel, yaw, float(yaw_rate)), msg.time_boot_ms * 1000


def actuator_control_target(msg: Any) -> tuple[ActuatorSetpoint, int] | None:
    """SET_ACTUATOR_CONTROL_TARGET group 0: controls[0:4] = roll, pitch, yaw, throttle."""
    if msg.group_mlx != 0:
        return None
    controls = np.asarray(msg.controls[:4], dtype=float)
    if not _finite(controls):
        return None
    return ActuatorSetpoint(controls), int(msg.time_usec)


def decode(msg: Any, params: ParamTable) -> tuple[Setpoint, int] | None:
    """Any supported setpoint message -> (setpoint, named sample time in µs), else None."""
    kind = msg.get_type()
    if kind == "SET_ATTITUDE_TARGET":
        return attitude_target(msg, params)
    if kind == "SET_POSITION_TARGET_LOCAL_NED":
        return position_target_local_ned(msg)
    if kind == "SET_ACTUATOR_CONTROL_TARGET":
        return actuator_control_target(msg)
    return None
