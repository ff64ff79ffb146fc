"""SIGINT / SIGTERM mid-flight: exit 0 at once, a closing line, complete truth.csv and .tlog."""

from __future__ import annotations

import math
import signal
import struct
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from gcs_client import Gcs
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.logs import TRUTH_COLUMNS

pytestmark = pytest.mark.network

EXIT_WITHIN_S = 5.0
GCS_SYSID = 255


def tlog_records(path: Path) -> list[tuple[int, bytes]]:
    """Split a .tlog into (µs stamp, frame); fails on any trailing partial record."""
    data = path.read_bytes()
    out, i = [], 0
    while i < len(data):
        assert i + 8 + 3 <= len(data), f"truncated record at byte {i}"
        (stamp,) = struct.unpack_from(">Q", data, i)
        magic, length = data[i + 8], data[i + 9]
        if magic == 0xFD:  # MAVLink 2: 10-byte header, CRC, optional 13-byte signature
            size = 10 + length + 2 + (13 if data[i + 10] & 1 else 0)
        else:
            assert magic == 0xFE, f"bad magic {magic:#x} at byte {i + 8}"
            size = 6 + length + 2
        assert i + 8 + size <= len(data), f"truncated frame at byte {i}"
        out.append((stamp, data[i + 8 : i + 8 + size]))
        i += 8 + size
    return out


def read_tlog(path: Path) -> list:
    """Every message pymavlink's own .tlog reader returns, until it returns None."""
    conn = mavutil.mavlink_connection(str(path))
    msgs = []
    try:
        for _ in range(1_000_000):  # bounded
            msg = conn.recv_msg()
            if msg is None:
                break
            msgs.append(msg)
    finally:
        conn.close()
    return msgs


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_mid_flight_exits_cleanly_and_flushes_logs(mock_factory, tmp_path, sig):
    log_dir = tmp_path / "log"
    wall_start = time.time()
    mock = mock_factory(log_dir=log_dir)
    gcs = Gcs(mock.api_port)
    try:
        assert gcs.heartbeat() is not None
        assert gcs.arm() == mavlink.MAV_RESULT_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == 0
        assert gcs.recv("LOCAL_POSITION_NED", 8, lambda m: m.z < -0.3) is not None  # airborne
        last_seen = gcs.latest("ODOMETRY")  # simulated time just before the signal
        assert last_seen is not None
        signalled = time.monotonic()
        wall_signal = time.time()
        mock.proc.send_signal(sig)
        mock.proc.wait(EXIT_WITHIN_S)  # TimeoutExpired fails the test; teardown kills it
        exit_after = time.monotonic() - signalled
    finally:
        gcs.close()
    code, err = mock.stop()
    out = mock.stdout.text()
    assert code == 0, err
    assert exit_after < EXIT_WITHIN_S
    assert "Traceback" not in err and "Traceback" not in out
    # A clear closing line, after the ready line, naming the signal and where the logs are.
    last_line = out.strip().splitlines()[-1]
    assert last_line.startswith("sitl-mock stopped"), out
    assert sig.name in last_line and str(log_dir) in last_line

    # truth.csv: complete and parseable, one row per 1 ms step from 0 to the stop.
    text = (log_dir / "truth.csv").read_text()
    assert text.endswith("\n")  # no partial last row
    lines = text.splitlines()
    assert lines[0].startswith("#") and lines[1] == TRUTH_COLUMNS
    truth = np.loadtxt(lines[2:], delimiter=",", ndmin=2)
    assert truth.shape[1] == len(TRUTH_COLUMNS.split(",")) and np.isfinite(truth).all()
    t = truth[:, 0]
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(np.diff(t), 0.001, atol=1e-9)  # no missing step
    t_seen = last_seen.time_usec * 1e-6
    # Rows reach the last sample the client saw (the row at t holds [t, t + 1 ms)); the vehicle
    # ran at most the wall time between that sample and its exit longer (+ catch-up slack).
    assert t_seen - 0.0011 <= t[-1] <= t_seen + exit_after + 0.3
    assert truth[:, 3].max() > 0.3  # the climb is in the log (paper frame: z up)

    # mavlink.tlog: whole records only, and pymavlink reads every one of them.
    records = tlog_records(log_dir / "mavlink.tlog")
    msgs = read_tlog(log_dir / "mavlink.tlog")
    assert len(msgs) == len(records)
    assert "BAD_DATA" not in {m.get_type() for m in msgs}
    stamps = [s * 1e-6 for s, _ in records]
    assert wall_start - 1 <= stamps[0] and stamps[-1] <= time.time() + 1
    assert wall_signal - stamps[-1] < 1.0  # written up to the stop
    seen = Counter((m.get_type(), m.get_srcSystem()) for m in msgs)
    assert seen["HEARTBEAT", 1] >= 1 and seen["ODOMETRY", 1] >= 1
    # Both directions: the client's commands and the vehicle's answers to them.
    sent = [m for m in msgs if m.get_type() == "COMMAND_LONG" and m.get_srcSystem() == GCS_SYSID]
    assert {m.command for m in sent} >= {
        mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
        mavlink.MAV_CMD_NAV_TAKEOFF,
    }
    acks = [m for m in msgs if m.get_type() == "COMMAND_ACK" and m.get_srcSystem() == 1]
    assert {(m.command, m.result, m.target_system) for m in acks} >= {
        (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_RESULT_ACCEPTED, GCS_SYSID),
        (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_RESULT_ACCEPTED, GCS_SYSID),
    }
