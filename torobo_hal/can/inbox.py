"""The frames that come in on the buses, sorted: this host's own echoes, a second sender,
error frames, frames that do not decode, and the statuses and heartbeats of the nodes."""

from __future__ import annotations

from collections import deque

import can

from torobo.hal.can.bus_map import BusMap
from torobo.hal.can.codec import Codec
from torobo.hal.can.errors import BusError, ProtocolError
from torobo.hal.can.messages import Heartbeat, Status
from torobo.hal.can.stats import CanStats
from torobo.hal.can.transport import Transport

CAN_ERR_BUSOFF = 0x40  # error class bit of a bus-off error frame (linux/can/error.h)

Problem = tuple[str | None, str]  # (joint or None, what happened in plain words)


class Inbox:
    """Receives and sorts the frames of every bus; counts bus errors and foreign frames in
    `stats` and says what went wrong in `problems`.

    An interface may echo this host's own frames (udp_multicast): the frames sent lately are
    remembered per bus (`sent`), and any other frame with a host's id comes from a second
    sender.

    Args:
        bus_map: the arrangement of joints on the buses.
        codec: the protocol codec.
        stats: the backend's counters, updated in place.
    """

    def __init__(self, bus_map: BusMap, codec: Codec, stats: CanStats) -> None:
        self._map = bus_map
        self._codec = codec
        self._stats = stats
        self._sent: list[deque[tuple[int, bytes]]] = [
            deque(maxlen=64) for _ in range(bus_map.n_buses)
        ]  # per bus: (id, data) of the frames sent lately

    def sent(self, b: int, msg: can.Message) -> None:
        """Remember a frame this host puts on bus `b`, to know its echo."""
        self._sent[b].append((msg.arbitration_id, bytes(msg.data)))

    def recv(
        self, transport: Transport, b: int, timeout: float, problems: list[Problem]
    ) -> can.Message | None:
        """The next frame of bus `b` within `timeout` s; None if none came or the bus
        cannot be read (a problem)."""
        try:
            return transport.recv(b, timeout)
        except BusError as exc:
            self._stats.bus_errors[b] += 1
            problems.append((None, f"{exc}: {self._map.advice()}"))
            return None

    def sort(
        self, b: int, msg: can.Message, problems: list[Problem]
    ) -> tuple[int, Status | Heartbeat] | None:
        """(joint, frame) of a status or heartbeat of a configured node on bus `b`; None for
        anything else (counted, and a problem if it is one)."""
        if msg.is_error_frame:
            self._stats.bus_errors[b] += 1
            if msg.arbitration_id & CAN_ERR_BUSOFF:
                problems.append((None, f"{self._map.spec(b)} is bus-off: {self._map.advice()}"))
            return None
        if msg.arbitration_id in self._map.host_ids and not msg.is_extended_id:
            own = (msg.arbitration_id, bytes(msg.data))
            if own in self._sent[b]:
                self._sent[b].remove(own)  # our own frame, echoed by the interface
            else:
                self._stats.foreign[b] += 1
                problems.append(
                    (
                        None,
                        f"{self._map.spec(b)} carries a frame with the host's id "
                        f"0x{msg.arbitration_id:03x} that this host did not send: a second "
                        "host (or a replayed frame) on the bus; stop it before clear_fault()",
                    )
                )
            return None
        try:
            frame = self._codec.decode(msg)
        except ProtocolError as exc:
            j = self._map.joint_of_id(b, msg.arbitration_id)
            name = self._map.names[j] if j is not None else None
            problems.append((name, f"a frame on {self._map.spec(b)} does not decode ({exc})"))
            return None
        if isinstance(frame, Status | Heartbeat):
            return self._of_node(b, frame)
        return None

    def heartbeat(self, b: int, msg: can.Message) -> tuple[int, Heartbeat] | None:
        """(joint, heartbeat) if `msg` is a configured node's heartbeat; anything else is
        passed over in silence (while connecting, before the host has sent a frame)."""
        if msg.is_error_frame:
            return None
        try:
            frame = self._codec.decode(msg)
        except ProtocolError:
            return None
        if not isinstance(frame, Heartbeat):
            return None
        found = self._of_node(b, frame)
        return None if found is None else (found[0], frame)

    def _of_node(self, b: int, frame: Status | Heartbeat) -> tuple[int, Status | Heartbeat] | None:
        j = self._map.joint_at(b, frame.node)
        if j is None:
            self._stats.foreign[b] += 1
            return None
        return j, frame
