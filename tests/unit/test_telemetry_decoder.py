"""adrc_companion.link.telemetry: ODOMETRY -> samples, and which queued sample is answered."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from adrc_companion import frames
from adrc_companion.link.telemetry import TelemetryDecoder

MAV = mavlink.MAVLink(None, 1, 1)
Q = [math.cos(0.2), 0.0, math.sin(0.2) * 0.6, math.sin(0.2) * 0.8]


def odometry(t_us: int, x: float = 1.0):
    return MAV.odometry_encode(
        t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
        x, 2.0, -3.0, Q, 0.1, -0.2, 0.3, 0.01, 0.02, -0.03,
        [math.nan] * 21, [math.nan] * 21,
    )  # fmt: skip


def test_odometry_is_a_sample_in_the_paper_frames():
    dec = TelemetryDecoder()
    s = dec.feed(odometry(5_000), received=1.5)
    assert s is not None and s.t_us == 5_000 and s.received == 1.5 and s.source == "ODOMETRY"
    want = frames.state_from_odometry((1.0, 2.0, -3.0), Q, (0.1, -0.2, 0.3), (0.01, 0.02, -0.03))
    np.testing.assert_array_equal(s.state, want)
    assert s.state[2] == 3.0  # NED down -3 m is 3 m up


def test_a_non_finite_odometry_is_rejected():
    dec = TelemetryDecoder()
    assert dec.feed(odometry(5_000, x=math.nan), received=0.0) is None
    assert dec.rejected == 1 and dec.next() is None


def queued(*arrivals: float) -> TelemetryDecoder:
    dec = TelemetryDecoder()
    for k, received in enumerate(arrivals):
        dec.feed(odometry(1000 * (k + 1)), received)
    return dec


def test_next_in_time_answers_in_order_what_can_still_make_its_deadline():
    dec = queued(0.0, 0.001, 0.002, 0.0035)
    s = dec.next_in_time(now=0.004, window_s=0.002)  # 4 ms and 3 ms old: too late
    assert s.t_us == 3000
    assert [p.t_us for p in dec.superseded] == [1000, 2000]
    s = dec.next_in_time(now=0.0041, window_s=0.002)
    assert s.t_us == 4000 and dec.superseded == []
    assert dec.next_in_time(now=0.0042, window_s=0.002) is None


def test_next_in_time_takes_the_newest_when_all_are_late():
    dec = queued(0.0, 0.001, 0.002)
    s = dec.next_in_time(now=1.0, window_s=0.002)
    assert s.t_us == 3000
    assert [p.t_us for p in dec.superseded] == [1000, 2000]
