"""Telemetry -> the controller's state (12,) in the paper's frames, from timestamped messages.

Sources, best first:

* ``ODOMETRY`` (frame LOCAL_NED, child BODY_FRD as PX4 and the mock send it, or child
  LOCAL_NED): one message is a complete state; its ``time_usec`` is the sample time.
* ``ATTITUDE`` (or ``ATTITUDE_QUATERNION``) with the latest ``LOCAL_POSITION_NED``: a
  sample on every attitude message, timed by its ``time_boot_ms``; the position part is
  as old as the last LOCAL_POSITION_NED (``position_age_s``).

When ODOMETRY has been seen within the last ``odometry_hold_s`` of data time, the other
messages do not make samples (two sources would interleave timestamps).

ArduPilot sends ATTITUDE and LOCAL_POSITION_NED of one scheduler loop with the same
``time_boot_ms``, the attitude first. Once a position has been seen to follow its
attitude, an attitude waits for its position (a sample of one loop, not the attitude with
the previous loop's position, whose age would vary with the loops skipped). Its
``time_boot_ms`` is whole milliseconds of a loop running at, say, 400 Hz: 2, 3 or 5 ms
apart for 2.5 ms loops. With ``loop_period_us`` set (ArduPilot's SCHED_LOOP_RATE) the
sample time is put back on the loop's grid (``LoopClock``), so the controller steps on
the true intervals.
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

    def __init__(self, odometry_hold_s: float = 0.5, loop_period_us: float | None = None) -> None:
        self.samples: deque[Sample] = deque(maxlen=64)
        self.odometry_hold_s = odometry_hold_s
        self._last_odom_t = -math.inf
        self._position: tuple[float, np.ndarray, np.ndarray] | None = None
        self._position_ms = -1
        self._pending: tuple[Any, float] | None = None  # an attitude waiting for its position
        self._emitted_ms = -1
        self._position_follows = False
        self.clock = LoopClock(loop_period_us)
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
            self._position_ms = msg.time_boot_ms
            return self._position_arrived(msg.time_boot_ms)
        if kind in ("ATTITUDE", "ATTITUDE_QUATERNION"):
            return self._attitude_arrived(msg, received)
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

    def _position_arrived(self, ms: int) -> Sample | None:
        pending, self._pending = self._pending, None
        if pending is not None and pending[0].time_boot_ms == ms:
            return self._attitude(*pending)
        if ms == self._emitted_ms:
            self._position_follows = True  # this loop's sample went out with the old position
        return None

    def _attitude_arrived(self, msg: Any, received: float) -> Sample | None:
        self._pending = None  # its position never came: superseded by this newer attitude
        if self._position_follows and self._position_ms != msg.time_boot_ms:
            self._pending = (msg, received)
            return None
        return self._attitude(msg, received)

    def _attitude(self, msg: Any, received: float) -> Sample | None:
        self._emitted_ms = msg.time_boot_ms
        t_us = self.clock.time_us(int(msg.time_boot_ms))
        t = t_us * 1e-6
        if self._position is None or t - self._last_odom_t < self.odometry_hold_s:
            return None
        if msg.get_type() == "ATTITUDE":
            euler = (msg.roll, msg.pitch, msg.yaw)
        else:
            euler = frames.euler_from_quat([msg.q1, msg.q2, msg.q3, msg.q4])
        rates = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float)
        t_pos, pos, vel = self._position
        state = frames.state_from_ned(pos, vel, euler, rates)
        age = msg.time_boot_ms * 1e-3 - t_pos  # on the stamps: both are the autopilot's
        return self._push(Sample(t, t_us, state, received, msg.get_type(), age))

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


class LoopClock:
    """Millisecond stamps of a loop with period ``period_us`` -> times on the loop's grid.

    A stamp ``ms`` means the loop ran within [ms, ms + 1) ms. The time kept is the last
    one plus a whole number of periods, moved into that window when it has left it (so the
    grid follows the autopilot's clock and never strays by more than a millisecond);
    without a period (or on the first stamp) the stamp itself."""

    def __init__(self, period_us: float | None = None) -> None:
        self.period_us = period_us
        self._last_us: float | None = None

    def time_us(self, ms: int) -> int:
        raw = ms * 1000
        if self.period_us is None or self._last_us is None or raw < self._last_us - 1000:
            t = float(raw)
        else:
            steps = max(1, round((raw + 500 - self._last_us) / self.period_us))
            t = min(max(self._last_us + steps * self.period_us, raw), raw + 999)
        self._last_us = t
        return round(t)
