"""MAVLink I/O: links, message dispatch, parameters, streams, lockstep and real-time pacing.

One thread, one ``select`` loop. Simulated time advances in exchanges of
``period_us`` (a multiple of the 1 ms plant step):

* real time: an exchange every ``period / speed`` seconds of wall clock;
* lockstep: after each exchange the vehicle publishes the sample for time t
  (the streams due at t, then ODOMETRY, which closes the sample) and waits
  for the setpoint that names t (see ``inbound``) before integrating to
  t + period with that setpoint held. It starts paused at t = 0 until the
  first answer; a client silent for ``lockstep_timeout`` s of wall clock
  drops the vehicle back to real-time pacing until it answers again.

HEARTBEAT goes out every wall-clock second in both modes.

With ``rt_priority`` the process runs under SCHED_FIFO: on a loaded machine the normal
scheduler can wake a real-time tick milliseconds late; a real-time task preempts the rest.
"""

from __future__ import annotations

import socket
import struct
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from . import inbound, wire
from .commands import Commands, command_int_params
from .config import DisturbanceConfig, VehicleConfig
from .links import Link, UdpLink, open_link
from .logs import Tlog, TruthLog
from .modes import mode_from_custom
from .params import ParamTable
from .scheduling import PacedCollector, use_rt_priority, wait_readable
from .simulation import STEP_US, Simulation
from .telemetry import Home, StreamTable, Telemetry
from .vehicle import Vehicle

COMPONENT_ID = 1
#: PX4 SITL's UDP ports for instance 0 (``_open_links`` shifts all but GCS_REMOTE by it).
API_LOCAL, API_REMOTE, GCS_LOCAL, GCS_REMOTE = 14580, 14540, 18570, 14550
ONBOARD_PROFILE, NORMAL_PROFILE = 0, 1
FTP_ACK, FTP_NAK = 128, 129
FTP_ERR_FAIL, FTP_ERR_FILE_NOT_FOUND = 1, 10
FTP_SESSION_OPS = (1, 2)  # TerminateSession, ResetSessions: acknowledged, there is nothing to end.


@dataclass(frozen=True)
class ServerOptions:
    """Everything the command line decides. ``None`` URLs/ports take PX4's defaults."""

    flavour: str = "px4"
    sysid: int = 1
    instance: int = 0
    api: str | None = None
    gcs: str | None = None
    api_port: int | None = None
    gcs_port: int | None = None
    extra: tuple[str, ...] = ()
    lockstep: bool = False
    speed: float = 1.0
    period_us: int = 4000
    lockstep_timeout: float = 1.0
    boot_s: float = 0.0
    log_dir: Path | None = None
    home: Home = field(default_factory=Home)
    stats: bool = False
    rt_priority: int = 0
    busy_poll: bool = False


class _Outbox:
    """File-like sink for ``MAVLink.send``: keeps the last frame packed."""

    frame = b""

    def write(self, data: bytes) -> None:
        self.frame = bytes(data)


@dataclass
class _Peer:
    """A link with its stream table."""

    link: Link
    streams: StreamTable
    parser: Any = None


def _fresh_parser() -> Any:
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    return parser


class Server:
    """The vehicle on the wire. Call ``run()``; ``stop()`` (or a signal) ends it."""

    def __init__(
        self, opts: ServerOptions, vehicle: VehicleConfig, disturbance: DisturbanceConfig | None
    ) -> None:
        if opts.period_us % STEP_US or opts.period_us <= 0:
            raise ValueError(f"period must be a positive multiple of {STEP_US} µs")
        self.opts = opts
        self.params = ParamTable(
            opts.flavour,
            vehicle.mass,
            vehicle.gravity,
            vehicle.max_rotor_thrust,
            opts.sysid,
            opts.lockstep,
        )
        self.commander = Vehicle(self.params, opts.flavour, opts.boot_s)
        self.truth: TruthLog | None = None
        self.tlog: Tlog | None = None
        if opts.log_dir is not None:
            opts.log_dir.mkdir(parents=True, exist_ok=True)
            self.truth = TruthLog(opts.log_dir / "truth.csv")
            self.tlog = Tlog(opts.log_dir / "mavlink.tlog")
        self.sim = Simulation(vehicle, disturbance, self.params, self.commander, self.truth)
        self._outbox = _Outbox()
        self.mav = mavlink.MAVLink(self._outbox, srcSystem=opts.sysid, srcComponent=COMPONENT_ID)
        self._fast = wire.fast_enabled(self.mav)
        self._decoder = wire.Decoder(_fresh_parser())
        self.telemetry = Telemetry(
            self.mav, self.sim, self.commander, self.params, opts.home, int(time.time() * 1e6)
        )
        self.commands = Commands(self.commander, self.sim, self.telemetry)
        self.peers: list[_Peer] = []
        self._open_links()
        self._by_socket: dict[socket.socket, _Peer] = {}
        # UDP links keep their one socket for life; TCP ones gain and lose clients.
        self._static_sockets = all(isinstance(p.link, UdpLink) for p in self.peers)
        self._socket_list: list[socket.socket] = []
        self._stop = False
        self._sample_us = 0
        self._answered = False
        self._lock_state = "first" if opts.lockstep else "off"
        self.tick_intervals: deque[float] = deque(maxlen=200_000)
        self.exchanges = 0
        self.dropped = 0
        self._reported: set[str] = set()
        self._handlers = {
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_MODE": self._on_set_mode,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "FILE_TRANSFER_PROTOCOL": self._on_ftp,
            "TIMESYNC": self._on_timesync,
            "SET_ATTITUDE_TARGET": self._on_setpoint,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_setpoint,
            "SET_ACTUATOR_CONTROL_TARGET": self._on_setpoint,
        }

    # ------------------------------------------------------------------ set-up

    def _open_links(self) -> None:
        o, n = self.opts, self.opts.instance
        # PX4 caps the offboard remote at 14549 above instance 9 so it never reaches 14550.
        api_remote = API_REMOTE + min(n, 9)
        api = o.api if o.api is not None else f"udpout:127.0.0.1:{api_remote}"
        gcs = o.gcs if o.gcs is not None else f"udpout:127.0.0.1:{GCS_REMOTE}"
        plan = [
            (api, API_LOCAL + n if o.api_port is None else o.api_port, ONBOARD_PROFILE),
            (gcs, GCS_LOCAL + n if o.gcs_port is None else o.gcs_port, NORMAL_PROFILE),
            *((url, 0, NORMAL_PROFILE) for url in o.extra),
        ]
        try:
            for url, port, profile in plan:
                if url != "none":
                    self.peers.append(_Peer(open_link(url, port), StreamTable(profile)))
        except Exception:
            self.close()
            raise
        for peer in self.peers:
            if not isinstance(peer.link, UdpLink):
                peer.parser = _fresh_parser()

    def describe(self) -> str:
        """The ready line: links, system id, flavour, mode and pacing."""
        links = " ".join(p.link.describe() for p in self.peers)
        pacing = (
            f"lockstep period={self.opts.period_us / 1e6:g}s"
            if self.opts.lockstep
            else f"speed={self.opts.speed:g}x period={self.opts.period_us / 1e6:g}s"
        )
        return (
            f"sitl-mock ready: sysid={self.opts.sysid} autopilot={self.opts.flavour} "
            f"mode={self.commander.mode.value} {pacing} links: {links}"
        )

    # ------------------------------------------------------------------ sending

    def _logged(self, frame: bytes) -> bytes:
        if self.tlog is not None:
            self.tlog.write(frame)
        return frame

    def _pack(self, msg: Any) -> bytes:
        if self._fast:
            return self._logged(wire.pack(self.mav, msg))
        self.mav.send(msg)
        return self._logged(self._outbox.frame)

    def _frame(self, msg_id: int) -> bytes:
        """The packed current value of stream ``msg_id`` (ODOMETRY without a message object)."""
        if msg_id == mavlink.MAVLINK_MSG_ID_ODOMETRY and self._fast:
            return self._logged(self.telemetry.odometry_frame())
        return self._pack(self.telemetry.build(msg_id))

    def send(self, msg: Any, peers: list[_Peer] | None = None) -> None:
        """Send ``msg`` on ``peers`` (default: every link)."""
        frame = self._pack(msg)
        for peer in self.peers if peers is None else peers:
            peer.link.send(frame)

    def _publish(self) -> None:
        """Streams due now on each link; in lockstep, then the closing ODOMETRY sample."""
        t_us = self.sim.t_us
        built: dict[int, bytes] = {}
        odometry = mavlink.MAVLINK_MSG_ID_ODOMETRY
        for peer in self.peers:
            for msg_id in peer.streams.due(t_us):
                if self.opts.lockstep and msg_id == odometry:
                    continue  # the sample below carries it
                if msg_id not in built:
                    built[msg_id] = self._frame(msg_id)
                peer.link.send(built[msg_id])
        if self.opts.lockstep:
            self._sample_us = t_us
            self._answered = False
            frame = self._frame(odometry)
            for peer in self.peers:
                peer.link.send(frame)
        if self.commander.events:
            self._flush_events()

    def _flush_events(self) -> None:
        for text in self.commander.events:
            warn = "denied" in text or "Failsafe" in text or "rejected" in text
            severity = mavlink.MAV_SEVERITY_WARNING if warn else mavlink.MAV_SEVERITY_INFO
            self.send(self.mav.statustext_encode(severity, text.encode()[:50]))
        self.commander.events.clear()

    # ------------------------------------------------------------------ receiving

    def _poll(self, timeout: float) -> None:
        if not self._static_sockets or not self._socket_list:
            self._by_socket = {s: p for p in self.peers for s in p.link.sockets()}
            self._socket_list = list(self._by_socket)
        if not self._socket_list:
            time.sleep(max(timeout, 0.0))
            return
        for sock in wait_readable(self._socket_list, timeout, self.opts.busy_poll):
            peer = self._by_socket[sock]
            for _ in range(64):  # drain, bounded so a flood cannot starve the simulation
                data = peer.link.receive(sock)
                if not data:
                    break
                self._feed(peer, data)
                if not isinstance(peer.link, UdpLink):
                    break

    def _feed(self, peer: _Peer, data: bytes) -> None:
        msgs = self._decoder.frames(data) if peer.parser is None else None
        if msgs is None:
            # A datagram is self-contained: a fresh parser keeps a truncated frame from eating
            # the next. (``wire`` decodes the usual datagram, whole valid frames, the same way.)
            parser = peer.parser if peer.parser is not None else _fresh_parser()
            try:
                msgs = parser.parse_buffer(data) or []
            except Exception:  # pymavlink raises assorted errors on hostile bytes
                self.dropped += 1
                return
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self.dropped += 1
                continue
            if self.tlog is not None:
                self.tlog.write(bytes(msg.get_msgbuf()))
            try:
                self._dispatch(peer, msg)
            except Exception as exc:  # never let one message take the vehicle down
                self.dropped += 1
                if msg.get_type() not in self._reported:
                    self._reported.add(msg.get_type())
                    print(f"sitl-mock: ignored {msg.get_type()}: {exc!r}", file=sys.stderr)

    def _addressed(self, msg: Any) -> bool:
        sysid = getattr(msg, "target_system", 0)
        comp = getattr(msg, "target_component", 0)
        return sysid in (0, self.opts.sysid) and comp in (0, COMPONENT_ID)

    def _dispatch(self, peer: _Peer, msg: Any) -> None:
        if msg.get_srcSystem() == self.opts.sysid and msg.get_srcComponent() == COMPONENT_ID:
            return
        handler = self._handlers.get(msg.get_type())
        if handler is not None and self._addressed(msg):
            handler(peer, msg)

    # ------------------------------------------------------------------ handlers

    def _ack(self, peer: _Peer, msg: Any, command: int, result: int) -> None:
        ack = self.mav.command_ack_encode(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        self.send(ack, [peer])

    def _run_command(self, peer: _Peer, msg: Any, params: list[float]) -> None:
        result, replies = self.commands.execute(msg.command, params, peer.streams)
        self._ack(peer, msg, msg.command, result)
        for reply in replies:
            self.send(reply, [peer])
        self._flush_events()

    def _on_command_long(self, peer: _Peer, msg: Any) -> None:
        params = [getattr(msg, f"param{i}") for i in range(1, 8)]
        self._run_command(peer, msg, params)

    def _on_command_int(self, peer: _Peer, msg: Any) -> None:
        self._run_command(peer, msg, command_int_params(msg))

    def _on_set_mode(self, peer: _Peer, msg: Any) -> None:
        mode = None
        if msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            mode = mode_from_custom(self.opts.flavour, msg.custom_mode)
        result = (
            mavlink.MAV_RESULT_DENIED
            if mode is None
            else self.commander.set_mode(mode, self.sim.t, self.sim.nav)
        )
        self._ack(peer, msg, mavlink.MAV_CMD_DO_SET_MODE, result)
        self._flush_events()

    def _param_value(self, index: int) -> Any:
        spec = self.params.specs[index]
        return self.mav.param_value_encode(
            self.params.wire_name(spec).encode(),
            self.params.encode(spec),
            self.params.mav_type(spec),
            len(self.params),
            index,
        )

    def _on_param_request_list(self, peer: _Peer, msg: Any) -> None:
        for index in range(len(self.params)):
            self.send(self._param_value(index), [peer])

    def _on_param_request_read(self, peer: _Peer, msg: Any) -> None:
        if msg.param_index >= 0:
            index = msg.param_index if msg.param_index < len(self.params) else None
        else:
            found = self.params.lookup(_param_name(msg.param_id))
            index = None if found is None else found[0]
        if index is not None:
            self.send(self._param_value(index), [peer])

    def _on_param_set(self, peer: _Peer, msg: Any) -> None:
        found = self.params.lookup(_param_name(msg.param_id))
        if found is None:
            return
        index, spec = found
        # A param_type other than the parameter's is refused (the stored value re-announced).
        if self.params.type_matches(spec, msg.param_type):
            value = self.params.decode(msg.param_value, msg.param_type)
            if self.params.set(spec.name, value):
                self.sim.autopilot.configure()
        self.send(self._param_value(index))

    def _on_ftp(self, peer: _Peer, msg: Any) -> None:
        payload = bytes(msg.payload)
        if len(payload) < 12:
            return
        seq, session, opcode = struct.unpack_from("<HBB", payload)
        ok = opcode in FTP_SESSION_OPS
        code = FTP_ERR_FAIL if ok else FTP_ERR_FILE_NOT_FOUND
        header = struct.pack(
            "<HBBBBBBI", (seq + 1) & 0xFFFF, session, FTP_ACK if ok else FTP_NAK,
            0 if ok else 1, opcode, 0, 0, 0,
        )  # fmt: skip
        body = (header + (b"" if ok else bytes([code]))).ljust(251, b"\0")
        reply = self.mav.file_transfer_protocol_encode(
            0, msg.get_srcSystem(), msg.get_srcComponent(), body
        )
        self.send(reply, [peer])

    def _on_timesync(self, peer: _Peer, msg: Any) -> None:
        if msg.tc1 == 0:
            reply = self.mav.timesync_encode(self.sim.t_us * 1000, msg.ts1)
            self.send(reply, [peer])

    def _on_setpoint(self, peer: _Peer, msg: Any) -> None:
        decoded = inbound.decode(msg, self.params)
        if decoded is None:
            return
        setpoint, sample_us = decoded
        self.commander.setpoint(setpoint, self.sim.t)
        if self.opts.lockstep and sample_us == self._sample_us:
            self._answered = True

    # ------------------------------------------------------------------ the loop

    def stop(self, *_: Any) -> None:
        """Ask ``run`` to return after the current iteration (signal-handler safe)."""
        self._stop = True

    def run(self) -> None:
        """Serve until ``stop()``."""
        refused = use_rt_priority(self.opts.rt_priority)
        if refused is not None:
            print(f"sitl-mock: {refused}", file=sys.stderr)
        wall_period = self.opts.period_us * 1e-6 / self.opts.speed
        now = time.monotonic()
        next_tick, next_beat, last_tick, waited_since = now + wall_period, now, now, now
        self._publish()
        with PacedCollector():
            while not self._stop:
                now = time.monotonic()
                if now >= next_beat:
                    self.send(self.telemetry.build(mavlink.MAVLINK_MSG_ID_HEARTBEAT))
                    if self._lock_state == "first":
                        self.send(self.telemetry.build(mavlink.MAVLINK_MSG_ID_ODOMETRY))
                    next_beat = max(next_beat + 1.0, now + 0.5)
                if self._step_due(now, next_tick, waited_since):
                    self.sim.advance(self.sim.t_us + self.opts.period_us)
                    self.exchanges += 1
                    self.tick_intervals.append(now - last_tick)
                    last_tick = waited_since = now
                    late = now - next_tick
                    next_tick = next_tick + wall_period if late < 0.25 else now + wall_period
                    self._publish()
                    PacedCollector.idle()  # the sample is out: slack until the answer
                    continue
                if self._lock_state in ("first", "engaged"):
                    wake = min(next_beat, waited_since + self.opts.lockstep_timeout)
                    if self._lock_state == "first":
                        wake = next_beat
                else:
                    wake = min(next_beat, next_tick)
                self._poll(wake - time.monotonic())

    def _step_due(self, now: float, next_tick: float, waited_since: float) -> bool:
        state = self._lock_state
        if state == "off":
            return now >= next_tick
        if self._answered:
            self._lock_state = "engaged"
            return True
        if state == "engaged" and now - waited_since > self.opts.lockstep_timeout:
            self._lock_state = "free"
            print("sitl-mock: lockstep client silent, running in real time", file=sys.stderr)
            return True
        return state == "free" and now >= next_tick

    def stats(self) -> dict[str, float]:
        """Exchange count, the p50 / p99 / max deviation (µs) of the exchange period and the
        share (%) of exchange periods longer than 1.5 nominal (a late tick)."""
        nominal = self.opts.period_us * 1e-6 / self.opts.speed
        intervals = np.array(list(self.tick_intervals)[1:])
        dev = np.abs(intervals - nominal) * 1e6
        if dev.size == 0:
            dev = np.zeros(1)
        late = float(np.mean(intervals > 1.5 * nominal) * 100.0) if intervals.size else 0.0
        return {
            "exchanges": self.exchanges,
            "sim_time_s": self.sim.t,
            "period_dev_p50_us": float(np.percentile(dev, 50)),
            "period_dev_p99_us": float(np.percentile(dev, 99)),
            "period_dev_max_us": float(dev.max()),
            "period_over_1p5_pct": late,
            "dropped_frames": self.dropped,
        }

    def close(self) -> None:
        """Close links and flush logs."""
        for peer in self.peers:
            peer.link.close()
        if self.truth is not None:
            self.truth.close()
        if self.tlog is not None:
            self.tlog.close()


def _param_name(raw: Any) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return text.split("\0", 1)[0]
