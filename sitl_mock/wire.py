"""MAVLink 2 framing for the hot path: the bytes and message objects pymavlink makes, faster.

pymavlink's generic ``MAVLink.decode`` and ``MAVLink_message._pack`` spend most of a lockstep
exchange's link time in per-field Python (``decode`` re-sums the field lengths of every
array field of every message). ``Decoder`` does the same work with a per-type plan made
once; ``pack``/``frame`` assemble header and CRC directly. The results are pymavlink's:
the same frame bytes (sequence numbers included) and message objects with the same fields,
header, ``_msgbuf`` and ``_crc``. Anything unusual (MAVLink 1, signed or flagged frames,
unknown ids, a bad CRC, a truncated frame) is left to pymavlink (``Decoder.frames`` returns
None), so BAD_DATA and errors stay exactly what they were.

The vehicle's server and the companion's ``adrc_companion.link`` both frame with it (the
companion imports ``sitl_mock`` for this, the plant and the mock launcher; the vehicle
never imports the companion).
"""

from __future__ import annotations

import struct
import sys
from typing import Any

try:  # the CRC pymavlink itself uses when it is installed (recent pymavlink depends on it)
    from fastcrc import crc16

    _mcrf4xx = crc16.mcrf4xx
except ImportError:  # pragma: no cover - without it everything goes through pymavlink
    _mcrf4xx = None
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
MARKER_V2 = 0xFD
HEADER_LEN = 10  # MAVLink 2, unsigned
OVERHEAD = HEADER_LEN + 2


def _dialect(mav: Any) -> Any:
    return sys.modules[type(mav).__module__]


def fast_enabled(mav: Any) -> bool:
    """True when ``mav`` frames as MAVLink 2 without signing (what ``frame``/``Decoder`` do)."""
    dialect = _dialect(mav)
    return (
        _mcrf4xx is not None
        and float(dialect.WIRE_PROTOCOL_VERSION) == 2.0
        and not mav.signing.sign_outgoing
        and mav.signing.secret_key is None
    )


def frame(mav: Any, msg_id: int, crc_extra: int, payload: bytes) -> bytes:
    """The frame ``mav.send`` would write for ``payload`` (MAVLink 2, unsigned); advances
    ``mav.seq`` and the send counters as ``send`` does."""
    plen = len(payload)
    while plen > 1 and payload[plen - 1] == 0:
        plen -= 1
    body = (
        _HEADER.pack(
            MARKER_V2,
            plen,
            0,
            0,
            mav.seq,
            mav.srcSystem,
            mav.srcComponent,
            msg_id & 0xFFFF,
            msg_id >> 16,
        )
        + payload[:plen]
    )
    out = body + _CRC.pack(_mcrf4xx(body[1:] + bytes((crc_extra,)), 0xFFFF))
    mav.seq = (mav.seq + 1) % 256
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(out)
    return out


def pack(mav: Any, msg: Any) -> bytes:
    """``mav.send(msg)``'s frame without the write: the message's own payload packing, then
    header and CRC as ``frame`` (also sets the message's ``_msgbuf``, ``_header``, ...)."""
    header_cls = _dialect(mav).MAVLink_header
    out: list[bytes] = []

    def _pack(mav: Any, crc_extra: int, payload: bytes, force_mavlink1: bool = False) -> bytes:
        seq = mav.seq
        data = frame(mav, msg._header.msgId, crc_extra, payload)
        plen = data[1]
        msg._payload = payload[:plen]
        msg._header = header_cls(
            msg._header.msgId, 0, 0, plen, seq, mav.srcSystem, mav.srcComponent
        )
        msg._msgbuf = bytearray(data)
        msg._crc = data[-2] | data[-1] << 8
        out.append(data)
        return data

    msg._pack = _pack  # the generated pack() calls self._pack(...): this one, for this call
    try:
        msg.pack(mav)
    finally:
        del msg._pack
    return out[0]


class Decoder:
    """Whole unsigned MAVLink 2 frames -> pymavlink message objects, as ``MAVLink.decode``."""

    def __init__(self, mav: Any) -> None:
        dialect = _dialect(mav)
        self._map = dialect.mavlink_map
        self._header = dialect.MAVLink_header
        self._plans: dict[int, tuple] = {}
        self.enabled = fast_enabled(mav) and not dialect.MAVLINK_IGNORE_CRC

    def _plan(self, msg_id: int) -> tuple | None:
        plan = self._plans.get(msg_id)
        if plan is None:
            msgtype = self._map.get(msg_id)
            if msgtype is None:
                return None
            lengths, orders = msgtype.lengths, msgtype.orders
            simple = sum(lengths) == len(lengths)
            fields = tuple((sum(lengths[:o]), lengths[o]) for o in orders)
            # char[N] fields unpack to one bytes value ("Ns", length 1); the rest are numbers.
            strings = tuple(i for i, kind in enumerate(msgtype.fieldtypes) if kind == "char")
            if any(fields[i][1] != 1 for i in strings):
                return None
            plan = (msgtype, msgtype.unpacker, msgtype.unpacker.size, msgtype.crc_extra,
                    simple, tuple(orders), fields, strings)  # fmt: skip
            self._plans[msg_id] = plan
        return plan

    def frames(self, data: bytes) -> list[Any] | None:
        """The messages of a datagram made only of whole, valid, known frames; else None."""
        if not self.enabled:
            return None
        out = []
        start, size = 0, len(data)
        while start < size:
            if size - start < OVERHEAD or data[start] != MARKER_V2 or data[start + 2]:
                return None
            end = start + data[start + 1] + OVERHEAD
            if end > size:
                return None
            msg = self._decode(data[start:end])
            if msg is None:
                return None
            out.append(msg)
            start = end
        return out or None

    def _decode(self, buf: bytes) -> Any:
        msg_id = buf[7] | buf[8] << 8 | buf[9] << 16
        plan = self._plan(msg_id)
        if plan is None:
            return None
        msgtype, unpacker, csize, crc_extra, simple, orders, fields, strings = plan
        crc = buf[-2] | buf[-1] << 8
        if _mcrf4xx(buf[1:-2] + bytes((crc_extra,)), 0xFFFF) != crc:
            return None
        payload = buf[HEADER_LEN:-2]
        if len(payload) < csize:
            payload += bytes(csize - len(payload))
        t = unpacker.unpack(payload[:csize])
        if simple:
            values = [t[o] for o in orders]
        else:
            values = [t[tip] if n == 1 else list(t[tip : tip + n]) for tip, n in fields]
        for i in strings:
            values[i] = values[i].rstrip(b"\x00")
        try:
            m = msgtype(*values)
        except Exception:
            return None  # pymavlink reports it (MAVError -> BAD_DATA)
        msgbuf = bytearray(buf)
        m._signed = False
        m._msgbuf = msgbuf
        m._payload = msgbuf[6:-2]
        m._crc = crc
        m._header = self._header(msg_id, 0, buf[3], buf[1], buf[4], buf[5], buf[6])
        return m
