"""Whether the vehicle can be taken yet, and what it lacks, from what it reports.

Before the companion switches a vehicle into OFFBOARD or GUIDED it waits for both:

* the pre-arm checks passing: ``MAV_SYS_STATUS_PREARM_CHECK`` in SYS_STATUS
  ``onboard_control_sensors_health`` (PX4 1.15 sets it there only, not in ``_present``;
  ArduPilot in both);
* a state estimate: a complete telemetry sample, which needs a local position (ArduPilot
  sends LOCAL_POSITION_NED only once its EKF has an origin; PX4's ODOMETRY needs EKF2
  aligned).

PX4 sends its pre-arm failure texts on the ground station link only, so the companion
names what it can see: the sensors enabled but not healthy.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK
_SENSOR = "MAV_SYS_STATUS_SENSOR_"


def sensor_names(bits: int) -> list[str]:
    """The MAV_SYS_STATUS_SENSOR names (without the prefix) of the bits set in ``bits``."""
    names = []
    for value, entry in mavlink.enums["MAV_SYS_STATUS_SENSOR"].items():
        if value & bits and value & (value - 1) == 0 and entry.name.startswith(_SENSOR):
            names.append(entry.name[len(_SENSOR) :])
    return names


def missing(sys_status: Any | None, has_state: bool) -> list[str]:
    """What the vehicle still lacks before it may be taken (empty: ready)."""
    out = []
    if sys_status is None:
        out.append("no SYS_STATUS received yet")
    elif not sys_status.onboard_control_sensors_health & PREARM:
        enabled = sys_status.onboard_control_sensors_enabled
        bad = sensor_names(enabled & ~sys_status.onboard_control_sensors_health & ~PREARM)
        out.append("pre-arm checks failing" + (f" (unhealthy: {', '.join(bad)})" if bad else ""))
    if not has_state:
        out.append("no state estimate yet (no ODOMETRY, or no LOCAL_POSITION_NED: EKF origin)")
    return out
