"""The protocol codec: every frame round-trips within half its resolution, out-of-range values
are refused instead of wrapping, corrupted frames are reported, and the compiled fast path
equals cantools' general codec on every message of the description."""

from __future__ import annotations

import random

import can
import cantools
import numpy as np
import pytest

from torobo.hal.can.codec import DEFAULT_DESCRIPTION, Codec
from torobo.hal.can.errors import ProtocolError
from torobo.hal.can.layout import BitLayout
from torobo.hal.can.messages import (
    CommandSet,
    ErrorCode,
    Heartbeat,
    NodeControl,
    NodeState,
    Request,
    Status,
    Sync,
)
from torobo.hal.robot import CommandMode

CODEC = Codec()


def test_stated_resolutions_and_ranges():
    """The description's scaling: 1 urad and 0.1 mN m per command step; status position
    1 urad, velocity 10 urad/s, torque 0.1 mN m; ranges cover every Torobo joint."""
    assert CODEC.command_resolution(CommandMode.POSITION) == 1e-6
    assert CODEC.command_resolution(CommandMode.TORQUE) == 1e-4
    assert CODEC.resolution("STATUS", "position") == 1e-6
    assert CODEC.resolution("STATUS", "velocity") == 1e-5
    assert CODEC.resolution("STATUS", "torque") == 1e-4
    assert CODEC.resolution("STATUS", "time") == 1e-6
    assert CODEC.command_range(CommandMode.POSITION) == (-8.388608, 8.388607)  # > 4.19 rad
    assert CODEC.command_range(CommandMode.TORQUE) == (-838.8608, 838.8607)  # > 400 N m
    assert CODEC.max_slots == 10
    assert CODEC.counter_modulus == 256


def test_status_round_trip_within_half_a_step():
    """Random statuses come back within half a resolution step of every value."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        s = Status(
            node=int(rng.integers(1, 128)),
            counter=int(rng.integers(0, 256)),
            state=NodeState(rng.choice([e.value for e in NodeState])),
            error=ErrorCode(rng.choice([e.value for e in ErrorCode])),
            position=float(rng.uniform(-8, 8)),
            velocity=float(rng.uniform(-80, 80)),
            torque=float(rng.uniform(-800, 800)),
            time=float(rng.uniform(0, 4000)),
        )
        msg = CODEC.encode(s)
        assert msg.arbitration_id == 0x200 + s.node
        assert msg.is_fd
        assert len(msg.data) == 16
        back = CODEC.decode(msg)
        assert (back.node, back.counter, back.state, back.error) == s[:4]
        for field, step in (
            ("position", 1e-6),
            ("velocity", 1e-5),
            ("torque", 1e-4),
            ("time", 1e-6),
        ):
            assert abs(getattr(back, field) - getattr(s, field)) <= step / 2 + 1e-12, field


@pytest.mark.parametrize("mode", list(CommandMode))
def test_command_round_trip(mode):
    """A command set of 7 joints comes back in slot order within half a step."""
    rng = np.random.default_rng(1)
    lo, hi = CODEC.command_range(mode)
    values = tuple(float(v) for v in rng.uniform(lo, hi, 7))
    back = CODEC.decode(CODEC.encode(CommandSet(mode, values, 200)))
    assert back.mode is mode
    assert back.counter == 200
    assert len(back.values) == 7
    step = CODEC.command_resolution(mode)
    assert np.max(np.abs(np.subtract(back.values, values))) <= step / 2 + 1e-12


def test_small_frames_round_trip():
    """SYNC, NODE_CONTROL and HEARTBEAT come back unchanged."""
    for frame in (
        Sync(17),
        Sync(255, tick=True),
        NodeControl(Request.CLEAR_FAULT, 0, 3),
        NodeControl(Request.HOLD, 27, 4),
        Heartbeat(14, 9, NodeState.BOOT, ErrorCode.NONE),
        Heartbeat(127, 0, NodeState.HOLD, ErrorCode.WATCHDOG),
    ):
        assert CODEC.decode(CODEC.encode(frame)) == frame


def test_out_of_range_is_refused_not_wrapped():
    """A value the frame cannot carry raises ProtocolError naming the signal."""
    with pytest.raises(ProtocolError, match=r"torque_2 = 900\.0 is outside its range"):
        CODEC.encode(CommandSet(CommandMode.TORQUE, (0.0, 0.0, 900.0), 1))
    with pytest.raises(ProtocolError, match="at most 10 joints, got 11"):
        CODEC.encode(CommandSet(CommandMode.POSITION, (0.0,) * 11, 1))


def test_foreign_and_error_frames_decode_to_none():
    """Frames the protocol does not define (other ids, error frames, extended ids) are None."""
    assert (
        CODEC.decode(can.Message(arbitration_id=0x555, data=b"\x00", is_extended_id=False)) is None
    )
    assert CODEC.decode(can.Message(arbitration_id=0x40, is_error_frame=True)) is None
    assert (
        CODEC.decode(can.Message(arbitration_id=0x205, data=bytes(16), is_extended_id=True)) is None
    )


def test_corrupted_frames_are_reported():
    """A short frame or an unknown enumeration value is a ProtocolError, not a bad value."""
    short = can.Message(arbitration_id=0x20E, data=bytes(8), is_fd=True, is_extended_id=False)
    with pytest.raises(ProtocolError, match="8 data bytes, the message has 16"):
        CODEC.decode(short)
    msg = CODEC.encode(Status(14, 1, NodeState.ENABLED, ErrorCode.NONE, 0.0, 0.0, 0.0, 0.0))
    data = bytearray(msg.data)
    data[1] = 9  # state byte
    with pytest.raises(ProtocolError, match="unknown state value 9"):
        CODEC.decode(
            can.Message(
                arbitration_id=msg.arbitration_id, data=data, is_fd=True, is_extended_id=False
            )
        )


def test_counter_delta_wraps():
    """Counters roll over at 256: 0 follows 255; an older counter is negative."""
    assert CODEC.counter_delta(0, 255) == 1
    assert CODEC.counter_delta(255, 0) == -1
    assert CODEC.counter_delta(7, 7) == 0
    assert CODEC.counter_delta(100, 110) == -10


def test_fast_layout_equals_cantools():
    """The compiled bit layout encodes and decodes exactly as cantools does, for random
    values of every signal of every message of the description."""
    db = cantools.database.load_file(str(DEFAULT_DESCRIPTION))
    rnd = random.Random(0)
    for m in db.messages:
        layout = BitLayout.compile(m)
        assert layout is not None, m.name
        for _ in range(300):
            data = {}
            for s in m.signals:
                if s.scale == 1:
                    data[s.name] = rnd.randint(int(s.minimum), int(s.maximum))
                else:
                    data[s.name] = rnd.uniform(s.minimum, s.maximum)
            payload = m.encode(data, scaling=True, strict=True)
            assert layout.encode(data) == payload, m.name
            assert layout.decode(payload) == m.decode(payload, decode_choices=False), m.name


def test_description_without_a_message_is_refused(tmp_path):
    """A description lacking a message the codec needs is refused, naming it."""
    broken = tmp_path / "broken.dbc"
    broken.write_text(
        DEFAULT_DESCRIPTION.read_text().replace("BO_ 1792 HEARTBEAT:", "BO_ 1792 BEAT:")
    )
    with pytest.raises(ProtocolError, match="no message HEARTBEAT"):
        Codec(broken)


def test_description_with_unknown_state_names_is_refused(tmp_path):
    """Enumerations are mapped by name: a description without `hold` is refused."""
    broken = tmp_path / "broken.dbc"
    broken.write_text(DEFAULT_DESCRIPTION.read_text().replace('3 "hold" ;', '3 "halt" ;'))
    with pytest.raises(ProtocolError, match=r"STATUS\.state has no value named hold"):
        Codec(broken)


def test_missing_description_file(tmp_path):
    """A description path that does not exist is a ProtocolError saying so."""
    with pytest.raises(ProtocolError, match="cannot read the protocol description"):
        Codec(tmp_path / "absent.dbc")
