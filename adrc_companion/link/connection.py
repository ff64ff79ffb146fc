"""One MAVLink connection to an autopilot: connection strings, heartbeats, commands, params.

Connection strings are pymavlink's, as MAVProxy users type them:

* ``udpin:0.0.0.0:14540`` (``udp:`` too): bind and answer whoever talks (PX4 SITL's
  offboard link pushes to 14540);
* ``udpout:HOST:PORT``: send there (the companion speaks first);
* ``tcp:HOST:PORT`` (connect), ``tcpin:HOST:PORT`` (listen);
* serial: ``/dev/ttyACM0,921600`` (MAVProxy's DEVICE,BAUD) or ``/dev/ttyUSB0`` (57600).

``Link`` owns the pymavlink connection, reads every message (``poll``), tracks the
autopilot's HEARTBEAT (type, mode, armed), collects COMMAND_ACK, PARAM_VALUE and
STATUSTEXT, and writes both directions to a ``.tlog`` (MAVProxy's format: an 8-byte
big-endian microsecond Unix timestamp before each frame).
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import contextlib
import math
import re
import socket
import struct
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock import wire
from sitl_mock.scheduling import wait_readable

#: socket(7): the kernel stamps each datagram's arrival (CLOCK_REALTIME, a struct timespec in
#: an SCM_TIMESTAMPNS message of the same number). Python's socket module does not name it.
SO_TIMESTAMPNS = 35
_TIMESPEC = struct.Struct("@ll")
_ANC_SIZE = socket.CMSG_SPACE(_TIMESPEC.size)

#: Our identity on the link: a companion computer (MAV_COMP_ID_ONBOARD_COMPUTER).
SOURCE_SYSTEM, SOURCE_COMPONENT = 1, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
URL_KINDS = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
PX4, ARDUPILOT, OTHER = "px4", "ardupilot", "other"

PX4_OFFBOARD_MAIN = 6
PX4_MODE_NAMES = {
    (1, 0): "MANUAL",
    (2, 0): "ALTCTL",
    (3, 0): "POSCTL",
    (4, 1): "AUTO.READY",
    (4, 2): "AUTO.TAKEOFF",
    (4, 3): "AUTO.LOITER",
    (4, 4): "AUTO.MISSION",
    (4, 5): "AUTO.RTL",
    (4, 6): "AUTO.LAND",
    (5, 0): "ACRO",
    (6, 0): "OFFBOARD",
    (7, 0): "STABILIZED",
}
#: ArduCopter mode numbers the companion uses.
COPTER_GUIDED, COPTER_LAND, COPTER_BRAKE = 4, 9, 17
COPTER_MODE_NAMES = {0: "STABILIZE", 2: "ALT_HOLD", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND",
                     17: "BRAKE"}  # fmt: skip


class LinkError(Exception):
    """A user-facing connection problem (bad URL, no heartbeat, port in use)."""


def parse_url(url: str) -> tuple[str, dict[str, Any]]:
    """Validate a connection string; returns (pymavlink device, extra kwargs).

    Raises ``LinkError`` with what is allowed when the string is malformed.
    """
    url = url.strip()
    m = re.fullmatch(r"([a-z]+):([^:]*):(\d+)", url)
    if m:
        kind, host, port = m.group(1), m.group(2), int(m.group(3))
        if kind not in URL_KINDS:
            raise LinkError(f"unknown link kind {kind!r} in {url!r}; use one of {URL_KINDS}")
        if not 0 < port < 65536:
            raise LinkError(f"port {port} out of range 1..65535 in {url!r}")
        if kind in ("udpout", "tcp") and host in ("", "0.0.0.0"):
            raise LinkError(f"{kind}: needs a host to send to, e.g. {kind}:127.0.0.1:{port}")
        return f"{kind}:{host or '0.0.0.0'}:{port}", {}
    if url.startswith("/") or re.fullmatch(r"COM\d+(,\d+)?", url):
        dev, _, baud = url.partition(",")
        if baud and not baud.isdigit():
            raise LinkError(f"serial baud rate {baud!r} is not a number in {url!r}")
        return dev, {"baud": int(baud) if baud else 57600}
    raise LinkError(
        f"cannot read connection string {url!r}; examples: udpin:0.0.0.0:14540, "
        "udpout:127.0.0.1:14580, tcp:127.0.0.1:5760, /dev/ttyACM0,921600"
    )


@dataclass
class Heartbeat:
    """The autopilot's last HEARTBEAT (``at``: monotonic receive time)."""

    autopilot: str
    mav_type: int
    base_mode: int
    custom_mode: int
    system_status: int
    at: float

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def mode_name(autopilot: str, custom_mode: int) -> str:
    """Human name of a HEARTBEAT custom_mode."""
    if autopilot == ARDUPILOT:
        return COPTER_MODE_NAMES.get(custom_mode, f"mode {custom_mode}")
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    return PX4_MODE_NAMES.get((main, sub), PX4_MODE_NAMES.get((main, 0), f"{main}.{sub}"))


def autopilot_kind(code: int) -> str:
    if code == mavlink.MAV_AUTOPILOT_PX4:
        return PX4
    if code == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUPILOT
    return OTHER


class Tlog:
    """MAVProxy-format telemetry log of both directions."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(path, "wb")

    def write(self, frame: bytes) -> None:
        if self._f is not None:
            self._f.write(struct.pack(">Q", int(time.time() * 1e6)) + frame)

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


class Link:
    """The companion's MAVLink connection (see the module docstring)."""

    def __init__(self, url: str, tlog: Path | None = None) -> None:
        device, kwargs = parse_url(url)
        self.url = url
        try:
            self.conn = mavutil.mavlink_connection(
                device,
                source_system=SOURCE_SYSTEM,
                source_component=SOURCE_COMPONENT,
                autoreconnect=True,
                **kwargs,
            )
        except OSError as exc:
            raise LinkError(f"cannot open {url}: {exc.strerror or exc}") from None
        except Exception as exc:
            raise LinkError(f"cannot open {url}: {exc}") from None
        self.mav = self.conn.mav
        self.tlog = Tlog(tlog) if tlog is not None else None
        if self.tlog is not None:
            self.mav.set_send_callback(self._log_sent)
        # UDP (every SITL and most companions): datagrams are read and framed here, exactly as
        # mavutil + pymavlink would (``wire``), without their per-byte and per-field overhead.
        self._udp = isinstance(self.conn, mavutil.mavudp) and wire.fast_enabled(self.mav)
        self._decoder = wire.Decoder(self.mav) if self._udp else None
        self._stamped = self._udp and _stamp_arrivals(self.conn.port)
        self.target_system = 0
        self.target_component = 0
        self.heartbeat: Heartbeat | None = None
        self.acks: dict[int, tuple[int, float]] = {}
        self.params: dict[str, float] = {}
        self.texts: deque[str] = deque(maxlen=200)
        self.on_message: Callable[[Any, float], None] | None = None
        self.on_text: Callable[[str], None] | None = None
        self.last_rx = 0.0
        self.rx_count = 0
        self._next_beat = 0.0
        self.autopilot_version: Any = None

    # ------------------------------------------------------------------ receive

    def _log_sent(self, msg: Any, *args: Any, **kwargs: Any) -> None:
        if self.tlog is not None:
            self.tlog.write(bytes(msg.get_msgbuf()))

    def fileno(self) -> int | None:
        fd = getattr(self.conn, "fd", None)
        if fd is None:
            port = getattr(self.conn, "port", None)
            fd = port.fileno() if port is not None and hasattr(port, "fileno") else None
        return fd

    def poll(self, timeout: float, spin: bool = False) -> int:
        """Read every waiting message, waiting up to ``timeout`` s for the first (``spin``:
        busy, see ``sitl_mock.scheduling.wait_readable``); returns how many were read.
        Never raises for a link error (a silent link reads nothing)."""
        fd = self.fileno()
        n = 0
        if timeout > 0.0 and fd is not None:
            if not wait_readable([fd], timeout, spin):
                return 0
        elif timeout > 0.0:
            time.sleep(min(timeout, 0.001))
        for _ in range(10_000):
            if self._fast_rx():
                got = self._receive_datagram()
                if got < 0:
                    break
                n += got
                continue
            try:
                msg = self.conn.recv_msg()
            except (OSError, ConnectionError):
                break
            if msg is None:
                break
            n += 1
            self._handle(msg)
        return n

    def _fast_rx(self) -> bool:
        conn = self.conn
        return (
            self._udp
            and not conn.first_byte  # mavutil picks the wire version on the first bytes
            and conn.logfile_raw is None
            and self.mav.buf_len() == 0  # nothing half-parsed left in pymavlink's buffer
        )

    def _receive_datagram(self) -> int:
        """One datagram as ``mavudp.recv`` + ``parse_char`` would take it: the number of
        messages handled, -1 when none is waiting (or the socket failed)."""
        conn = self.conn
        try:
            if self._stamped:
                data, anc, _flags, addr = conn.port.recvmsg(mavutil.UDP_MAX_PACKET_LEN, _ANC_SIZE)
            else:
                data, addr = conn.port.recvfrom(mavutil.UDP_MAX_PACKET_LEN)
                anc = ()
        except OSError:
            return -1
        arrival = _arrival(anc, time.monotonic())
        if conn.udp_server:
            conn.clients.add(addr)
            conn.clients_last_alive[addr] = time.time()
        elif conn.broadcast:
            conn.last_address = addr
        msgs = self._decoder.frames(data)
        if msgs is None:  # not plain whole frames: pymavlink's parser, as recv_msg does
            msgs = []
            msg = self.mav.parse_char(data)
            while msg is not None:
                msgs.append(msg)
                msg = self.mav.parse_char(b"")
        else:
            self.mav.total_bytes_received += len(data)
            self.mav.total_packets_received += len(msgs)
        for msg in msgs:
            self._handle(msg, arrival)
        return len(msgs)

    def _handle(self, msg: Any, now: float | None = None) -> None:
        """One message; ``now`` its arrival (monotonic s; the kernel's stamp when known)."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        now = time.monotonic() if now is None else now
        self.last_rx = now
        self.rx_count += 1
        if self.tlog is not None:
            self.tlog.write(bytes(msg.get_msgbuf()))
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
                return
            if self.target_system in (0, src):
                self.target_system, self.target_component = src, comp
                self.heartbeat = Heartbeat(
                    autopilot_kind(msg.autopilot),
                    msg.type,
                    msg.base_mode,
                    msg.custom_mode,
                    msg.system_status,
                    now,
                )
            return
        if self.target_system and src != self.target_system:
            return
        if kind == "COMMAND_ACK":
            self.acks[msg.command] = (msg.result, now)
        elif kind == "PARAM_VALUE":
            self.params[_param_id(msg.param_id)] = self._decode_param(msg)
        elif kind == "STATUSTEXT":
            text = _text(msg.text)
            self.texts.append(text)
            if self.on_text is not None:
                self.on_text(text)
        elif kind == "AUTOPILOT_VERSION":
            self.autopilot_version = msg
        if self.on_message is not None:
            self.on_message(msg, now)

    def _decode_param(self, msg: Any) -> float:
        kind = msg.param_type
        if kind in (mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_REAL64):
            return float(msg.param_value)
        if self.heartbeat is not None and self.heartbeat.autopilot == ARDUPILOT:
            return float(msg.param_value)  # C cast
        return float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])  # bytewise

    def wait(self, cond: Callable[[], bool], timeout: float) -> bool:
        """Poll until ``cond()`` or ``timeout`` s (wall clock)."""
        deadline = time.monotonic() + timeout
        while not cond():
            left = deadline - time.monotonic()
            if left <= 0.0:
                return False
            self.poll(min(left, 0.05))
            self.beat()
        return True

    # ------------------------------------------------------------------ send

    def beat(self, now: float | None = None) -> None:
        """Our own HEARTBEAT, once a second."""
        now = time.monotonic() if now is None else now
        if now >= self._next_beat:
            self._next_beat = now + 1.0
            self.send(
                self.mav.heartbeat_encode(
                    mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4
                )
            )

    def send(self, msg: Any) -> None:
        """Send one message; a link error is swallowed (counted by the silence watchdog)."""
        if self._udp:
            # mav.send's frame and bookkeeping (``wire.pack``); mavudp.write swallows errors.
            frame = wire.pack(self.mav, msg)
            self.conn.write(frame)
            if self.tlog is not None:
                self.tlog.write(frame)
            return
        with contextlib.suppress(OSError, ConnectionError):
            self.mav.send(msg)

    def command(self, cmd: int, *params: float) -> None:
        """COMMAND_LONG to the autopilot (the ACK lands in ``acks``)."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self.acks.pop(cmd, None)
        self.send(
            self.mav.command_long_encode(self.target_system, self.target_component or 1, cmd, 0, *p)
        )

    def command_wait(self, cmd: int, *params: float, timeout: float = 3.0) -> int | None:
        """COMMAND_LONG and wait for its ACK: the MAV_RESULT, or None on timeout."""
        self.command(cmd, *params)
        self.wait(lambda: cmd in self.acks, timeout)
        got = self.acks.get(cmd)
        return None if got is None else got[0]

    def wait_heartbeat(self, timeout: float) -> Heartbeat:
        """The autopilot's first HEARTBEAT, or ``LinkError`` after ``timeout`` s."""
        if not self.wait(lambda: self.heartbeat is not None, timeout):
            raise LinkError(
                f"no autopilot HEARTBEAT on {self.url} within {timeout:g} s "
                "(check the connection string and that the autopilot sends to this port)"
            )
        assert self.heartbeat is not None
        return self.heartbeat

    def read_params(self, names: list[str], timeout: float = 3.0) -> dict[str, float]:
        """PARAM_REQUEST_READ each name; returns those that answered."""
        for attempt in range(2):
            missing = [n for n in names if n not in self.params]
            for name in missing:
                self.send(
                    self.mav.param_request_read_encode(
                        self.target_system, self.target_component or 1, name.encode(), -1
                    )
                )
            self.wait(lambda: all(n in self.params for n in names), timeout / 2)
            if all(n in self.params for n in names) or attempt:
                break
        return {n: self.params[n] for n in names if n in self.params}

    def set_param(self, name: str, value: float, integer: bool, timeout: float = 3.0) -> bool:
        """PARAM_SET and wait for the echo with the new value."""
        if integer:
            autopilot = self.heartbeat.autopilot if self.heartbeat else PX4
            kind = mavlink.MAV_PARAM_TYPE_INT32
            raw = (
                float(value)
                if autopilot == ARDUPILOT
                else struct.unpack("<f", struct.pack("<i", int(value)))[0]
            )
        else:
            kind, raw = mavlink.MAV_PARAM_TYPE_REAL32, float(value)
        self.params.pop(name, None)
        self.send(
            self.mav.param_set_encode(
                self.target_system, self.target_component or 1, name.encode(), raw, kind
            )
        )
        self.wait(lambda: name in self.params, timeout)
        return name in self.params and math.isclose(self.params[name], value, rel_tol=1e-6)

    def message_interval(self, msg_id: int, hz: float) -> None:
        """SET_MESSAGE_INTERVAL (MAV_CMD 511): ``hz`` > 0, 0 default, < 0 off."""
        interval = -1.0 if hz < 0 else (0.0 if hz == 0 else 1e6 / hz)
        self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval)

    def request_message(self, msg_id: int) -> None:
        self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, msg_id)

    # ------------------------------------------------------------------ modes

    def set_px4_mode(self, main: int, sub: int = 0) -> None:
        self.command(
            mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub
        )

    def set_copter_mode(self, number: int) -> None:
        self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.conn.close()
        if self.tlog is not None:
            self.tlog.close()


def _param_id(raw: Any) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return text.split("\0", 1)[0]


def _text(raw: Any) -> str:
    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return text.split("\0", 1)[0]


def _stamp_arrivals(sock: socket.socket) -> bool:
    """Ask the kernel to stamp each datagram's arrival (Linux); False where it cannot."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


def _arrival(ancillary: Any, now: float) -> float:
    """The datagram's arrival on the monotonic clock: ``now`` less the time it waited in the
    socket (the kernel stamp's age on the realtime clock, kept within 0..1 s should that
    clock be stepped); ``now`` without a stamp."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(data) >= _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack_from(data)
            return now - min(max(time.time() - (sec + nsec * 1e-9), 0.0), 1.0)
    return now
