"""MAVLink I/O through pymavlink: connection strings, heartbeats and autopilot detection,
telemetry -> the controller's state, setpoint encoding, modes and the offboard handshake.

Importing this package sets ``MAVLINK20=1`` (unless already set) before pymavlink is
imported, so frames are MAVLink 2.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from .connection import Link, LinkError, parse_url
from .setpoints import Normalisation, ThrustModel
from .telemetry import Sample, TelemetryDecoder

__all__ = [
    "Link",
    "LinkError",
    "Normalisation",
    "Sample",
    "TelemetryDecoder",
    "ThrustModel",
    "parse_url",
]
