"""ArduCopter specifics: one sample per scheduler loop, its loop's time grid, and the GCS
failsafe parameters."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from adrc_companion.link import ardupilot as ap
from adrc_companion.link.telemetry import LoopClock, TelemetryDecoder

MAV = mavlink.MAVLink(None, 1, 1)


def attitude(ms: int, roll: float = 0.0):
    return MAV.attitude_encode(ms, roll, 0.0, 0.0, 0.0, 0.0, 0.0)


def position(ms: int, x: float):
    return MAV.local_position_ned_encode(ms, x, 0.0, -1.0, 0.0, 0.0, 0.0)


def test_an_attitude_waits_for_the_position_of_its_own_loop():
    dec = TelemetryDecoder()
    dec.feed(position(10, 0.0), 0.0)
    first = dec.feed(attitude(12), 0.0)  # positions have not yet been seen to follow
    assert first is not None and first.state[0] == 0.0 and first.position_age_s == 0.002
    assert dec.feed(position(12, 1.0), 0.0) is None  # ... now they have
    for ms, x in ((15, 2.0), (17, 3.0)):
        assert dec.feed(attitude(ms), 0.0) is None
        s = dec.feed(position(ms, x), 0.0)
        assert s is not None and s.t_us == ms * 1000 and s.state[0] == x
        assert abs(s.position_age_s) < 1e-12


def test_positions_first_or_slower_still_make_a_sample_per_attitude():
    dec = TelemetryDecoder()
    dec.feed(position(10, 1.0), 0.0)
    assert dec.feed(attitude(10), 0.0).state[0] == 1.0
    for ms in (20, 30):  # no position with these stamps: never held back
        assert dec.feed(attitude(ms), 0.0) is not None


def test_loop_clock_puts_millisecond_stamps_back_on_a_400_hz_grid():
    clock = LoopClock(2500.0)
    true_us = 1_000_000 + 2500 * np.array([0, 1, 2, 3, 5, 6, 8, 9, 10])  # loops 4 and 7 skipped
    got = [clock.time_us(int(t // 1000)) for t in true_us + 400]  # a sub-ms phase
    assert np.all(np.diff(got) == np.diff(true_us))
    raw = np.diff(true_us // 1000 * 1000)
    assert set(raw.tolist()) > {2000, 3000}  # what the stamps alone would have given


def test_loop_clock_stays_within_a_millisecond_of_the_stamps():
    clock = LoopClock(2500.0)
    for k in range(4000):  # the autopilot's loop 0.1 % slower than its nominal period
        ms = int(k * 2502.5 // 1000)
        t = clock.time_us(ms)
        assert ms * 1000 <= t < ms * 1000 + 1000
    assert LoopClock(None).time_us(1234) == 1_234_000


def test_gcs_failsafe_parameters_and_checks():
    assert ap.failsafe_wanted("land", 3.0, 1) == {
        "SYSID_MYGCS": 1.0, "FS_GCS_ENABLE": 5.0, "FS_GCS_TIMEOUT": 3.0,
    }  # fmt: skip
    with pytest.raises(ValueError, match=r"2\.\.120"):
        ap.failsafe_wanted("land", 1.0, 1)
    with pytest.raises(ValueError, match="use one of"):
        ap.failsafe_wanted("hover", 3.0, 1)
    assert "off" in ap.failsafe_state({"FS_GCS_ENABLE": 0, "SYSID_MYGCS": 255}, 1)
    assert "255" in ap.failsafe_state({"FS_GCS_ENABLE": 5, "SYSID_MYGCS": 255}, 1)
    assert ap.failsafe_state({"FS_GCS_ENABLE": 5, "SYSID_MYGCS": 1}, 1) is None
    assert ap.loop_period_us({"SCHED_LOOP_RATE": 400.0}) == 2500.0
    assert ap.loop_period_us({}) is None
    loop = {"SCHED_LOOP_RATE": 400.0}
    assert [ap.telemetry_rate(loop, hz) for hz in (1000, 500, 250)] == [400, 400, 200]
    assert ap.telemetry_rate({}, 500.0) == 500.0
