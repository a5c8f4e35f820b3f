"""Encode the protocol's plain-data frames (`messages.py`) into CAN frames and back, driven by
the protocol description (`torobo.dbc`, read with cantools).

This module and the description are the one place that knows the bytes on the wire: to drive
the vendor's joint controllers, write their description (message names and signals as below,
or adapt the tables here) and nothing else changes. What the codec relies on:

- messages NODE_CONTROL, SYNC, COMMAND_TORQUE, COMMAND_POSITION, STATUS, HEARTBEAT;
- STATUS and HEARTBEAT have the attribute `NodeIdOffset` = 1: their frame id is the message's
  id plus the node id (1..127), as CANopen's per-node ids;
- COMMAND_* have a `counter`, a `slots` count and signals `torque_<k>` / `position_<k>` for
  slots k = 0, 1, ...; enumerations (`request`, `state`, `error`) use the names of
  `Request`, `NodeState` and `ErrorCode`.

Encoding and decoding run through `layout.py` (compiled bit positions), which tests hold equal
to cantools' general codec. Scaled integers round to the nearest step, so a value comes back
within half a `resolution()` of what was encoded. Encoding is strict: a value outside a
signal's range raises `ProtocolError` instead of wrapping around.
"""

from __future__ import annotations

from pathlib import Path

import can
import cantools

from torobo.hal.can.errors import ProtocolError
from torobo.hal.can.layout import BitLayout
from torobo.hal.can.messages import (
    CommandSet,
    ErrorCode,
    Frame,
    Heartbeat,
    NodeControl,
    NodeState,
    Request,
    Status,
    Sync,
)
from torobo.hal.robot import CommandMode

DEFAULT_DESCRIPTION = Path(__file__).with_name("torobo.dbc")

_MESSAGES = ("NODE_CONTROL", "SYNC", "COMMAND_TORQUE", "COMMAND_POSITION", "STATUS", "HEARTBEAT")
_COMMAND = {
    CommandMode.TORQUE: ("COMMAND_TORQUE", "torque"),
    CommandMode.POSITION: ("COMMAND_POSITION", "position"),
}
_MAX_NODE = 127


class Codec:
    """Frames to bytes and back, as the description says.

    Args:
        description: a DBC file with the messages listed in the module docstring.
    """

    def __init__(self, description: str | Path = DEFAULT_DESCRIPTION) -> None:
        self.description = Path(description)
        try:
            db = cantools.database.load_file(str(self.description), strict=True)
        except (OSError, cantools.database.UnsupportedDatabaseFormatError) as exc:
            raise ProtocolError(
                f"{self.description}: cannot read the protocol description: {exc}"
            ) from None
        names = {m.name for m in db.messages}
        missing = [n for n in _MESSAGES if n not in names]
        if missing:
            raise ProtocolError(f"{self.description}: no message {', '.join(missing)}")
        self._db = db
        self._msg = {n: db.get_message_by_name(n) for n in _MESSAGES}
        self._layout = {n: BitLayout.compile(m) for n, m in self._msg.items()}  # fast path
        for name in ("STATUS", "HEARTBEAT"):
            if self._node_offset(self._msg[name]) != 1:
                raise ProtocolError(
                    f"{self.description}: {name} needs attribute NodeIdOffset 1 (id + node id)"
                )
        self._enum_raw = {
            (msg, sig): self._choices(msg, sig, enum)
            for msg, sig, enum in (
                ("NODE_CONTROL", "request", Request),
                ("STATUS", "state", NodeState),
                ("STATUS", "error", ErrorCode),
                ("HEARTBEAT", "state", NodeState),
                ("HEARTBEAT", "error", ErrorCode),
            )
        }
        self._raw_enum = {
            key: {v: k for k, v in table.items()} for key, table in self._enum_raw.items()
        }
        slot_counts = {
            mode: sum(1 for s in self._msg[msg].signals if s.name.startswith(f"{sig}_"))
            for mode, (msg, sig) in _COMMAND.items()
        }
        if len(set(slot_counts.values())) != 1 or not min(slot_counts.values()):
            raise ProtocolError(f"{self.description}: COMMAND_* frames need equal slot counts")
        self.max_slots: int = slot_counts[CommandMode.TORQUE]
        """Most joints one command frame (one bus) can carry."""
        counters = {m.get_signal_by_name("counter").length for m in self._msg.values()}
        if len(counters) != 1:
            raise ProtocolError(f"{self.description}: every counter must have the same width")
        self.counter_modulus: int = 2 ** counters.pop()
        """Counters roll over at this value."""
        # frame id -> (message, node): one table for fixed ids and per-node ids alike.
        self._by_id: dict[int, tuple[cantools.database.Message, int]] = {}
        for m in db.messages:
            if m.name not in _MESSAGES:
                continue
            if self._node_offset(m):
                for node in range(1, _MAX_NODE + 1):
                    self._by_id[m.frame_id + node] = (m, node)
            else:
                self._by_id[m.frame_id] = (m, 0)

    # -- description facts (bandwidth, ranges, resolutions) --------------------------------
    def payload_bytes(self, message: str) -> int:
        """Data length of `message` in bytes."""
        return self._msg[message].length

    def resolution(self, message: str, signal: str) -> float:
        """Smallest step of a scaled signal, in its unit (rad, rad/s, N m, s)."""
        return float(self._msg[message].get_signal_by_name(signal).scale)

    def signal_range(self, message: str, signal: str) -> tuple[float, float]:
        """Smallest and largest value the signal carries, in its unit."""
        s = self._msg[message].get_signal_by_name(signal)
        return float(s.minimum), float(s.maximum)

    def command_range(self, mode: CommandMode) -> tuple[float, float]:
        """What a command slot carries in `mode` (N m or rad)."""
        msg, sig = _COMMAND[mode]
        return self.signal_range(msg, f"{sig}_0")

    def command_resolution(self, mode: CommandMode) -> float:
        """Step of a command slot in `mode` (N m or rad)."""
        msg, sig = _COMMAND[mode]
        return self.resolution(msg, f"{sig}_0")

    def frame_id(self, message: str, node: int = 0) -> int:
        """CAN id of `message` (for STATUS / HEARTBEAT: of node `node`)."""
        m = self._msg[message]
        return m.frame_id + (node if self._node_offset(m) else 0)

    def frame_ids(self, *messages: str) -> frozenset[int]:
        """Every CAN id the named messages use (all nodes for STATUS / HEARTBEAT)."""
        return frozenset(i for i, (m, _) in self._by_id.items() if m.name in messages)

    def counter_delta(self, received: int, expected: int) -> int:
        """How far `received` is ahead of `expected`, in [-modulus/2, modulus/2): 0 is the
        expected frame, negative an old one (stale or repeated), positive a newer one."""
        half = self.counter_modulus // 2
        return (received - expected + half) % self.counter_modulus - half

    # -- encode / decode -------------------------------------------------------------------
    def encode(self, frame: Frame) -> can.Message:
        """The CAN FD frame for `frame`.

        Raises:
            ProtocolError: a value outside its signal's range, or too many slots.
        """
        if isinstance(frame, CommandSet):
            name, sig = _COMMAND[frame.mode]
            n = len(frame.values)
            if n > self.max_slots:
                raise ProtocolError(
                    f"a command frame carries at most {self.max_slots} joints, got {n}"
                )
            data = {"counter": frame.counter, "slots": n}
            for k in range(self.max_slots):
                data[f"{sig}_{k}"] = frame.values[k] if k < n else 0.0
            return self._pack(name, data, 0)
        if isinstance(frame, Status):
            data = {
                "counter": frame.counter,
                "state": self._enum_raw["STATUS", "state"][frame.state],
                "error": self._enum_raw["STATUS", "error"][frame.error],
                "position": frame.position,
                "velocity": frame.velocity,
                "torque": frame.torque,
                "time": frame.time,
            }
            return self._pack("STATUS", data, frame.node)
        if isinstance(frame, Sync):
            return self._pack("SYNC", {"counter": frame.counter, "tick": int(frame.tick)}, 0)
        if isinstance(frame, NodeControl):
            data = {
                "counter": frame.counter,
                "request": self._enum_raw["NODE_CONTROL", "request"][frame.request],
                "node": frame.node,
            }
            return self._pack("NODE_CONTROL", data, 0)
        if isinstance(frame, Heartbeat):
            data = {
                "counter": frame.counter,
                "state": self._enum_raw["HEARTBEAT", "state"][frame.state],
                "error": self._enum_raw["HEARTBEAT", "error"][frame.error],
            }
            return self._pack("HEARTBEAT", data, frame.node)
        raise TypeError(f"not a protocol frame: {frame!r}")

    def decode(self, msg: can.Message) -> Frame | None:
        """The plain-data frame of `msg`; None for frames the protocol does not define
        (other ids, error and remote frames).

        Raises:
            ProtocolError: a frame of the protocol that is too short or carries an
                enumeration value the description does not know (a corrupted frame).
        """
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return None
        entry = self._by_id.get(msg.arbitration_id)
        if entry is None:
            return None
        m, node = entry
        name = m.name
        layout = self._layout[name]
        try:
            if layout is not None:
                d = layout.decode(bytes(msg.data))
            else:
                d = m.decode(bytes(msg.data), decode_choices=False, scaling=True)
        except (ProtocolError, cantools.database.DecodeError) as exc:
            raise ProtocolError(f"{name} frame 0x{msg.arbitration_id:03x}: {exc}") from None
        if name == "STATUS":
            return Status(
                node=node,
                counter=d["counter"],
                state=self._enum(name, "state", d["state"]),
                error=self._enum(name, "error", d["error"]),
                position=d["position"],
                velocity=d["velocity"],
                torque=d["torque"],
                time=d["time"],
            )
        if name in ("COMMAND_TORQUE", "COMMAND_POSITION"):
            mode = CommandMode.TORQUE if name == "COMMAND_TORQUE" else CommandMode.POSITION
            sig = _COMMAND[mode][1]
            n = d["slots"]
            if n > self.max_slots:
                raise ProtocolError(f"{name} frame claims {n} slots, at most {self.max_slots}")
            return CommandSet(mode, tuple(d[f"{sig}_{k}"] for k in range(n)), d["counter"])
        if name == "SYNC":
            return Sync(d["counter"], bool(d["tick"]))
        if name == "HEARTBEAT":
            return Heartbeat(
                node,
                d["counter"],
                self._enum(name, "state", d["state"]),
                self._enum(name, "error", d["error"]),
            )
        return NodeControl(self._enum(name, "request", d["request"]), d["node"], d["counter"])

    # -- helpers ---------------------------------------------------------------------------
    def _pack(self, name: str, data: dict, node: int) -> can.Message:
        m = self._msg[name]
        layout = self._layout[name]
        try:
            if layout is not None:
                payload = layout.encode(data)
            else:
                payload = m.encode(data, scaling=True, strict=True)
        except (ProtocolError, cantools.database.EncodeError, ValueError, KeyError) as exc:
            raise ProtocolError(f"cannot encode {name}: {exc}") from None
        return can.Message(
            arbitration_id=m.frame_id + node,
            data=payload,
            is_extended_id=False,
            is_fd=True,
            bitrate_switch=True,
        )

    def _enum(self, message: str, signal: str, raw: int):
        try:
            return self._raw_enum[message, signal][raw]
        except KeyError:
            raise ProtocolError(f"{message} frame: unknown {signal} value {raw}") from None

    def _choices(self, message: str, signal: str, enum: type) -> dict:
        choices = self._msg[message].get_signal_by_name(signal).choices or {}
        by_name = {str(name): int(raw) for raw, name in choices.items()}
        missing = [e.value for e in enum if e.value not in by_name]
        if missing:
            raise ProtocolError(
                f"{self.description}: {message}.{signal} has no value named {', '.join(missing)}"
            )
        return {e: by_name[e.value] for e in enum}

    @staticmethod
    def _node_offset(message: cantools.database.Message) -> int:
        attr = message.dbc.attributes.get("NodeIdOffset") if message.dbc else None
        return int(attr.value) if attr is not None else 0
