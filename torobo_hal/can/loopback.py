"""`udp_loopback`: a python-can bus between processes of this machine that never leaves it.

Every participant of a bus (host, virtual device, a passive listener) binds its own UDP
socket on 127.0.0.1 and registers its port as a file in the bus's folder
(`<tempdir>/torobo-can-<uid>/<channel>/<port>`, holding its process id). A frame sent goes
as one datagram to every other registered port, as every node of a CAN bus sees every frame;
a sender does not receive its own frames (python-can's and SocketCAN's default). Nothing is
sent to any address but 127.0.0.1: no multicast, no broker, no other host.

- Joining: a participant registers, reads the folder and sends an empty datagram to every
  port in it; a participant that receives a datagram from a port it does not know reads the
  folder again. Registrations of processes that no longer run are removed when read.
- Loss: a datagram is lost only when a receiver's socket buffer is full (about 200 kB on
  Linux: hundreds of frames), as a CAN controller's receive buffer overflows; counted in
  `dropped` by the sender when the kernel says so.
- Wire format, little-endian: timestamp f64 [s], arbitration id u32, flags u8 (extended,
  remote, error, fd, brs, esi), dlc u8, data length u8, then the data (0..64 bytes). A datagram that
  does not fit the format is dropped and counted in `bad_datagrams`.

Registered with python-can as the interface `udp_loopback` (pyproject's `can.interface`
entry point): `can.Bus(interface="udp_loopback", channel="arm")`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import socket
import struct
import tempfile
import time
from pathlib import Path

import can

HOST = "127.0.0.1"
_HEADER = struct.Struct("<dIBBB")
_FLAGS = ("is_extended_id", "is_remote_frame", "is_error_frame", "is_fd", "bitrate_switch",
          "error_state_indicator")  # fmt: skip
MAX_DATA = 64


def default_folder() -> Path:
    """Where the buses' registrations live: private to this user."""
    return Path(tempfile.gettempdir()) / f"torobo-can-{os.getuid()}"


def encode(msg: can.Message) -> bytes:
    """One frame as a datagram."""
    flags = sum(1 << i for i, f in enumerate(_FLAGS) if getattr(msg, f))
    data = bytes(msg.data)
    stamp = msg.timestamp or time.time()
    return _HEADER.pack(stamp, msg.arbitration_id, flags, msg.dlc, len(data)) + data


def decode(datagram: bytes, channel: str) -> can.Message | None:
    """The frame in a datagram, or None when it does not fit the format."""
    if len(datagram) < _HEADER.size:
        return None
    timestamp, arbitration_id, flags, dlc, length = _HEADER.unpack_from(datagram)
    data = datagram[_HEADER.size :]
    if length != len(data) or length > MAX_DATA or flags >> len(_FLAGS):
        return None
    bits = {f: bool(flags >> i & 1) for i, f in enumerate(_FLAGS)}
    id_bits = 29 if bits["is_extended_id"] else 11
    if arbitration_id >> id_bits or (not bits["is_fd"] and max(length, dlc) > 8) or dlc > MAX_DATA:
        return None
    return can.Message(
        timestamp=timestamp,
        arbitration_id=arbitration_id,
        data=data,
        dlc=dlc,
        channel=channel,
        **bits,
    )


class LoopbackBus(can.BusABC):
    """One participant of the loopback bus `channel` (a name: letters, digits, `_`, `-`, `.`).

    Args:
        channel: the bus's name; participants with the same name share the bus.
        fd: CAN FD frames (up to 64 data bytes); otherwise classic frames only.
        folder: where buses register (default `default_folder()`; tests may isolate).
    """

    def __init__(
        self,
        channel: str,
        *,
        fd: bool = True,
        folder: str | Path | None = None,
        can_filters: can.typechecking.CanFilters | None = None,
        **kwargs: object,
    ) -> None:
        name = str(channel)
        if not name or name.startswith(".") or not all(c.isalnum() or c in "_-." for c in name):
            raise ValueError(f"channel {name!r}: use letters, digits, `_`, `-` and `.`")
        self.channel_info = f"udp_loopback {name}"
        self._name = name
        self._fd = fd
        self._folder = Path(folder) if folder is not None else default_folder()
        self._dir = self._folder / name
        self.dropped = 0
        self.bad_datagrams = 0
        self._peers: set[int] = set()
        self._scanned: int | None = None  # the folder's mtime at the last read
        self._dir.mkdir(parents=True, exist_ok=True, mode=0o700)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.bind((HOST, 0))
            self._socket.setblocking(False)
            self._port = self._socket.getsockname()[1]
            self._entry = self._dir / str(self._port)
            tmp = self._dir / f".{self._port}.tmp"
            tmp.write_text(str(os.getpid()))
            tmp.replace(self._entry)
            self._scan()
            for port in self._peers:
                self._sendto(b"", port)  # hello: read the folder again
        except BaseException:
            self._socket.close()
            raise
        super().__init__(channel=name, can_filters=can_filters, **kwargs)

    @property
    def protocol(self) -> can.CanProtocol:
        return can.CanProtocol.CAN_FD if self._fd else can.CanProtocol.CAN_20

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Put a frame on the bus: a datagram to every other participant."""
        if msg.is_fd and not self._fd:
            raise can.CanOperationError(f"{self.channel_info}: a CAN FD frame on a classic bus")
        if len(msg.data) > MAX_DATA:
            raise can.CanOperationError(f"{self.channel_info}: {len(msg.data)} data bytes")
        if self._socket.fileno() < 0:
            raise can.CanOperationError(f"{self.channel_info} is shut down")
        self._rescan_if_changed()
        datagram = encode(msg)
        for port in tuple(self._peers):
            self._sendto(datagram, port)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                ready, _, _ = select.select([self._socket], [], [], wait)
            except (OSError, ValueError) as exc:  # closed meanwhile
                raise can.CanOperationError(f"{self.channel_info} cannot be read: {exc}") from None
            if not ready:
                return None, False
            try:
                datagram, (_, port) = self._socket.recvfrom(_HEADER.size + MAX_DATA + 1)
            except BlockingIOError:
                continue
            except OSError as exc:
                raise can.CanOperationError(f"{self.channel_info} cannot be read: {exc}") from None
            if port not in self._peers:
                self._scan()  # a participant that joined
            if not datagram:
                continue  # a hello
            msg = decode(datagram, self._name)
            if msg is None or (msg.is_fd and not self._fd):
                self.bad_datagrams += 1
                continue
            return msg, False

    def fileno(self) -> int:
        return self._socket.fileno()

    def shutdown(self) -> None:
        """Leave the bus: unregister and close. Safe to call twice."""
        if self._is_shutdown:
            return
        with contextlib.suppress(FileNotFoundError):
            self._entry.unlink()
        self._socket.close()
        super().shutdown()

    # -- participants ----------------------------------------------------------------------
    def _sendto(self, datagram: bytes, port: int) -> None:
        try:
            self._socket.sendto(datagram, (HOST, port))
        except (BlockingIOError, ConnectionRefusedError):
            self.dropped += 1  # its buffer is full, or it has gone
        except OSError as exc:
            if exc.errno not in (errno.ENOBUFS, errno.EAGAIN):
                raise can.CanOperationError(f"{self.channel_info}: {exc}") from None
            self.dropped += 1

    def _rescan_if_changed(self) -> None:
        try:
            changed = self._dir.stat().st_mtime_ns != self._scanned
        except FileNotFoundError:
            changed = True
        if changed:
            self._scan()

    def _scan(self) -> None:
        """Read the folder: every live participant's port but our own. A registration is
        removed only when it is one (a port's name holding a process id) of a process that
        has ended; any other file is left alone."""
        self._dir.mkdir(parents=True, exist_ok=True, mode=0o700)
        self._scanned = self._dir.stat().st_mtime_ns
        peers = set()
        for entry in self._dir.iterdir():
            if not entry.name.isdigit() or entry == self._entry:
                continue
            try:
                pid = int(entry.read_text())
            except (OSError, ValueError):
                continue
            if pid <= 0:
                continue  # not a registration: registrations are written whole, with our pid
            if _alive(pid):
                peers.add(int(entry.name))
            else:
                with contextlib.suppress(FileNotFoundError):
                    entry.unlink()
        self._peers = peers


def _alive(pid: int) -> bool:
    """Whether process `pid` (> 0) runs."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
