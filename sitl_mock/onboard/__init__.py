"""PX4-like onboard control: position -> attitude -> rate loops and the thrust curve.

Everything here works in PX4's frames (NED world, FRD body), is pure (no
clocks, no sockets) and takes ``dt`` as an argument.
"""

from .attitude import AttitudeControl, AttitudeGains, attitude_from_thrust_vector
from .position import PositionControl, PositionGains, PositionSetpoint
from .rate import RateControl, RateGains
from .thrust import ThrustCurve

__all__ = [
    "AttitudeControl",
    "AttitudeGains",
    "PositionControl",
    "PositionGains",
    "PositionSetpoint",
    "RateControl",
    "RateGains",
    "ThrustCurve",
    "attitude_from_thrust_vector",
]
