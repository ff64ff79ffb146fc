"""Telemetry -> the controller's state (12,) in the paper's frames, from timestamped messages.

Sources, best first:

* ``ODOMETRY`` (frame LOCAL_NED, child BODY_FRD as PX4 and the mock send it, or child
  LOCAL_NED): one message is a complete state; its ``time_usec`` is the sample time.
* ``ATTITUDE`` (or ``ATTITUDE_QUATERNION``) with the latest ``LOCAL_POSITION_NED``: a
  sample on every attitude message, timed by its ``time_boot_ms``; the position part is
  as old as the last LOCAL_POSITION_NED (``position_age_s``).

When ODOMETRY has been seen within the last ``odometry_hold_s`` of data time, the other
messages do not make samples (two sources would interleave timestamps).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .. import frames

#: Messages the decoder reads, with the rates (Hz) the companion asks for (None: control rate).
WANTED = {
    "ODOMETRY": None,
    "ATTITUDE": None,
    "LOCAL_POSITION_NED": None,
    "ATTITUDE_QUATERNION": -1.0,
    "HIGHRES_IMU": -1.0,
    "GLOBAL_POSITION_INT": 5.0,
    "EXTENDED_SYS_STATE": 5.0,
    "HEARTBEAT": None,
}


@dataclass(frozen=True)
class Sample:
    """One state: ``t`` data time (s), ``t_us`` (µs, as the message stamped it), ``state``
    (12,) paper frames, ``received`` monotonic receive time (s), ``source`` message name,
    ``position_age_s`` how much older the position part is than ``t``."""

    t: float
    t_us: int
    state: np.ndarray
    received: float
    source: str
    position_age_s: float = 0.0


class TelemetryDecoder:
    """Feed every message to ``feed``; complete samples queue in ``samples`` (bounded)."""

    def __init__(self, odometry_hold_s: float = 0.5) -> None:
        self.samples: deque[Sample] = deque(maxlen=64)
        self.odometry_hold_s = odometry_hold_s
        self._last_odom_t = -math.inf
        self._position: tuple[float, np.ndarray, np.ndarray] | None = None
        self.landed_state: int | None = None
        self.superseded: list[Sample] = []
        self.rejected = 0

    def feed(self, msg: Any, received: float) -> Sample | None:
        kind = msg.get_type()
        if kind == "ODOMETRY":
            return self._odometry(msg, received)
        if kind == "LOCAL_POSITION_NED":
            self._position = (
                msg.time_boot_ms * 1e-3,
                np.array([msg.x, msg.y, msg.z], dtype=float),
                np.array([msg.vx, msg.vy, msg.vz], dtype=float),
            )
            return None
        if kind in ("ATTITUDE", "ATTITUDE_QUATERNION"):
            return self._attitude(msg, received)
        if kind == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
        return None

    def _push(self, sample: Sample) -> Sample | None:
        if not all(map(math.isfinite, sample.state.tolist())):
            self.rejected += 1
            return None
        self.samples.append(sample)
        return sample

    def _odometry(self, msg: Any, received: float) -> Sample | None:
        if msg.frame_id not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_FRD):
            self.rejected += 1
            return None
        # Plain floats (as decoded): the frame conversions take sequences.
        pos = (msg.x, msg.y, msg.z)
        vel = (msg.vx, msg.vy, msg.vz)
        rates = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
        try:
            if msg.child_frame_id in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_FRD):
                state = frames.state_from_ned(pos, vel, frames.euler_from_quat(msg.q), rates)
            else:
                state = frames.state_from_odometry(pos, msg.q, vel, rates)
        except (ValueError, ZeroDivisionError):
            self.rejected += 1
            return None
        t = msg.time_usec * 1e-6
        self._last_odom_t = t
        return self._push(Sample(t, int(msg.time_usec), state, received, "ODOMETRY"))

    def _attitude(self, msg: Any, received: float) -> Sample | None:
        t = msg.time_boot_ms * 1e-3
        if self._position is None or t - self._last_odom_t < self.odometry_hold_s:
            return None
        if msg.get_type() == "ATTITUDE":
            euler = (msg.roll, msg.pitch, msg.yaw)
        else:
            euler = frames.euler_from_quat([msg.q1, msg.q2, msg.q3, msg.q4])
        rates = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float)
        t_pos, pos, vel = self._position
        state = frames.state_from_ned(pos, vel, euler, rates)
        return self._push(
            Sample(t, int(msg.time_boot_ms) * 1000, state, received, msg.get_type(), t - t_pos)
        )

    def next_in_time(self, now: float, window_s: float) -> Sample | None:
        """The oldest queued sample that can still be answered within ``window_s`` of its
        arrival, or the newest one; the older ones it passes over are left in
        ``superseded`` (until the next call)."""
        passed: list[Sample] = []
        while self.samples:
            s = self.samples.popleft()
            if now - s.received <= window_s or not self.samples:
                self.superseded = passed
                return s
            passed.append(s)
        self.superseded = passed
        return None

    def next(self) -> Sample | None:
        """The oldest queued sample (lockstep answers each one)."""
        return self.samples.popleft() if self.samples else None
