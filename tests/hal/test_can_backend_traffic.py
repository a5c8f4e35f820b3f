"""A sniffer on every bus while the robot moves: every frame is a CAN FD frame of the
protocol, every command value is within its joint's limits (also when the controller asks for
more), and the traffic per tick is the design's (docs/can.md): one command frame per bus and
one status per joint, the wire time per tick that the bus-load check computes."""

from __future__ import annotations

import time
from collections import Counter

import numpy as np
import pytest

from tests.can_bench_tools import (
    BusSniffer,
    command_values,
    gains,
    private_config,
    reference_motion,
)
from torobo.hal.backends import make_virtual_torobo
from torobo.hal.can import CanRobot, Codec
from torobo.hal.can.arrangement import bus_loads
from torobo.hal.can.bandwidth import frame_time
from torobo.hal.can.messages import CommandSet, Heartbeat, NodeControl, Status, Sync
from torobo.hal.robot import Command, CommandMode

TICKS = 600


def test_every_frame_within_limits_and_traffic_as_designed(tmp_path):
    """600 ticks (torque PD, over-limit torques every 50 ticks, position targets past the
    limits in ticks 300-400): all frames FD with bit-rate switch and their message's length;
    every commanded value inside its joint's limits; per bus and tick one command frame and
    one status per joint, whose wire time is the design's; heartbeats at heartbeat_hz.
    Load-proof: lockstep, and the heartbeats are bounded by the wall time the device ran."""
    config = private_config(tmp_path)
    codec = Codec()
    sniffer = BusSniffer(config)
    wall0 = time.perf_counter()  # before the device opens: its heartbeats fit in the wall time
    robot = CanRobot(config, device=make_virtual_torobo(config))
    robot.connect()
    robot.activate()
    kp, kd = gains(config)
    limit = config.joint_array("torque_limit")
    for k in range(TICKS):
        s = robot.read()
        target = reference_motion(config, s.time)
        if 300 <= k < 400:
            lo_hi = np.array([j.position_limits for j in config.joints.values()])
            command = Command.position(target if k % 25 else lo_hi[:, 1] + 0.5)
        elif k % 50 == 0:
            command = Command.torque(2 * limit * (-1) ** (k // 50))
        else:
            command = Command.torque(kp * (target - s.position) - kd * s.velocity)
        robot.write(command)
    robot.read()
    assert robot.fault is None
    requests = robot.stats.requests
    robot.close()
    wall = time.perf_counter() - wall0  # the device has stopped
    seen = sniffer.frames()
    sniffer.close()

    lengths = {
        CommandSet: codec.payload_bytes("COMMAND_TORQUE"),
        Status: codec.payload_bytes("STATUS"),
        Sync: codec.payload_bytes("SYNC"),
        NodeControl: codec.payload_bytes("NODE_CONTROL"),
        Heartbeat: codec.payload_bytes("HEARTBEAT"),
    }
    for s in seen:
        assert s.frame is not None, s.msg  # nothing on the bus but the protocol
        assert s.msg.is_fd
        assert s.msg.bitrate_switch
        assert not s.msg.is_extended_id
        assert len(s.msg.data) == lengths[type(s.frame)]

    # Every command within limits, and the over-limit requests arrived clipped to the limit.
    values = command_values(seen, config)
    for i, (name, joint) in enumerate(config.joints.items()):
        lo, hi = joint.position_limits
        torques = [v for m, v in values[name] if m is CommandMode.TORQUE]
        positions = [v for m, v in values[name] if m is CommandMode.POSITION]
        assert len(torques) + len(positions) == TICKS
        assert max(abs(v) for v in torques) <= limit[i] + 1e-9, name
        assert np.isclose(max(abs(v) for v in torques), limit[i], atol=1e-4), name
        assert lo - 1e-9 <= min(positions), name
        assert max(positions) <= hi + 1e-9, name
    assert robot.stats.clamped.min() >= 14  # 10 torque and 4 position requests per joint

    # Traffic per bus: one command frame per tick, one status per joint per request.
    can = config.backend.can
    for b, bus in enumerate(can.buses):
        on_bus = [s for s in seen if s.bus == b]
        kinds = Counter(type(s.frame) for s in on_bus)
        assert kinds[CommandSet] == TICKS
        assert kinds[Sync] == requests - TICKS  # connect, activate, first read
        statuses = Counter(s.frame.node for s in on_bus if isinstance(s.frame, Status))
        assert statuses == {can.node_ids[j]: requests for j in bus.joints}
        tick_frames, in_tick = [], False  # the command frames and the statuses answering them
        for s in on_bus:
            if isinstance(s.frame, CommandSet | Sync):
                in_tick = isinstance(s.frame, CommandSet)
            if in_tick and isinstance(s.frame, CommandSet | Status):
                tick_frames.append(s)
        assert len(tick_frames) == TICKS * (1 + len(bus.joints))
        tick_wire = sum(
            frame_time(len(s.msg.data), can.bitrate, can.data_bitrate) for s in tick_frames
        )
        design = bus_loads(config)[b]
        assert tick_wire / TICKS == pytest.approx(design.tick_s)  # what the load check counts
        assert (kinds[CommandSet] + TICKS * len(bus.joints)) / (TICKS / config.control.rate_hz) == (
            design.frames_per_s - len(bus.joints) * can.heartbeat_hz
        )
        beats = Counter(s.frame.node for s in on_bus if isinstance(s.frame, Heartbeat))
        for j in bus.joints:  # one boot-up heartbeat, then heartbeat_hz of wall time (plus
            # one at each end, and one due at once after a stall): holds at any pace
            assert 1 <= beats[can.node_ids[j]] <= 4 + wall * can.heartbeat_hz
