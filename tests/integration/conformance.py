"""Conformance scenarios: the same scripted pymavlink client against sitl-mock and against the
real firmware (PX4 1.15.4 SIH, ArduCopter 4.5.7 SITL), each step returning a short outcome.

A *sequence* is what one boot of a vehicle goes through, in order, on one connection; each
step is bounded in time (a few seconds; the flights ~40 s at most) and in messages, and
records one row ``{row: outcome}``. A fresh vehicle (mock or firmware) runs each sequence:

* ``px4_ground``: version, parameter types, SET_MESSAGE_INTERVAL(HEARTBEAT), POSCTL without
  RC, arming in the boot mode, OFFBOARD disarmed without setpoints, arming in OFFBOARD
  without setpoints, a PARAM_SET of the wrong type, a NaN ARM, then a second UDP peer.
* ``px4_flight``: armed OFFBOARD without setpoints, after 0.3 s of a 20 Hz stream, a
  climb, a disarm in the air, NAV_LAND, the mode after the land detector disarms.
* ``copter``: boot mode, version, parameter types, SET_MESSAGE_INTERVAL(HEARTBEAT), arming
  in the boot mode, GUIDED disarmed, LOITER without RC, a PARAM_SET of the wrong type, then
  a GUIDED takeoff, LAND, a disarm before land-complete, the mode after the auto-disarm.
* ``bad_input`` (mock only, both flavours: real PX4 stores -inf and then exits): PARAM_SET
  of inf / NaN, COMMAND_LONG and COMMAND_INT ARM with NaN.

``REAL`` holds the outcomes the firmware gave (the ``autopilot`` tests re-measure them and
fail when the firmware disagrees); ``DIFFERENCES`` the rows where the mock deliberately
differs. ``python tests/integration/conformance.py`` runs every sequence against fresh mocks
and prints docs/mavlink.md's behaviour table (``--check`` exits 1 on a mismatch;
``--expected`` prints it from the record alone, the outcomes the tests require).
"""

from __future__ import annotations

import math
import os
import socket
import struct
import sys
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

RESULT = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
          5: "IN_PROGRESS", 6: "CANCELLED"}  # fmt: skip
PX4_MODE = {(1, 0): "MANUAL", (2, 0): "ALTCTL", (3, 0): "POSCTL", (4, 2): "AUTO.TAKEOFF",
            (4, 3): "AUTO.LOITER", (4, 4): "AUTO.MISSION", (4, 5): "AUTO.RTL",
            (4, 6): "AUTO.LAND", (5, 0): "ACRO", (6, 0): "OFFBOARD",
            (7, 0): "STABILIZED"}  # fmt: skip
COPTER_MODE = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER",
               6: "RTL", 9: "LAND", 16: "POSHOLD", 17: "BRAKE"}  # fmt: skip
PARAM_TYPE = {1: "UINT8", 2: "INT8", 3: "UINT16", 4: "INT16", 5: "UINT32", 6: "INT32",
              9: "REAL32"}  # fmt: skip
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
#: PX4 main/sub of the modes the scenarios ask for.
POSCTL, OFFBOARD, HOLD = (3, 0), (6, 0), (4, 3)
GUIDED, LOITER = 4, 5


def result_name(result: int | None) -> str:
    return "no ACK" if result is None else RESULT.get(result, str(result))


class Client:
    """A pymavlink client (system 255, component 190) of one vehicle; bounded waits only."""

    def __init__(self, url: str, kind: str) -> None:
        self.kind = kind  # "px4" or "copter"
        self.conn = mavutil.mavlink_connection(
            url, source_system=255, source_component=190, autoreconnect=False
        )
        self.mav = self.conn.mav
        self.target = 1

    def close(self) -> None:
        self.conn.close()

    def recv(self, kind: str | list[str], timeout: float, cond: Callable | None = None) -> Any:
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=min(left, 0.2))
            if msg is None or (msg.get_srcComponent() != 1 and kind != "PARAM_VALUE"):
                continue
            if cond is None or cond(msg):
                return msg
        return None

    def drain(self) -> None:
        for _ in range(10000):
            if self.conn.recv_match(blocking=False) is None:
                return

    def heartbeat(self, timeout: float = 10.0) -> Any:
        msg = self.recv("HEARTBEAT", timeout, lambda m: m.get_srcComponent() == 1)
        if msg is not None:
            self.target = msg.get_srcSystem()
        return msg

    def hello(self) -> None:
        """Talk first (PX4's UDP link answers the first peer that talks): a HEARTBEAT."""
        self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def command(self, cmd: int, *params: float, timeout: float = 3.0) -> int | None:
        self.drain()
        p = [*params, *[0.0] * (7 - len(params))]
        self.mav.command_long_send(self.target, 1, cmd, 0, *p)
        ack = self.recv("COMMAND_ACK", timeout, lambda m: m.command == cmd)
        return None if ack is None else ack.result

    def command_int(self, cmd: int, *params: float, timeout: float = 3.0) -> int | None:
        self.drain()
        p = [*params, *[0.0] * (4 - len(params))]
        self.mav.command_int_send(self.target, 1, 0, cmd, 0, 0, *p, 0, 0, 0.0)
        ack = self.recv("COMMAND_ACK", timeout, lambda m: m.command == cmd)
        return None if ack is None else ack.result

    def set_mode(self, mode: tuple[int, int] | int) -> int | None:
        if self.kind == "px4":
            main, sub = mode  # type: ignore[misc]
            return self.command(mavlink.MAV_CMD_DO_SET_MODE, 1.0, float(main), float(sub))
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, 1.0, float(mode))

    def arm(self, value: float = 1.0) -> int | None:
        return self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, value)

    def state(self, timeout: float = 3.0) -> tuple[bool, str] | None:
        """(armed, mode name) from a fresh HEARTBEAT."""
        self.drain()
        hb = self.heartbeat(timeout)
        return None if hb is None else (bool(hb.base_mode & ARMED), self.mode_name(hb))

    def mode_name(self, hb: Any) -> str:
        if self.kind == "px4":
            key = ((hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF)
            return PX4_MODE.get(key, str(key))
        return COPTER_MODE.get(hb.custom_mode, str(hb.custom_mode))

    def mode_now(self) -> str:
        s = self.state()
        return "no HEARTBEAT" if s is None else s[1]

    def param(self, name: str, timeout: float = 3.0) -> Any:
        self.drain()
        self.mav.param_request_read_send(self.target, 1, name.encode(), -1)
        return self.recv("PARAM_VALUE", timeout, lambda m: m.param_id == name)

    def stream_position(self, seconds: float, z: float, rate: float = 20.0) -> None:
        """SET_POSITION_TARGET_LOCAL_NED (x = y = 0, NED z) at ``rate`` Hz for ``seconds``."""
        mask = 0b0000_1101_1111_1000  # position only (velocity, acceleration, yaw rate ignored)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.mav.set_position_target_local_ned_send(
                0, self.target, 1, mavlink.MAV_FRAME_LOCAL_NED, mask,
                0, 0, z, 0, 0, 0, 0, 0, 0, 0, 0,
            )  # fmt: skip
            self.conn.recv_match(blocking=True, timeout=1.0 / rate)

    def wait_disarmed(self, timeout: float, stream_z: float | None = None) -> tuple[bool, str]:
        """Heartbeats until disarmed (streaming setpoints meanwhile if asked): (disarmed, mode)."""
        deadline = time.monotonic() + timeout
        mode = "no HEARTBEAT"
        while time.monotonic() < deadline:
            if stream_z is not None:
                self.stream_position(0.5, stream_z)
            hb = self.heartbeat(1.5)
            if hb is None:
                continue
            mode = self.mode_name(hb)
            if not hb.base_mode & ARMED:
                return True, mode
        return False, mode

    def altitude(self, timeout: float = 2.0) -> float | None:
        """Height above the start (m, up) from LOCAL_POSITION_NED."""
        msg = self.recv("LOCAL_POSITION_NED", timeout)
        return None if msg is None else -msg.z


# ---------------------------------------------------------------------------- scenarios


def version(c: Client) -> str:
    """AUTOPILOT_VERSION (REQUEST_MESSAGE 148): flight_sw_version as major.minor.patch."""
    c.drain()
    c.mav.command_long_send(c.target, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)  # fmt: skip
    msg = c.recv("AUTOPILOT_VERSION", 5.0)
    if msg is None:
        return "no AUTOPILOT_VERSION"
    v = msg.flight_sw_version
    return f"{v >> 24 & 0xFF}.{v >> 16 & 0xFF}.{v >> 8 & 0xFF}"


def param_types(c: Client, names: tuple[str, ...]) -> str:
    """PARAM_REQUEST_READ of each name: its PARAM_VALUE param_type."""
    out = []
    for name in names:
        msg = c.param(name)
        out.append(f"{name} {'none' if msg is None else PARAM_TYPE.get(msg.param_type, '?')}")
    return ", ".join(out)


def heartbeat_interval(c: Client) -> str:
    """SET_MESSAGE_INTERVAL(HEARTBEAT, 0.5 s)."""
    return result_name(c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                 mavlink.MAVLINK_MSG_ID_HEARTBEAT, 5e5))  # fmt: skip


def mode_change(c: Client, mode: tuple[int, int] | int) -> str:
    """DO_SET_MODE's ACK, then the mode the next HEARTBEAT reports."""
    result = result_name(c.set_mode(mode))
    time.sleep(0.3)
    return f"{result}, then {c.mode_now()}"


def arm_disarm(c: Client) -> str:
    """ARM in the current mode; if armed, DISARM at once."""
    result = c.arm()
    if result != 0:
        return f"arm {result_name(result)}"
    return f"arm ACCEPTED, disarm {result_name(c.arm(0.0))}"


def param_set_wrong_type(c: Client, name: str) -> str:
    """PARAM_SET of a float parameter with param_type INT32 (bytes of int 1): the echo and
    the value read back."""
    before = c.param(name)
    if before is None:
        return "no PARAM_VALUE"
    raw = struct.unpack("<f", struct.pack("<i", 1))[0]
    c.drain()
    c.mav.param_set_send(c.target, 1, name.encode(), raw, mavlink.MAV_PARAM_TYPE_INT32)
    echo = c.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == name)
    after = c.param(name)
    kept = after is not None and after.param_value == before.param_value
    return f"echo {'none' if echo is None else PARAM_TYPE.get(echo.param_type)}, " + (
        "value kept" if kept else "value changed"
    )


def nan_arm(c: Client, use_int: bool = False) -> str:
    """COMPONENT_ARM_DISARM with param1 NaN (COMMAND_LONG or COMMAND_INT): ACK, armed after."""
    send = c.command_int if use_int else c.command
    result = result_name(send(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, math.nan))
    s = c.state()
    armed = s is not None and s[0]
    if armed:
        c.arm(0.0)
    return f"{result}, {'armed' if armed else 'disarmed'}"


def param_set_nonfinite(c: Client, name: str, value: float) -> str:
    """PARAM_SET of a non-finite value (right type): the echo, the value read back."""
    before = c.param(name)
    if before is None:
        return "no PARAM_VALUE"
    c.drain()
    c.mav.param_set_send(c.target, 1, name.encode(), value, before.param_type)
    echo = c.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == name)
    after = c.param(name)
    kept = after is not None and after.param_value == before.param_value
    echoed = "none" if echo is None else ("stored" if echo.param_value == before.param_value
                                          else f"{echo.param_value:g}")  # fmt: skip
    return f"echo {echoed}, {'value kept' if kept else 'value changed'}"


def second_peer(c: Client, vehicle: tuple[str, int]) -> str:
    """A second client socket talks to the vehicle's UDP port the first already talks to:
    is the second answered, is the first still answered?"""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    other = mavlink.MAVLink(None, srcSystem=254, srcComponent=190)
    other.robust_parsing = True
    sender = mavlink.MAVLink(None, srcSystem=254, srcComponent=190)
    heard = False
    try:
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            frame = sender.heartbeat_encode(mavlink.MAV_TYPE_GCS, 8, 0, 0, 0).pack(sender)
            sock.sendto(frame, vehicle)
            try:
                data = sock.recv(65535)
            except OSError:
                continue
            if any(m.get_type() == "HEARTBEAT" for m in other.parse_buffer(data) or []):
                heard = True
                break
        first = c.heartbeat(3.0) is not None
    finally:
        sock.close()
    return f"second {'answered' if heard else 'not answered'}, first " + (
        "answered" if first else "not answered"
    )


# ---------------------------------------------------------------------------- sequences


def px4_ground(c: Client, udp_port: int) -> dict[str, str]:
    """One PX4 (or mock px4), disarmed on the ground throughout."""
    rows: dict[str, str] = {}
    c.heartbeat()
    c.hello()
    rows["boot mode"] = c.mode_now()
    rows["AUTOPILOT_VERSION"] = version(c)
    rows["PARAM_REQUEST_READ types"] = param_types(c, ("COM_OBL_RC_ACT", "MPC_THR_HOVER"))
    rows["SET_MESSAGE_INTERVAL(HEARTBEAT)"] = heartbeat_interval(c)
    rows["POSCTL without RC, disarmed"] = mode_change(c, POSCTL)
    rows["arm in POSCTL without RC"] = arm_disarm(c)
    c.set_mode(HOLD)
    rows["arm in the boot mode"] = arm_disarm(c)
    rows["OFFBOARD disarmed, no setpoints"] = mode_change(c, OFFBOARD)
    rows["arm in OFFBOARD, no setpoints"] = arm_disarm(c)
    c.set_mode(HOLD)
    rows["PARAM_SET wrong type"] = param_set_wrong_type(c, "MPC_THR_HOVER")
    rows["ARM with NaN param1"] = nan_arm(c)
    rows["second UDP peer"] = second_peer(c, ("127.0.0.1", udp_port))
    return rows


def px4_flight(c: Client) -> dict[str, str]:
    """One PX4 (or mock px4): armed OFFBOARD entry, a climb, LAND, the mode after."""
    rows: dict[str, str] = {}
    c.heartbeat()
    c.hello()
    if c.arm() != 0:
        return {"arm for the flight": "refused"}
    rows["OFFBOARD armed, no setpoints"] = result_name(c.set_mode(OFFBOARD))
    c.stream_position(0.3, -0.1)
    rows["OFFBOARD armed, 0.3 s of 20 Hz setpoints"] = result_name(c.set_mode(OFFBOARD))
    if rows["OFFBOARD armed, 0.3 s of 20 Hz setpoints"] != "ACCEPTED":
        c.stream_position(1.2, -0.1)
        c.set_mode(OFFBOARD)
    c.stream_position(6.0, -2.0)
    rows["disarm in the air"] = result_name(c.arm(0.0))
    rows["NAV_LAND"] = result_name(c.command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan,
                                             math.nan, math.nan, math.nan))  # fmt: skip
    disarmed, mode = c.wait_disarmed(40.0, stream_z=-2.0)
    rows["mode after land + auto-disarm"] = mode if disarmed else f"still armed ({mode})"
    return rows


def copter(c: Client) -> dict[str, str]:
    """One ArduCopter (or mock ardupilot)."""
    rows: dict[str, str] = {}
    c.heartbeat()
    c.hello()
    c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1e5)
    rows["boot mode"] = c.mode_now()
    rows["AUTOPILOT_VERSION"] = version(c)
    rows["PARAM_REQUEST_READ types"] = param_types(
        c, ("SYSID_THISMAV", "ATC_ANGLE_BOOST", "GUID_OPTIONS", "GUID_TIMEOUT")
    )
    rows["SET_MESSAGE_INTERVAL(HEARTBEAT)"] = heartbeat_interval(c)
    rows["arm in the boot mode"] = arm_disarm(c)
    rows["LOITER without RC, disarmed"] = mode_change(c, LOITER)
    rows["GUIDED disarmed, no setpoints"] = mode_change(c, GUIDED)
    rows["PARAM_SET wrong type"] = param_set_wrong_type(c, "GUID_TIMEOUT")
    if c.arm() != 0:
        rows["arm in GUIDED"] = "refused"
        return rows
    rows["NAV_TAKEOFF 2 m in GUIDED"] = result_name(
        c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, 2.0)
    )
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline and ((c.altitude() or 0.0) < 1.5):
        pass
    rows["LAND"] = mode_change(c, 9)
    rows["disarm before land-complete"] = result_name(c.arm(0.0))
    disarmed, mode = c.wait_disarmed(40.0)
    rows["mode after land + auto-disarm"] = mode if disarmed else f"still armed ({mode})"
    return rows


def bad_input(c: Client, flavour: str) -> dict[str, str]:
    """Item 3's bad input (mock only: a real PX4 stores -inf and exits at its next save)."""
    name = "MPC_THR_HOVER" if flavour == "px4" else "GUID_TIMEOUT"
    c.heartbeat()
    c.hello()
    return {
        "PARAM_SET -inf": param_set_nonfinite(c, name, -math.inf),
        "PARAM_SET NaN": param_set_nonfinite(c, name, math.nan),
        "COMMAND_LONG ARM NaN": nan_arm(c),
        "COMMAND_INT ARM NaN": nan_arm(c, use_int=True),
        "COMMAND_LONG DO_SET_MODE NaN": result_name(
            c.command(mavlink.MAV_CMD_DO_SET_MODE, math.nan, math.nan, math.nan)
        ),
    }


# ---------------------------------------------------------------------------- the record

#: What the firmware answered (PX4 1.15.4 SIH, ArduCopter 4.5.7 SITL; measured by the
#: ``autopilot`` half of test_conformance.py, which fails when they answer otherwise).
REAL: dict[str, dict[str, str]] = {
    "px4_ground": {
        "boot mode": "AUTO.LOITER",
        "AUTOPILOT_VERSION": "1.15.4",
        "PARAM_REQUEST_READ types": "COM_OBL_RC_ACT INT32, MPC_THR_HOVER REAL32",
        "SET_MESSAGE_INTERVAL(HEARTBEAT)": "FAILED",
        "POSCTL without RC, disarmed": "ACCEPTED, then POSCTL",
        "arm in POSCTL without RC": "arm TEMPORARILY_REJECTED",
        "arm in the boot mode": "arm ACCEPTED, disarm ACCEPTED",
        "OFFBOARD disarmed, no setpoints": "ACCEPTED, then OFFBOARD",
        "arm in OFFBOARD, no setpoints": "arm TEMPORARILY_REJECTED",
        "PARAM_SET wrong type": "echo none, value kept",
        "ARM with NaN param1": "ACCEPTED, disarmed",
        "second UDP peer": "second not answered, first answered",
    },
    "px4_flight": {
        "OFFBOARD armed, no setpoints": "TEMPORARILY_REJECTED",
        "OFFBOARD armed, 0.3 s of 20 Hz setpoints": "ACCEPTED",
        "disarm in the air": "TEMPORARILY_REJECTED",
        "NAV_LAND": "ACCEPTED",
        "mode after land + auto-disarm": "OFFBOARD",
    },
    "copter": {
        "boot mode": "STABILIZE",
        "AUTOPILOT_VERSION": "4.5.7",
        "PARAM_REQUEST_READ types": (
            "SYSID_THISMAV INT16, ATC_ANGLE_BOOST INT8, GUID_OPTIONS INT32, GUID_TIMEOUT REAL32"
        ),
        "SET_MESSAGE_INTERVAL(HEARTBEAT)": "ACCEPTED",
        "arm in the boot mode": "arm ACCEPTED, disarm ACCEPTED",
        "LOITER without RC, disarmed": "ACCEPTED, then LOITER",
        "GUIDED disarmed, no setpoints": "ACCEPTED, then GUIDED",
        "PARAM_SET wrong type": "echo REAL32, value changed",
        "NAV_TAKEOFF 2 m in GUIDED": "ACCEPTED",
        "LAND": "ACCEPTED, then LAND",
        "disarm before land-complete": "FAILED",
        "mode after land + auto-disarm": "LAND",
    },
}

#: Rows where the mock deliberately differs (sequence, row) -> (the mock's outcome, why).
DIFFERENCES: dict[tuple[str, str], tuple[str, str]] = {
    ("px4_ground", "PARAM_SET wrong type"): (
        "echo REAL32, value kept",
        "item 3: a refused PARAM_SET re-announces the stored value (PX4 sends nothing back)",
    ),
    ("px4_ground", "ARM with NaN param1"): (
        "DENIED, disarmed",
        "item 3: a NaN in a used parameter is DENIED (PX4 rounds NaN with lroundf and takes "
        "it as a disarm)",
    ),
    ("copter", "PARAM_SET wrong type"): (
        "echo REAL32, value kept",
        "item 3: a type that does not fit is refused (ArduCopter ignores param_type and "
        "stores the float, here 1.4e-45)",
    ),
}

#: Rows not sent to real firmware (bad input), what both mock flavours must answer.
MOCK_ONLY: dict[str, str] = {
    "PARAM_SET -inf": "echo stored, value kept",
    "PARAM_SET NaN": "echo stored, value kept",
    "COMMAND_LONG ARM NaN": "DENIED, disarmed",
    "COMMAND_INT ARM NaN": "DENIED, disarmed",
    "COMMAND_LONG DO_SET_MODE NaN": "DENIED",
}

#: Real firmware outcomes of the bad-input rows, where known (not re-run: it kills PX4).
MOCK_ONLY_REAL = {
    "PARAM_SET -inf": "PX4 stores -inf, then exits when it saves its parameters",
}


def run_mock(sequence: str, mock_factory: Callable[..., Any] | None = None) -> dict[str, str]:
    """Run ``sequence`` (or ``bad_input_px4`` / ``bad_input_ardupilot``) on a fresh mock."""
    from sitl_mock.process import MockProcess

    flavour = "ardupilot" if sequence in ("copter", "bad_input_ardupilot") else "px4"
    start = mock_factory or MockProcess
    mock = start("--autopilot", flavour)
    c = Client(mock.url, "px4" if flavour == "px4" else "copter")
    try:
        if sequence == "px4_ground":
            return px4_ground(c, mock.api_local)
        if sequence == "px4_flight":
            return px4_flight(c)
        if sequence == "copter":
            return copter(c)
        return bad_input(c, flavour)
    finally:
        c.close()
        if mock_factory is None:
            mock.stop()


def expected_mock(sequence: str, row: str) -> str:
    """The mock's outcome a row must give: the firmware's, or the documented difference."""
    if (sequence, row) in DIFFERENCES:
        return DIFFERENCES[sequence, row][0]
    return REAL[sequence][row]


def table(mock: dict[str, dict[str, str]]) -> str:
    """docs/mavlink.md's behaviour table from REAL, DIFFERENCES and the mock's outcomes."""
    lines = ["| row | PX4 1.15.4 | mock (px4) | ArduCopter 4.5.7 | mock (ardupilot) |",
             "|---|---|---|---|---|"]  # fmt: skip

    def cell(seq: str, row: str) -> tuple[str, str]:
        if row not in REAL.get(seq, {}) and row not in mock.get(seq, {}):
            return "-", "-"
        real = REAL.get(seq, {}).get(row, "?")
        got = mock.get(seq, {}).get(row, "?")
        mark = "" if got == real else (" (deliberate)" if (seq, row) in DIFFERENCES else " **≠**")
        return real, got + mark

    rows = list(dict.fromkeys([*REAL["px4_ground"], *REAL["px4_flight"], *REAL["copter"]]))
    for row in rows:
        p, pm = cell("px4_ground", row)
        if p == "-":
            p, pm = cell("px4_flight", row)
        a, am = cell("copter", row)
        lines.append(f"| {row} | {p} | {pm} | {a} | {am} |")
    for row in MOCK_ONLY:
        pm = mock.get("bad_input_px4", {}).get(row, "?")
        am = mock.get("bad_input_ardupilot", {}).get(row, "?")
        real = MOCK_ONLY_REAL.get(row, "not sent")
        lines.append(f"| {row} (not sent to firmware) | {real} | {pm} | not sent | {am} |")
    return "\n".join(lines)


SEQUENCES = ("px4_ground", "px4_flight", "copter", "bad_input_px4", "bad_input_ardupilot")


def expected_outcomes() -> dict[str, dict[str, str]]:
    """The outcomes the mock half of test_conformance.py requires of the mock."""
    out = {seq: {row: expected_mock(seq, row) for row in REAL[seq]} for seq in REAL}
    out["bad_input_px4"] = out["bad_input_ardupilot"] = dict(MOCK_ONLY)
    return out


def main(argv: list[str]) -> int:
    if "--expected" in argv:  # no mock run: what the tests require of it
        print(table(expected_outcomes()))
        return 0
    mock = {seq: run_mock(seq) for seq in SEQUENCES}
    print(table(mock))
    bad = [
        (seq, row, got)
        for seq in ("px4_ground", "px4_flight", "copter")
        for row, got in mock[seq].items()
        if row in REAL[seq] and got != expected_mock(seq, row)
    ] + [
        (seq, row, got)
        for seq in ("bad_input_px4", "bad_input_ardupilot")
        for row, got in mock[seq].items()
        if got != MOCK_ONLY[row]
    ]
    for item in bad:
        print("mismatch:", *item, file=sys.stderr)
    return 1 if bad and "--check" in argv else 0


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    raise SystemExit(main(sys.argv[1:]))
