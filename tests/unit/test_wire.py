"""``sitl_mock.wire`` (the vehicle's and the companion's framing) makes pymavlink's frames."""

from __future__ import annotations

import math
import os
import sys

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest
from pymavlink.dialects.v20 import all as mav_all
from pymavlink.dialects.v20 import ardupilotmega as apm

from sitl_mock import wire
from sitl_mock.process import free_udp_port

DIALECTS = [pytest.param(apm, id="ardupilotmega"), pytest.param(mav_all, id="all")]
NAN = math.nan


class _Sink:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


def _messages(m) -> list:
    """Encoders of the messages the mock and the companion exchange, plus awkward ones."""
    return [
        lambda mav: mav.odometry_encode(
            123456789,
            1,
            12,
            1.5,
            -2.25,
            -3.0,
            [0.99, 0.01, -0.02, 0.1],
            0.1,
            -0.2,
            0.3,
            0.01,
            -0.02,
            0.03,
            [NAN] + [0.0] * 20,
            [NAN] + [0.0] * 20,
            0,
            6,
            100,
        ),
        lambda mav: mav.set_actuator_control_target_encode(
            2000, 0, 1, 1, [0.1, -0.2, 0.0, 0.55, 0.0, 0.0, 0.0, 0.0]
        ),
        lambda mav: mav.set_actuator_control_target_encode(0, 0, 1, 1, [0.0] * 8),
        lambda mav: mav.set_attitude_target_encode(
            4, 1, 1, 7, [0.9, 0.1, 0.2, 0.3], 0.0, 0.0, 0.5, 0.6
        ),
        lambda mav: mav.heartbeat_encode(2, 12, 217, 6 << 16, 4),
        lambda mav: mav.param_value_encode(b"MPC_THR_HOVER", 0.5, 9, 120, 7),
        lambda mav: mav.param_set_encode(1, 1, b"MOCK_THR_FS", 32.4, 9),
        lambda mav: mav.statustext_encode(4, b"Failsafe: offboard lost"),
        lambda mav: mav.command_long_encode(1, 1, 511, 0, 331.0, 2000.0, 0, 0, 0, 0, 0),
        lambda mav: mav.command_ack_encode(511, 0, 0, 0, 191, 1),
        lambda mav: mav.autopilot_version_encode(
            255, 1 << 24, 0, 0, 0, [1] * 8, [0] * 8, [2] * 8, 0, 0, 77
        ),
        lambda mav: mav.file_transfer_protocol_encode(0, 1, 1, [7] + [0] * 250),
        lambda mav: mav.timesync_encode(0, 42),
    ]


def _same_message(a, b) -> None:
    assert type(a) is type(b)
    assert a.get_type() == b.get_type()
    for name in a.get_fieldnames():
        x, y = getattr(a, name), getattr(b, name)
        assert type(x) is type(y), name
        if isinstance(x, float) and math.isnan(x):
            assert math.isnan(y), name
        else:
            assert repr(x) == repr(y), name
    assert bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())
    assert a._payload == b._payload and a._crc == b._crc and a._signed == b._signed
    ha, hb = a.get_header(), b.get_header()
    assert vars(ha) == vars(hb)


@pytest.mark.parametrize("dialect", DIALECTS)
def test_pack_is_pymavlinks(dialect):
    ref_sink = _Sink()
    ref = dialect.MAVLink(ref_sink, srcSystem=1, srcComponent=191)
    fast = dialect.MAVLink(None, srcSystem=1, srcComponent=191)
    ref.seq = fast.seq = 250  # wraps
    assert wire.fast_enabled(fast)
    for make in _messages(dialect) * 2:
        a, b = make(ref), make(fast)
        ref.send(a)
        frame = wire.pack(fast, b)
        assert frame == ref_sink.frames[-1]
        assert fast.seq == ref.seq and fast.total_bytes_sent == ref.total_bytes_sent
        _same_message(a, b)
        assert "_pack" not in vars(b)


@pytest.mark.parametrize("dialect", DIALECTS)
def test_decoder_is_pymavlinks(dialect):
    sender = dialect.MAVLink(_Sink(), srcSystem=3, srcComponent=1)
    frames = []
    for make in _messages(dialect):
        sender.send(make(sender))
        frames.append(sender.file.frames[-1])
    decoder = wire.Decoder(dialect.MAVLink(None))
    for frame in [*frames, frames[0] + frames[1] + frames[2]]:
        parser = dialect.MAVLink(None)
        parser.robust_parsing = True
        expected = parser.parse_buffer(frame)
        got = decoder.frames(frame)
        assert got is not None and len(got) == len(expected)
        for a, b in zip(expected, got, strict=True):
            _same_message(a, b)


def test_decoder_leaves_the_unusual_to_pymavlink():
    sink = _Sink()
    sender = apm.MAVLink(sink, srcSystem=3, srcComponent=1)
    sender.send(sender.set_actuator_control_target_encode(2000, 0, 1, 1, [0.5] * 8))
    good = sink.frames[-1]
    decoder = wire.Decoder(apm.MAVLink(None))
    bad_crc = good[:-1] + bytes([good[-1] ^ 0xFF])
    signed = good[:2] + b"\x01" + good[3:]
    unknown = good[:7] + b"\xfe\xfe\x00" + good[10:]
    v1 = b"\xfe" + good[1:]
    for data in (b"", b"\x00" * 20, good[:-3], good + good[:5], bad_crc, signed, unknown, v1):
        assert decoder.frames(data) is None
    assert decoder.frames(good) is not None


def test_odometry_frame_is_the_messages_frame():
    """The mock's lockstep sample, packed directly, is the ODOMETRY message's frame."""
    from sitl_mock.config import VehicleConfig
    from sitl_mock.server import Server, ServerOptions

    server = Server(
        ServerOptions(api="udpout:127.0.0.1:9", api_port=0, gcs="none"), VehicleConfig(), None
    )
    try:
        rng = np.random.default_rng(4)
        sink = _Sink()
        ref = apm.MAVLink(sink, srcSystem=server.mav.srcSystem, srcComponent=1)
        for _ in range(50):
            state = rng.normal(size=12)
            server.sim.plant.reset(state)
            server.sim._refresh()
            server.sim.t_us += 1000
            ref.seq = server.mav.seq
            ref.send(server.telemetry.build(apm.MAVLINK_MSG_ID_ODOMETRY))
            assert server.telemetry.odometry_frame() == sink.frames[-1]
            assert server.mav.seq == ref.seq
    finally:
        server.close()


def test_link_reads_and_answers_as_pymavlink_would():
    """The companion's UDP fast path: the same messages as mavutil for every datagram kind,
    and answers reach the sender (mavutil's client list is kept)."""
    import socket
    import time

    from adrc_companion.link.connection import Link

    port = free_udp_port()
    link = Link(f"udpin:127.0.0.1:{port}")
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sender.bind(("127.0.0.1", 0))
    sender.settimeout(2.0)
    try:
        got: list = []
        link.on_message = lambda msg, _now: got.append(msg)
        sink = _Sink()
        mav = mav_all.MAVLink(sink, srcSystem=1, srcComponent=1)
        for make in _messages(mav_all):
            mav.send(make(mav))
        frames = sink.frames
        bad_crc = frames[1][:-1] + bytes([frames[1][-1] ^ 0xFF])
        datagrams = [frames[4], *frames, frames[0] + frames[1], b"\x00\x01junk" + frames[2],
                     bad_crc, frames[3]]  # fmt: skip
        reference = mav_all.MAVLink(None)
        reference.robust_parsing = True
        expected = []
        for data in datagrams:
            parsed = reference.parse_buffer(data) or []
            expected += [m for m in parsed if m.get_type() != "BAD_DATA"]
            sender.sendto(data, ("127.0.0.1", port))
            deadline = time.monotonic() + 2.0
            while link.poll(0.05) == 0 and time.monotonic() < deadline:
                pass
        link.poll(0.05)
        assert link._fast_rx()  # after the first datagram: the fast path was the one taken
        # HEARTBEAT is consumed by the link itself (on_message sees the rest).
        expected = [m for m in expected if m.get_type() != "HEARTBEAT"]
        assert [m.get_type() for m in got] == [m.get_type() for m in expected]
        for a, b in zip(expected, got, strict=True):
            assert bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())
            assert a.to_dict().keys() == b.to_dict().keys()
        assert link.heartbeat is not None and link.target_system == 1
        link.send(link.mav.set_actuator_control_target_encode(2000, 0, 1, 1, [0.5] * 8))
        data, _ = sender.recvfrom(300)
        parsed = mav_all.MAVLink(None).parse_buffer(data)
        assert parsed[0].get_type() == "SET_ACTUATOR_CONTROL_TARGET"
        assert parsed[0].controls[:4] == [0.5] * 4
    finally:
        sender.close()
        link.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SO_TIMESTAMPNS is Linux's")
def test_link_stamps_a_datagram_with_its_arrival_not_its_reading():
    """A datagram that waited in the socket while the companion was busy keeps its arrival
    time (the kernel's stamp): the latency and deadline figures count the wait."""
    import socket
    import time

    from adrc_companion.link.connection import Link

    port = free_udp_port()
    link = Link(f"udpin:127.0.0.1:{port}")
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        stamps: list[float] = []
        link.on_message = lambda _msg, now: stamps.append(now)
        sink = _Sink()
        mav = apm.MAVLink(sink, srcSystem=1, srcComponent=1)
        for i in range(2):  # the first datagram goes through mavutil (it picks the version)
            mav.send(mav.set_actuator_control_target_encode(1000 * i, 0, 1, 1, [0.0] * 8))
            sent = time.monotonic()
            sender.sendto(sink.frames[-1], ("127.0.0.1", port))
            time.sleep(0.2)  # "busy"
            read = time.monotonic()
            assert link.poll(1.0) == 1
        assert link._stamped
        assert sent - 0.02 < stamps[-1] < read - 0.15  # stamped on arrival, 0.2 s before reading
    finally:
        sender.close()
        link.close()
