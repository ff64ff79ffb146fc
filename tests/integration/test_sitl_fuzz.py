"""Thousands of hostile datagrams: no crash, no state change, and the vehicle still flies."""

from __future__ import annotations

import math
import random
import socket
import time

import pytest
from gcs_client import Gcs
from pymavlink.dialects.v20 import ardupilotmega as mavlink

pytestmark = pytest.mark.network

DATAGRAMS = 3000


def hostile_frames(rng: random.Random) -> list[bytes]:
    """Garbage, truncated and corrupted frames, other targets, non-finite and huge values."""
    me = mavlink.MAVLink(None, 255, 190)
    nan, inf = math.nan, math.inf
    valid = [
        me.command_long_encode(42, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),  # arm, another system
        me.command_long_encode(1, 1, 400, 0, inf, 0, 0, 0, 0, 0, 0),
        me.command_long_encode(1, 1, 176, 0, nan, nan, nan, 0, 0, 0, 0),
        me.command_long_encode(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, inf),
        me.command_long_encode(1, 1, 511, 0, 30, -inf, 0, 0, 0, 0, 0),
        me.command_long_encode(1, 1, 179, 0, 0, 0, 0, 0, nan, 1e30, -1e30),
        me.command_int_encode(1, 1, 6, 179, 0, 0, 0, 0, 0, 0, 2**31 - 1, -(2**31), nan),
        me.param_set_encode(1, 1, b"COM_OF_LOSS_T", nan, mavlink.MAV_PARAM_TYPE_REAL32),
        me.param_set_encode(1, 1, b"COM_OF_LOSS_T", 1e38, mavlink.MAV_PARAM_TYPE_REAL32),
        me.param_set_encode(1, 1, b"MPC_THR_HOVER", -inf, mavlink.MAV_PARAM_TYPE_REAL32),
        me.param_set_encode(1, 1, b"\xff\xfe\x00junk", 1.0, 9),
        me.param_request_read_encode(1, 1, b"", 30000),
        me.set_attitude_target_encode(0, 1, 1, 0, [nan, 0, 0, 0], nan, inf, 0, nan),
        me.set_attitude_target_encode(0, 1, 1, 0, [0, 0, 0, 0], 0, 0, 0, 0.5),
        me.set_attitude_target_encode(0, 1, 1, 0, [1e30, 1e30, 0, 0], 1e30, 0, 0, 1e30),
        me.set_position_target_local_ned_encode(
            0, 1, 1, 1, 0, nan, inf, -inf, 0, 0, 0, 0, 0, 0, nan, 0
        ),
        me.set_actuator_control_target_encode(0, 0, 1, 1, [nan, inf, -inf, 1e30, 0, 0, 0, 0]),
        me.set_mode_encode(1, 1, 0xFFFFFFFF),
        me.file_transfer_protocol_encode(0, 1, 1, [255] * 251),
        me.set_attitude_target_encode(0, 42, 1, 0, [1, 0, 0, 0], 0, 0, 0, 1.0),  # other system
    ]
    frames = [m.pack(me) for m in valid]
    out = []
    for i in range(DATAGRAMS):
        kind = i % 5
        if kind == 0:
            out.append(rng.randbytes(rng.randint(1, 400)))
        elif kind == 1:
            f = rng.choice(frames)
            out.append(f[: rng.randint(1, len(f) - 1)])  # truncated
        elif kind == 2:
            f = bytearray(rng.choice(frames))
            f[rng.randrange(len(f))] ^= 1 << rng.randrange(8)  # bad CRC (or header)
            out.append(bytes(f))
        elif kind == 3:
            # A well-formed MAVLink 2 header with an unknown message id and junk payload.
            head = bytes([0xFD, 9, 0, 0, rng.randrange(256), 255, 190]) + (60000).to_bytes(
                3, "little"
            )
            out.append(head + rng.randbytes(11))
        else:
            out.append(rng.choice(frames))
    return out


def test_fuzz_then_still_arms_flies_and_answers(mock_factory):
    mock = mock_factory()
    gcs = Gcs(mock.api_port)
    rng = random.Random(1234)
    try:
        assert gcs.heartbeat() is not None
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
            for i, frame in enumerate(hostile_frames(rng)):
                attacker.sendto(frame, ("127.0.0.1", mock.gcs_local))
                if i % 50 == 49:
                    time.sleep(0.002)  # let the vehicle drain its socket
        time.sleep(0.3)
        hb = gcs.latest("HEARTBEAT", 3)
        assert hb is not None and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.custom_mode == (4 << 16) | (3 << 24)  # still AUTO.LOITER
        gcs.mav.param_request_read_send(1, 1, b"COM_OF_LOSS_T", -1)
        echo = gcs.recv("PARAM_VALUE", 3, lambda m: m.param_id == "COM_OF_LOSS_T")
        assert echo.param_value == pytest.approx(1.0)
        assert gcs.arm() == mavlink.MAV_RESULT_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == 0
        pos = gcs.recv("LOCAL_POSITION_NED", 8, lambda m: m.z < -1.0)
        assert pos is not None and all(math.isfinite(v) for v in (pos.x, pos.y, pos.z))
    finally:
        gcs.close()
        code, err = mock.stop()
    assert code == 0 and "Traceback" not in err
