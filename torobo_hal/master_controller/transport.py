"""How packets move between the host and one master controller: UDP (a datagram per packet),
TCP and serial (byte streams, framed by the header and the packet size, resynchronised on a
failed CRC). Knows nothing of what a packet means (`codec.py`).

Host side: `open_link(spec, ...)` connects to a controller. A UDP link is a connected socket:
the kernel passes on only the controller's datagrams. Device side (the virtual controller):
`serve_link(spec, ...)` binds the UDP or TCP port on the configured address, or makes a
pseudo-terminal pair (os.openpty) whose far end is linked at the configured device path, so
that the host opens it with pyserial as it would a USB serial adapter.

A served link serves one host: the first to send (UDP: its address and port; TCP: the first
connection, others are closed at once; serial is point to point). Packets and connections from
anyone else are dropped and counted (`Link.foreign`). A host silent for HOST_RELEASE_S of wall
clock (or whose TCP connection closed) is let go: the next packet starts a new session
(`Link.session`), so that `torobo run` can follow `torobo probe` on the same controllers.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import serial

from torobo.hal.master_controller.errors import LinkError
from torobo.hal.master_controller.protocol import HEADER

_HEADER = bytes(HEADER)
HOST_RELEASE_S = 0.5
"""Device side: a host silent this long [s of wall clock] is no longer the one served."""


@dataclass(frozen=True)
class LinkSpec:
    """Where one controller is: `transport` udp, tcp or serial; `address` and `port` (udp,
    tcp) or `device` and `baud_rate` (serial); `name` for messages."""

    name: str
    transport: str
    address: str = "127.0.0.1"
    port: int = 0
    device: str = ""
    baud_rate: int = 3_000_000

    def __str__(self) -> str:
        if self.transport == "serial":
            return f"{self.name} (serial {self.device} at {self.baud_rate} baud)"
        return f"{self.name} ({self.transport} {self.address}:{self.port})"


def link_specs(section) -> list[LinkSpec]:
    """The link of every controller of a `backend.master_controller` section, in order."""
    return [
        LinkSpec(c.name, section.transport, c.address, c.port, c.device, c.baud_rate)
        for c in section.controllers
    ]


class Framer:
    """Packets of a fixed size out of a byte stream: a packet starts with the header bytes;
    a candidate that fails `check` is given up one byte at a time, so the stream resyncs on the
    next header after a truncated or corrupted packet.

    Args:
        size: bytes of one packet.
        check: whether a candidate is a whole packet (its CRC matches).
    """

    def __init__(self, size: int, check: Callable[[bytes], bool]) -> None:
        self.size = size
        self._check = check
        self._buffer = bytearray()
        self.rejected = 0  # candidates that failed the check

    def push(self, data: bytes) -> None:
        self._buffer += data

    def pop(self) -> bytes | None:
        """The next whole packet, or None until more bytes come."""
        buf = self._buffer
        while True:
            start = buf.find(_HEADER)
            if start < 0:
                del buf[: max(0, len(buf) - 1)]  # keep a last byte that may begin a header
                return None
            del buf[:start]
            if len(buf) < self.size:
                return None
            candidate = bytes(buf[: self.size])
            if self._check(candidate):
                del buf[: self.size]
                return candidate
            self.rejected += 1
            del buf[:1]


class Link:
    """One connection to a controller (host side) or to the host (device side)."""

    spec: LinkSpec

    @property
    def session(self) -> int:
        """Device side: the session of the host served; it changes when a new host is served."""
        return 0

    @property
    def foreign(self) -> int:
        """Device side: packets (UDP) and connections (TCP) from other hosts, refused."""
        return 0

    def send(self, data: bytes) -> None:
        """Send one packet.

        Raises:
            LinkError: the link is closed or broken.
        """
        raise NotImplementedError

    def recv(self, timeout: float) -> bytes | None:
        """The next packet (a datagram, or a framed packet of a stream), waiting up to
        `timeout` s; None if none came. A datagram is returned as it came, whatever its size.

        Raises:
            LinkError: the link is closed or broken.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the link; safe to call more than once."""


class _Served:
    """Device side: the one host a link serves, and who else tried."""

    def __init__(self) -> None:
        self.peer: object = None
        self.heard = -float("inf")  # wall time of its last packet [s]
        self.session = 0
        self.foreign = 0

    def admit(self, peer: object) -> bool:
        """Whether a packet (or connection) from `peer` is the served host's: the first, or
        any after the host was silent for HOST_RELEASE_S, starts a new session."""
        now = time.perf_counter()
        if self.peer is None or now - self.heard > HOST_RELEASE_S:
            self.peer, self.session = peer, self.session + 1
        elif peer != self.peer:
            self.foreign += 1
            return False
        self.heard = now
        return True

    def release(self) -> None:
        """The host went away (its connection closed)."""
        self.peer = None


class _Datagrams(Link):
    """A UDP socket: host side connected to the controller (`served` None), device side
    bound, serving the host `served` admits."""

    def __init__(self, spec: LinkSpec, sock: socket.socket, peer, served=None) -> None:
        self.spec, self._sock, self._peer = spec, sock, peer
        self._served: _Served | None = served

    @property
    def session(self) -> int:
        return self._served.session if self._served else 0

    @property
    def foreign(self) -> int:
        return self._served.foreign if self._served else 0

    def send(self, data: bytes) -> None:
        if self._peer is None:
            return  # device side before the host spoke: nobody to answer
        try:
            self._sock.sendto(data, self._peer)
        except OSError as exc:
            raise LinkError(f"{self.spec}: send failed: {exc}") from None

    def recv(self, timeout: float) -> bytes | None:
        deadline = time.perf_counter() + max(timeout, 0.0)
        while True:
            try:
                left = max(deadline - time.perf_counter(), 0.0)
                ready, _, _ = select.select([self._sock], [], [], left)
                if not ready:
                    return None
                data, peer = self._sock.recvfrom(65536)
            except (OSError, ValueError) as exc:
                raise LinkError(f"{self.spec}: receive failed: {exc}") from None
            if self._served is None:
                return data
            if self._served.admit(peer):
                self._peer = peer  # answer the host served
                return data

    def close(self) -> None:
        self._sock.close()


class _Stream(Link):
    """A byte stream (a TCP socket or a serial line) with a framer."""

    def __init__(self, spec: LinkSpec, framer: Framer) -> None:
        self.spec, self.framer = spec, framer

    def recv(self, timeout: float) -> bytes | None:
        deadline = time.perf_counter() + max(timeout, 0.0)
        while True:
            packet = self.framer.pop()
            if packet is not None:
                return packet
            left = deadline - time.perf_counter()
            chunk = self._read(max(left, 0.0))
            if chunk:
                self.framer.push(chunk)
            elif left <= 0:
                return None

    def _read(self, timeout: float) -> bytes:
        raise NotImplementedError


class _TcpClient(_Stream):
    def __init__(self, spec: LinkSpec, framer: Framer, timeout: float) -> None:
        super().__init__(spec, framer)
        try:
            self._sock = socket.create_connection((spec.address, spec.port), timeout=timeout)
        except OSError as exc:
            raise LinkError(f"cannot connect to {spec}: {exc}") from None
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def send(self, data: bytes) -> None:
        try:
            self._sock.sendall(data)
        except OSError as exc:
            raise LinkError(f"{self.spec}: send failed: {exc}") from None

    def _read(self, timeout: float) -> bytes:
        try:
            ready, _, _ = select.select([self._sock], [], [], timeout)
            if not ready:
                return b""
            data = self._sock.recv(65536)
        except (OSError, ValueError) as exc:
            raise LinkError(f"{self.spec}: receive failed: {exc}") from None
        if not data:
            raise LinkError(f"{self.spec}: the controller closed the connection")
        return data

    def close(self) -> None:
        self._sock.close()


class _TcpServer(_Stream):
    """Device side: one host, the first connection; another is closed at once while that
    host is served."""

    def __init__(self, spec: LinkSpec, framer: Framer) -> None:
        super().__init__(spec, framer)
        self._listener = socket.create_server((spec.address, spec.port))
        self.spec = LinkSpec(spec.name, "tcp", spec.address, self._listener.getsockname()[1])
        self._sock: socket.socket | None = None
        self._served = _Served()

    @property
    def session(self) -> int:
        return self._served.session

    @property
    def foreign(self) -> int:
        return self._served.foreign

    def send(self, data: bytes) -> None:
        if self._sock is None:
            return
        try:
            self._sock.sendall(data)
        except OSError:
            self._drop()

    def _read(self, timeout: float) -> bytes:
        watched = [self._listener] + ([self._sock] if self._sock else [])
        try:
            ready, _, _ = select.select(watched, [], [], timeout)
        except (OSError, ValueError):
            return b""
        # the served connection first: a host that closed it is let go before the next
        # connection is looked at
        if self._sock is not None and self._sock in ready:
            try:
                data = self._sock.recv(65536)
            except OSError:
                data = b""
            if not data:
                self._drop()
            else:
                self._served.admit(self._sock)
            return data
        if self._listener in ready:
            conn, _ = self._listener.accept()
            if self._served.admit(conn):
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._close_connection()
                self._sock = conn
            else:
                conn.close()
        return b""

    def _drop(self) -> None:
        self._close_connection()
        self._served.release()

    def _close_connection(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
            self.framer = Framer(self.framer.size, self.framer._check)

    def close(self) -> None:
        self._drop()
        self._listener.close()


class _SerialClient(_Stream):
    def __init__(self, spec: LinkSpec, framer: Framer) -> None:
        super().__init__(spec, framer)
        try:
            self._port = serial.Serial(spec.device, spec.baud_rate, timeout=0)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkError(f"cannot open {spec}: {exc}") from None

    def send(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"{self.spec}: write failed: {exc}") from None

    def _read(self, timeout: float) -> bytes:
        try:
            ready, _, _ = select.select([self._port.fileno()], [], [], timeout)
            if not ready:
                return b""
            return self._port.read(self._port.in_waiting or 1)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"{self.spec}: read failed: {exc}") from None

    def close(self) -> None:
        self._port.close()


class _PtyServer(_Stream):
    """Device side of a serial line: the master end of a pseudo-terminal pair, its slave end
    (raw mode) linked at `spec.device`. Only such a link is ever removed there (this one at
    close, or one left by a device that did not close): any other file at that path, a real
    serial port or a user's file, is refused, never replaced."""

    def __init__(self, spec: LinkSpec, framer: Framer) -> None:
        super().__init__(spec, framer)
        self._link = Path(spec.device)
        if self._link.is_symlink() and _pty_link(self._link):
            self._link.unlink()  # left by an earlier device: a link to a pseudo-terminal
        elif os.path.lexists(self._link):
            raise LinkError(
                f"cannot serve {spec}: {spec.device} exists and is not a pseudo-terminal link "
                "a device made; the virtual controller does not replace it: give its `device:` "
                "a free path"
            )
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self._tty = os.ttyname(self._slave)
        try:
            self._link.symlink_to(self._tty)
        except BaseException:
            self._close_fds()
            raise
        self._served = _Served()  # point to point: the line is the host

    @property
    def session(self) -> int:
        return self._served.session

    def send(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                view = view[os.write(self._master, view) :]
            except BlockingIOError:
                select.select([], [self._master], [], 0.1)
            except OSError:
                return

    def _read(self, timeout: float) -> bytes:
        try:
            ready, _, _ = select.select([self._master], [], [], timeout)
            data = os.read(self._master, 65536) if ready else b""
        except (BlockingIOError, OSError, ValueError):
            return b""
        if data:
            self._served.admit(self._link)
        return data

    def close(self) -> None:
        with contextlib.suppress(OSError):  # only our own link: not one put there since
            if os.readlink(self._link) == self._tty:
                self._link.unlink()
        self._close_fds()

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)


def _pty_link(path: Path) -> bool:
    """Whether `path` (a symlink) points into /dev/pts, where pseudo-terminals live."""
    return os.path.dirname(os.readlink(path)) == "/dev/pts"


def open_link(
    spec: LinkSpec, size: int, check: Callable[[bytes], bool], timeout: float = 2.0
) -> Link:
    """Connect the host to a controller; `size` and `check` frame the status packets.

    Raises:
        LinkError: the controller cannot be reached (TCP refused, serial device missing).
    """
    if spec.transport == "udp":
        try:
            sock = socket.socket(_family(spec.address), socket.SOCK_DGRAM)
            sock.connect((spec.address, spec.port))
        except OSError as exc:
            raise LinkError(f"cannot open {spec}: {exc}") from None
        return _Datagrams(spec, sock, (spec.address, spec.port))
    if spec.transport == "tcp":
        return _TcpClient(spec, Framer(size, check), timeout)
    return _SerialClient(spec, Framer(size, check))


def serve_link(spec: LinkSpec, size: int, check: Callable[[bytes], bool]) -> Link:
    """The device's end of a controller's link; `size` and `check` frame the command packets.
    Port 0 picks a free port (the served link's `spec.port` tells which).

    Raises:
        LinkError: the port is taken or the device path cannot be linked.
    """
    try:
        if spec.transport == "udp":
            sock = socket.socket(_family(spec.address), socket.SOCK_DGRAM)
            sock.bind((spec.address, spec.port))
            bound = LinkSpec(spec.name, "udp", spec.address, sock.getsockname()[1])
            return _Datagrams(bound, sock, None, _Served())
        if spec.transport == "tcp":
            return _TcpServer(spec, Framer(size, check))
        return _PtyServer(spec, Framer(size, check))
    except OSError as exc:
        raise LinkError(f"cannot serve {spec}: {exc}") from None


def _family(address: str) -> int:
    return socket.AF_INET6 if ":" in address else socket.AF_INET
