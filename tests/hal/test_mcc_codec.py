"""The master controllers' codec against its table (`protocol.py`): every field at the
offset and width the table gives, units converted at the edge, the CRC-16 catalogue's check
values, and every bad packet refused with the reason."""

from __future__ import annotations

import math
import re
import struct

import pytest

from torobo.hal.master_controller.codec import STRUCT_CODE, PacketCodec
from torobo.hal.master_controller.crc import CATALOGUE, Crc16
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
    COMMAND_JOINT,
    COMMAND_PREAMBLE,
    JOINT_ORDERS,
    STATUS_JOINT,
    STATUS_PREAMBLE,
    UNIT_SI,
    UNVERIFIED,
    CrcSpec,
)

WIDTH = {"u8": 1, "u16": 2, "u32": 4, "u64": 8, "f32": 4}


def _offsets(fields) -> dict[str, tuple[int, str]]:
    """Each field's byte offset and type, by adding up the table's widths."""
    out, at = {}, 0
    for f in fields:
        out[f.name] = (at, f.type)
        at += WIDTH[f.type]
    return out


def _field(data: bytes, at: int, kind: str):
    return struct.unpack_from("<" + STRUCT_CODE[kind], data, at)[0]


@pytest.mark.parametrize("spec", CATALOGUE, ids=lambda s: s.name)
def test_crc_catalogue_check_values(spec):
    """Each catalogue CRC-16 gives its published check value over b"123456789"."""
    assert Crc16(spec)(b"123456789") == spec.check


def test_crc_refuses_parameters_that_miss_their_check_value():
    """A CRC whose parameters do not give its check value is refused, saying so."""
    with pytest.raises(ValueError, match="not the check value 0x1234"):
        Crc16(CrcSpec("wrong", 0x1021, 0xFFFF, False, False, 0, 0x1234))


def test_packet_sizes_follow_the_table():
    """7 joints: a command packet is 11 + 7 x 18 + 2 = 139 bytes, a status 22 + 7 x 79 + 2
    = 577 bytes (packed, no padding), as the table's field widths add up."""
    codec = PacketCodec(7)
    widths = [
        sum(WIDTH[f.type] for f in t)
        for t in (COMMAND_PREAMBLE, COMMAND_JOINT, STATUS_PREAMBLE, STATUS_JOINT)
    ]
    assert widths == [11, 18, 22, 79]
    assert codec.command_size == 11 + 7 * 18 + 2 == 139
    assert codec.status_size == 22 + 7 * 79 + 2 == 577


def test_command_fields_sit_where_the_table_says():
    """Header, timestamp, arm order, then per joint id, order and four f32 values in wire
    units (degrees), then the CRC of every byte before it."""
    codec = PacketCodec(3)
    packet = CommandPacket(
        123456789012,
        (
            JointCommand(JointOrder.POSITION, (0.5,)),
            JointCommand(JointOrder.KP, (1000.0,)),
            JointCommand(JointOrder.VIA_ABS_PVT, (0.1, -0.2, 1.5)),
        ),
    )
    data = codec.encode_command(packet)
    pre, joint = _offsets(COMMAND_PREAMBLE), _offsets(COMMAND_JOINT)
    assert data[:2] == b"\xab\xcd"
    assert _field(data, *pre["timestamp"]) == 123456789012
    base = lambda k: 11 + 18 * k  # noqa: E731
    assert [_field(data, base(k) + joint["id"][0], "u8") for k in range(3)] == [0, 1, 2]
    assert _field(data, base(0) + joint["order"][0], "u8") == 0x11
    assert _field(data, base(0) + joint["value1"][0], "f32") == pytest.approx(math.degrees(0.5))
    assert _field(data, base(1) + joint["value1"][0], "f32") == pytest.approx(1000 * math.pi / 180)
    assert _field(data, base(2) + joint["value2"][0], "f32") == pytest.approx(math.degrees(-0.2))
    assert _field(data, base(2) + joint["value3"][0], "f32") == pytest.approx(1.5)  # s
    assert _field(data, len(data) - 2, "u16") == Crc16(UNVERIFIED.crc)(data[:-2])
    back = codec.decode_command(data)
    assert back.joints[0].values[0] == pytest.approx(0.5, abs=1e-7)
    assert back.joints[1].values[0] == pytest.approx(1000.0, rel=1e-6)


def test_status_fields_sit_where_the_table_says():
    """Each status field at its table offset; angles in degrees on the wire, radians after
    decoding; every field comes back."""
    codec = PacketCodec(2)
    joints = tuple(
        JointStatus(*(float(i + 1) / 7 + k for i in range(len(STATUS_JOINT))))._replace(
            slave_type=1,
            com_status=2,
            system_mode=2,
            control_mode=3,
            error_bits=1 << 20,
            trajectory_status=1,
            via_points_remaining=300,
        )
        for k in range(2)
    )
    packet = StatusPacket(99, 42, 0.001, joints)
    data = codec.encode_status(packet)
    pre, joint = _offsets(STATUS_PREAMBLE), _offsets(STATUS_JOINT)
    assert _field(data, *pre["host_timestamp"]) == 42
    second = 22 + 79
    for f in STATUS_JOINT:
        at, kind = joint[f.name]
        raw = _field(data, second + at, kind)
        value = getattr(joints[1], f.name)
        assert raw * UNIT_SI[f.unit] == pytest.approx(value, rel=1e-6), f.name
    back = codec.decode_status(data)
    assert back.joints[1].position == pytest.approx(joints[1].position, rel=1e-6)
    assert back.joints[1].error_bits == 1 << 20
    assert JointStatus._fields == tuple(f.name for f in STATUS_JOINT)


def test_every_order_of_the_table_round_trips():
    """Every joint command code of the table encodes and decodes to itself."""
    codec = PacketCodec(1)
    for order in JOINT_ORDERS:
        values = tuple(0.25 * (k + 1) for k in range(len(order.units)))
        packet = CommandPacket(7, (JointCommand(JointOrder(order.code), values),))
        back = codec.decode_command(codec.encode_command(packet)).joints[0]
        assert back.order == order.code
        assert back.values[: len(values)] == pytest.approx(values, rel=1e-6)


def test_an_arm_order_rides_in_the_first_joint_entry():
    """The payload (an arm order) travels in the first joint entry's values (unverified)."""
    codec = PacketCodec(2)
    packet = CommandPacket(
        1, (JointCommand(), JointCommand()), ArmOrder.PAYLOAD, (1.5, 0.0, 0.01, 0.1)
    )
    back = codec.decode_command(codec.encode_command(packet))
    assert back.arm_order is ArmOrder.PAYLOAD
    assert back.arm_values == pytest.approx((1.5, 0.0, 0.01, 0.1), rel=1e-6)
    busy = packet._replace(joints=(JointCommand(JointOrder.SERVO_ON), JointCommand()))
    with pytest.raises(PacketError, match="an arm order needs the first joint entry free"):
        codec.encode_command(busy)


def _good() -> tuple[PacketCodec, bytes]:
    codec = PacketCodec(2)
    return codec, codec.encode_command(CommandPacket(5, (JointCommand(), JointCommand())))


@pytest.mark.parametrize(
    ("change", "kind", "message"),
    [
        (lambda d: d[:-5], "length", "a command packet of 44 bytes (truncated; 2 joints make 49)"),
        (
            lambda d: d + b"\0",
            "length",
            "a command packet of 50 bytes (too long; 2 joints make 49)",
        ),
        (lambda d: b"\xab\xce" + d[2:], "header", "starting 0xAB 0xCE, not 0xAB 0xCD"),
        (
            lambda d: d[:20] + bytes([d[20] ^ 1]) + d[21:],
            "crc",
            "CRC (CRC-16/CCITT-FALSE) does not match",
        ),
    ],
)
def test_bad_packets_are_refused_saying_why(change, kind, message):
    """Truncated, too long, a wrong header, a flipped bit: each refused with its reason."""
    codec, data = _good()
    with pytest.raises(PacketError, match=re.escape(message)) as e:
        codec.decode_command(change(data))
    assert e.value.kind == kind


def _resealed(codec: PacketCodec, data: bytes, at: int, byte: int) -> bytes:
    body = data[:at] + bytes([byte]) + data[at + 1 : -2]
    return body + struct.pack("<H", codec.crc(body))


def test_unknown_codes_and_ids_out_of_place_are_refused():
    """An unknown command code or arm order, a joint id out of place: content errors."""
    codec, data = _good()
    with pytest.raises(PacketError, match="joint 0: unknown command code 0x77"):
        codec.decode_command(_resealed(codec, data, 12, 0x77))
    with pytest.raises(PacketError, match="joint entry 1 carries id 5"):
        codec.decode_command(_resealed(codec, data, 11 + 18, 5))
    with pytest.raises(PacketError, match="unknown arm order 0x55"):
        codec.decode_command(_resealed(codec, data, 10, 0x55))


def test_a_packet_for_the_wrong_number_of_joints_is_refused():
    """The codec of a 2-joint controller refuses 3 entries, saying how many it needs."""
    codec = PacketCodec(2)
    with pytest.raises(PacketError, match="needs 2 joint entries, got 3"):
        codec.encode_command(CommandPacket(1, (JointCommand(),) * 3))
