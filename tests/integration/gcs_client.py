"""A small pymavlink ground-station client for the integration tests (bounded waits only)."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import math
import time
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

PX4_OFFBOARD = 6 << 16


class Gcs:
    """Listens where the mock pushes (``udpin``) and talks back to it."""

    def __init__(self, port: int, source_system: int = 255) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=source_system, source_component=190
        )
        self.mav = self.conn.mav

    def close(self) -> None:
        self.conn.close()

    def recv(self, kind: str | list[str], timeout: float = 5.0, cond: Any = None) -> Any:
        """Next message of ``kind`` satisfying ``cond`` within ``timeout`` s, else None."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=min(left, 0.5))
            if msg is not None and (cond is None or cond(msg)):
                return msg
        return None

    def latest(self, kind: str, timeout: float = 2.0) -> Any:
        """Newest message of ``kind``: drain what is buffered, then wait for a fresh one."""
        self.drain()
        return self.recv(kind, timeout)

    def heartbeat(self, timeout: float = 10.0) -> Any:
        msg = self.recv("HEARTBEAT", timeout)
        if msg is not None:
            self.conn.target_system, self.conn.target_component = msg.get_srcSystem(), 1
        return msg

    def drain(self) -> None:
        """Parse and drop what is buffered (a client that listened for seconds has a backlog
        of telemetry to plough through before an answer; on a loaded machine, seconds)."""
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def command(self, cmd: int, *params: float, timeout: float = 3.0) -> int | None:
        """COMMAND_LONG and its ACK's result (None without an ACK)."""
        self.drain()
        p = [*params, *[0.0] * (7 - len(params))]
        self.mav.command_long_send(self.conn.target_system, 1, cmd, 0, *p)
        ack = self.recv("COMMAND_ACK", timeout, lambda m: m.command == cmd)
        return None if ack is None else ack.result

    def arm(self, arm: bool = True) -> int | None:
        return self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)

    def set_px4_mode(self, custom_mode: int) -> int | None:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, 1.0, float(main), float(sub))

    def attitude_target(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        """SET_ATTITUDE_TARGET with a quaternion (rates ignored)."""
        q = euler_quat(roll, pitch, yaw)
        mask = 0b111  # body rates ignored
        self.mav.set_attitude_target_send(0, self.conn.target_system, 1, mask, q, 0, 0, 0, thrust)

    def params(self, timeout: float = 10.0) -> dict[str, Any]:
        """PARAM_REQUEST_LIST -> {name: PARAM_VALUE}."""
        self.mav.param_request_list_send(self.conn.target_system, 1)
        out: dict[str, Any] = {}
        first = self.recv("PARAM_VALUE", timeout)
        if first is None:
            return out
        out[first.param_id] = first
        while len(out) < first.param_count:
            msg = self.recv("PARAM_VALUE", 2.0)
            if msg is None:
                break
            out[msg.param_id] = msg
        return out


def euler_quat(roll: float, pitch: float, yaw: float) -> list[float]:
    """[w, x, y, z] of Z-Y-X Euler angles (an independent copy of the textbook formula)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def stream_attitude(gcs: Gcs, seconds: float, roll: float, pitch: float, thrust: float) -> None:
    """Send attitude setpoints at 50 Hz for ``seconds`` (wall clock)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        gcs.attitude_target(roll, pitch, 0.0, thrust)
        gcs.conn.recv_match(blocking=True, timeout=0.02)
