"""What an external controller (or the vehicle's own modes) asks the onboard loops to track.

All in PX4's frames (NED world, FRD body). The position setpoint lives
with the position loop (``onboard.PositionSetpoint``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .onboard import PositionSetpoint


@dataclass(frozen=True)
class AttitudeSetpoint:
    """SET_ATTITUDE_TARGET after type_mask: ``q`` [w,x,y,z] FRD->NED or None (rates only);
    ``rates`` (3,) FRD rad/s, feedforward with ``q`` and NaN where ignored; ``thrust``
    normalised 0..1 or None (keep the last); ``climb_rate`` m/s up (ArduPilot's
    default thrust meaning) or None."""

    q: np.ndarray | None
    rates: np.ndarray
    thrust: float | None
    climb_rate: float | None = None


@dataclass(frozen=True)
class ActuatorSetpoint:
    """SET_ACTUATOR_CONTROL_TARGET group 0: roll, pitch, yaw torque in [-1, 1], throttle 0..1."""

    controls: np.ndarray


Setpoint = PositionSetpoint | AttitudeSetpoint | ActuatorSetpoint
