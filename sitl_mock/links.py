"""Transport links (UDP, TCP) named by pymavlink-style connection strings.

``udpout:HOST:PORT``  push to HOST:PORT from a local port (PX4's layout: the
                      vehicle binds its own port and sends to the client's)
``udpin:HOST:PORT``   bind HOST:PORT and answer whoever talks (``udp:`` too)
``tcpin:HOST:PORT``   listen; every accepted client gets the traffic
``tcp:HOST:PORT``     connect out (retried until it succeeds)

Every UDP link answers the first peer that talks to it, and only that one, as PX4's do
(before that it sends to its ``remote``, if any). Links never
raise on I/O errors: a datagram that cannot be sent is dropped.
"""

from __future__ import annotations

import errno
import ipaddress
import socket
from dataclasses import dataclass

#: Largest datagram read in one call (MAVLink frames are <= 280 bytes).
MAX_DATAGRAM = 65535


class LinkError(ValueError):
    """A connection string that cannot be used."""


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection string."""

    scheme: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.scheme}:{self.host}:{self.port}"


def parse(url: str) -> Endpoint:
    """Parse ``scheme:host:port`` (schemes: udpout, udpin, udp, tcpin, tcp)."""
    parts = url.split(":")
    if len(parts) != 3 or parts[0] not in ("udpout", "udpin", "udp", "tcpin", "tcp"):
        raise LinkError(
            f"bad connection string {url!r}: expected udpout:|udpin:|udp:|tcpin:|tcp:HOST:PORT"
        )
    scheme, host, port_text = parts
    try:
        port = int(port_text)
    except ValueError:
        raise LinkError(f"bad port in {url!r}: {port_text!r} is not an integer") from None
    if not 0 <= port <= 65535:
        raise LinkError(f"bad port in {url!r}: {port} is outside 0..65535")
    return Endpoint("udpin" if scheme == "udp" else scheme, host or "127.0.0.1", port)


def _loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


class Link:
    """A bidirectional byte-datagram link; ``sockets()`` feeds select()."""

    name = "link"

    def sockets(self) -> list[socket.socket]:
        raise NotImplementedError

    def receive(self, sock: socket.socket) -> bytes:
        """Bytes readable from ``sock`` now (b"" when nothing)."""
        raise NotImplementedError

    def send(self, data: bytes) -> None:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError

    def close(self) -> None:
        for s in self.sockets():
            s.close()


class UdpLink(Link):
    """A UDP socket bound locally; sends to the first peer heard (PX4: later peers are not
    answered, though what they send is read), else to ``remote``."""

    def __init__(self, bind: tuple[str, int], remote: tuple[str, int] | None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        try:
            self.sock.bind(bind)
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"cannot bind UDP {bind[0]}:{bind[1]}: {exc.strerror}") from None
        self.remote = remote
        self.peer: tuple[str, int] | None = None

    @property
    def local_port(self) -> int:
        """The bound port (useful when bound to port 0)."""
        return self.sock.getsockname()[1]

    def sockets(self) -> list[socket.socket]:
        return [self.sock]

    def receive(self, sock: socket.socket) -> bytes:
        try:
            data, addr = sock.recvfrom(MAX_DATAGRAM)
        except OSError:
            return b""
        if self.peer is None:
            self.peer = addr[:2]
        return data

    def send(self, data: bytes) -> None:
        target = self.peer or self.remote
        if target is None:
            return
        try:
            self.sock.sendto(data, target)
        except OSError:
            # ECONNREFUSED from an absent listener, a full buffer: the datagram is dropped.
            pass

    def describe(self) -> str:
        host, port = self.sock.getsockname()[:2]
        to = f"->{self.remote[0]}:{self.remote[1]}" if self.remote else ""
        return f"udp:{host}:{port}{to}"


class TcpServerLink(Link):
    """A listening TCP socket; accepted clients share the traffic."""

    def __init__(self, bind: tuple[str, int]) -> None:
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.listener.bind(bind)
        except OSError as exc:
            self.listener.close()
            raise LinkError(f"cannot listen on TCP {bind[0]}:{bind[1]}: {exc.strerror}") from None
        self.listener.listen(4)
        self.listener.setblocking(False)
        self.clients: list[socket.socket] = []

    def sockets(self) -> list[socket.socket]:
        return [self.listener, *self.clients]

    def receive(self, sock: socket.socket) -> bytes:
        if sock is self.listener:
            try:
                client, _ = sock.accept()
            except OSError:
                return b""
            client.setblocking(False)
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.clients.append(client)
            return b""
        data = _read_stream(sock)
        if data is None:
            self._drop(sock)
        return data or b""

    def _drop(self, sock: socket.socket) -> None:
        if sock in self.clients:
            self.clients.remove(sock)
        sock.close()

    def send(self, data: bytes) -> None:
        for client in list(self.clients):
            try:
                client.sendall(data)
            except BlockingIOError:
                pass
            except OSError:
                self._drop(client)

    def describe(self) -> str:
        host, port = self.listener.getsockname()[:2]
        return f"tcpin:{host}:{port}"


class TcpClientLink(Link):
    """An outgoing TCP connection, re-tried on every send while it is down."""

    def __init__(self, remote: tuple[str, int]) -> None:
        self.remote = remote
        self.sock: socket.socket | None = None

    def _connect(self) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setblocking(False)
        err = sock.connect_ex(self.remote)
        if err not in (0, errno.EINPROGRESS):
            sock.close()
            return
        self.sock = sock

    def sockets(self) -> list[socket.socket]:
        return [] if self.sock is None else [self.sock]

    def receive(self, sock: socket.socket) -> bytes:
        data = _read_stream(sock)
        if data is None:
            sock.close()
            self.sock = None
        return data or b""

    def send(self, data: bytes) -> None:
        if self.sock is None:
            self._connect()
        if self.sock is None:
            return
        try:
            self.sock.sendall(data)
        except BlockingIOError:
            pass
        except OSError:
            self.sock.close()
            self.sock = None

    def describe(self) -> str:
        return f"tcp:{self.remote[0]}:{self.remote[1]}"


def _read_stream(sock: socket.socket) -> bytes | None:
    """Bytes available on a TCP socket (b"" when none yet), None once the peer is gone."""
    try:
        data = sock.recv(MAX_DATAGRAM)
    except BlockingIOError:
        return b""
    except OSError:
        return None
    return data or None


def open_link(url: str, local_port: int) -> Link:
    """Open the link of ``url``; ``udpout`` binds ``local_port`` (0: any free port)."""
    ep = parse(url)
    if ep.scheme == "udpout":
        bind_host = "127.0.0.1" if _loopback(ep.host) else "0.0.0.0"
        return UdpLink((bind_host, local_port), (ep.host, ep.port))
    if ep.scheme == "udpin":
        return UdpLink((ep.host, ep.port), None)
    if ep.scheme == "tcpin":
        return TcpServerLink((ep.host, ep.port))
    return TcpClientLink((ep.host, ep.port))
