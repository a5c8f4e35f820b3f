"""Packets to bytes and back, compiled from the protocol's tables (`protocol.py`).

One `struct` layout per direction and controller size (the packets carry every joint of the
controller). Values convert at this edge: SI inside (rad, rad/s, N m), the wire's degrees and
per-degree gains outside. Decoding checks, in this order, the length (a truncated packet),
the header bytes and the CRC, and raises `PacketError` naming which failed.
"""

from __future__ import annotations

import struct

from torobo.hal.master_controller.crc import Crc16
from torobo.hal.master_controller.errors import PacketError
from torobo.hal.master_controller.messages import (
    ArmOrder,
    CommandPacket,
    JointCommand,
    JointOrder,
    JointStatus,
    StatusPacket,
)
from torobo.hal.master_controller.protocol import (
    ARM_ORDERS,
    COMMAND_JOINT,
    COMMAND_PREAMBLE,
    CRC_FIELD,
    HEADER,
    JOINT_ORDERS,
    STATUS_JOINT,
    STATUS_PREAMBLE,
    UNIT_SI,
    UNVERIFIED,
    Field,
    Unverified,
)

STRUCT_CODE = {"u8": "B", "u16": "H", "u32": "I", "u64": "Q", "f32": "f"}


def layout(fields: tuple[Field, ...]) -> str:
    """The struct codes of `fields`, in order (no byte-order prefix)."""
    return "".join(STRUCT_CODE[f.type] for f in fields)


def _scales(units: tuple[str, ...]) -> tuple[float, ...]:
    """SI value of one wire unit for each of the four values (1 where unused)."""
    return tuple(UNIT_SI[u] for u in units) + (1.0,) * (4 - len(units))


_ORDER_SCALE = {JointOrder(o.code): _scales(o.units) for o in JOINT_ORDERS}
_ARM_SCALE = {ArmOrder(o.code): _scales(o.units) for o in ARM_ORDERS}
_STATUS_SCALE = tuple(UNIT_SI[f.unit] for f in STATUS_JOINT)
_JOINT_ORDER = {int(o): o for o in JointOrder}
_ARM_ORDER = {int(o): o for o in ArmOrder}


class PacketCodec:
    """The packets of one controller of `n_joints` joints.

    Args:
        n_joints: joints the controller owns (every packet carries all of them).
        wire: the unverified wire details (byte order, CRC).
    """

    def __init__(self, n_joints: int, wire: Unverified = UNVERIFIED) -> None:
        self.n_joints = n_joints
        self.wire = wire
        self.crc = Crc16(wire.crc)
        order = wire.byte_order
        self._command = struct.Struct(
            order + layout(COMMAND_PREAMBLE) + layout(COMMAND_JOINT) * n_joints
        )
        self._status = struct.Struct(
            order + layout(STATUS_PREAMBLE) + layout(STATUS_JOINT) * n_joints
        )
        self._crc = struct.Struct(order + layout((CRC_FIELD,)))
        self.command_size = self._command.size + self._crc.size
        """Bytes of a command packet (host to controller)."""
        self.status_size = self._status.size + self._crc.size
        """Bytes of a status packet (controller to host)."""

    # -- host to controller ----------------------------------------------------------------
    def encode_command(self, packet: CommandPacket) -> bytes:
        """The bytes of `packet`, CRC appended.

        Raises:
            PacketError: not one entry per joint, or a value the wire cannot carry.
        """
        if len(packet.joints) != self.n_joints:
            raise PacketError(
                "content",
                f"a command packet needs {self.n_joints} joint entries, got {len(packet.joints)}",
            )
        arm = _wire(packet.arm_values, _ARM_SCALE[packet.arm_order])
        flat: list = [*HEADER, packet.timestamp, int(packet.arm_order)]
        for i, j in enumerate(packet.joints):
            values = arm if i == 0 and packet.arm_order is not ArmOrder.NONE else j.values
            if i == 0 and packet.arm_order is not ArmOrder.NONE and j.order is not JointOrder.NONE:
                raise PacketError("content", "an arm order needs the first joint entry free")
            scaled = values if values is arm else _wire(j.values, _ORDER_SCALE[j.order])
            flat += [i, int(j.order), *scaled]
        return self._seal(self._command, flat)

    def decode_command(self, data: bytes) -> CommandPacket:
        """The packet in `data`.

        Raises:
            PacketError: truncated or too long, a wrong header or CRC, an unknown code, or a
                joint id out of place.
        """
        flat = self._open(self._command, data, "command")
        timestamp, arm_code = flat[2], flat[3]
        arm_order = _ARM_ORDER.get(arm_code)
        if arm_order is None:
            raise PacketError("content", f"unknown arm order 0x{arm_code:02X}")
        joints: list[JointCommand] = []
        arm_values: tuple[float, ...] = (0.0,) * 4
        step = len(COMMAND_JOINT)
        for i in range(self.n_joints):
            jid, code, *raw = flat[4 + i * step : 4 + (i + 1) * step]
            if jid != i:
                raise PacketError("content", f"joint entry {i} carries id {jid}")
            order = _JOINT_ORDER.get(code)
            if order is None:
                raise PacketError("content", f"joint {i}: unknown command code 0x{code:02X}")
            if i == 0 and arm_order is not ArmOrder.NONE:
                arm_values = _si(raw, _ARM_SCALE[arm_order])
                joints.append(JointCommand())
            else:
                joints.append(JointCommand(order, _si(raw, _ORDER_SCALE[order])))
        return CommandPacket(timestamp, tuple(joints), arm_order, arm_values)

    # -- controller to host ----------------------------------------------------------------
    def encode_status(self, packet: StatusPacket) -> bytes:
        """The bytes of `packet`, CRC appended.

        Raises:
            PacketError: not one status per joint.
        """
        if len(packet.joints) != self.n_joints:
            raise PacketError(
                "content", f"a status packet needs {self.n_joints} joints, got {len(packet.joints)}"
            )
        flat: list = [*HEADER, packet.timestamp, packet.host_timestamp, packet.duration]
        for j in packet.joints:
            flat += [v / s if s != 1.0 else v for v, s in zip(j, _STATUS_SCALE, strict=True)]
        return self._seal(self._status, flat)

    def decode_status(self, data: bytes) -> StatusPacket:
        """The packet in `data`.

        Raises:
            PacketError: truncated or too long, a wrong header or CRC.
        """
        flat = self._open(self._status, data, "status")
        step = len(STATUS_JOINT)
        joints = []
        for i in range(self.n_joints):
            raw = flat[5 + i * step : 5 + (i + 1) * step]
            joints.append(
                JointStatus(
                    *(v * s if s != 1.0 else v for v, s in zip(raw, _STATUS_SCALE, strict=True))
                )
            )
        return StatusPacket(flat[2], flat[3], flat[4], tuple(joints))

    # -- framing ---------------------------------------------------------------------------
    def check(self, data: bytes) -> bool:
        """Whether `data` ends in the CRC of the bytes before it."""
        if len(data) < self._crc.size:
            return False
        (crc,) = self._crc.unpack_from(data, len(data) - self._crc.size)
        return crc == self.crc(data[: -self._crc.size])

    def _seal(self, layout_: struct.Struct, flat: list) -> bytes:
        try:
            body = layout_.pack(*flat)
        except struct.error as exc:
            raise PacketError("content", f"a value does not fit its field: {exc}") from None
        return body + self._crc.pack(self.crc(body))

    def _open(self, layout_: struct.Struct, data: bytes, what: str) -> tuple:
        size = layout_.size + self._crc.size
        if len(data) != size:
            kind = "truncated" if len(data) < size else "too long"
            raise PacketError(
                "length",
                f"a {what} packet of {len(data)} bytes ({kind}; {self.n_joints} "
                f"joints make {size})",
            )
        if tuple(data[:2]) != HEADER:
            raise PacketError(
                "header", f"a {what} packet starting 0x{data[0]:02X} 0x{data[1]:02X}, not 0xAB 0xCD"
            )
        if not self.check(data):
            raise PacketError(
                "crc", f"a {what} packet whose CRC ({self.wire.crc.name}) does not match"
            )
        return layout_.unpack_from(data)


def _wire(values: tuple[float, ...], scale: tuple[float, ...]) -> tuple[float, ...]:
    padded = tuple(values) + (0.0,) * (4 - len(values))
    return tuple(v / s for v, s in zip(padded, scale, strict=True))


def _si(raw, scale: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(v * s for v, s in zip(raw, scale, strict=True))
