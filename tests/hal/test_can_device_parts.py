"""The virtual Torobo's parts, each without a bus or a simulation: the joint controllers'
state machine and servo law, the order of the host's requests on a bus, and the frames the
nodes send."""

from __future__ import annotations

import numpy as np

from tests.can_bench_tools import CAN_ROBOT
from torobo.config import load_robot_config
from torobo.hal.can.codec import Codec
from torobo.hal.can.device_stats import DeviceStats
from torobo.hal.can.joint_controllers import JointControllers
from torobo.hal.can.messages import CommandSet, ErrorCode, NodeState, Request
from torobo.hal.can.node_frames import NodeFrames
from torobo.hal.can.request_sequence import RequestSequence, Verdict
from torobo.hal.robot import CommandMode, JointState

CONFIG = load_robot_config(CAN_ROBOT, check_model=False)
CODEC = Codec()
N = len(CONFIG.joint_names)
HOME = CONFIG.joint_array("home")
ALL = list(range(N))


def test_controllers_follow_the_node_state_machine():
    """ENABLE from DISABLED, HOLD latches and keeps its first reason, CLEAR_FAULT leaves HOLD
    for DISABLED; DISABLE of a holding node changes nothing."""
    nodes = JointControllers(CONFIG)
    nodes.control(Request.ENABLE, ALL, HOME)
    assert nodes.state == [NodeState.ENABLED] * N
    nodes.latch(0, ErrorCode.WATCHDOG, HOME[0])
    nodes.control(Request.HOLD, [0, None], HOME)
    assert nodes.error[0] is ErrorCode.WATCHDOG
    nodes.control(Request.DISABLE, ALL, HOME)
    assert nodes.state[0] is NodeState.HOLD
    assert nodes.state[1] is NodeState.DISABLED
    nodes.control(Request.CLEAR_FAULT, ALL, HOME)
    assert nodes.state[0] is NodeState.DISABLED
    assert nodes.error[0] is ErrorCode.NONE


def test_controllers_refuse_bad_command_sets_and_apply_good_ones():
    """A slot count other than the bus's latches ARRANGEMENT; a value past a limit latches
    COMMAND_RANGE on that joint alone; a good torque is applied as it came."""
    nodes = JointControllers(CONFIG)
    nodes.control(Request.ENABLE, ALL, HOME)
    slots = np.arange(3)
    nodes.apply(slots, CommandSet(CommandMode.TORQUE, (0.0, 0.0), 1), 0.0, HOME)
    assert all(nodes.error[j] is ErrorCode.ARRANGEMENT for j in slots)
    nodes = JointControllers(CONFIG)
    nodes.control(Request.ENABLE, ALL, HOME)
    limit = CONFIG.joint_array("torque_limit")
    nodes.apply(slots, CommandSet(CommandMode.TORQUE, (2 * limit[0], 0.5, 0.0), 1), 0.0, HOME)
    assert nodes.error[0] is ErrorCode.COMMAND_RANGE
    assert nodes.state[1] is NodeState.ENABLED
    tau = nodes.torque(0.0, HOME, np.zeros(N), watchdog_timeout=1.0)
    assert tau[1] == 0.5


def test_controllers_hold_with_the_servo_law_and_the_watchdog_fires():
    """A disabled joint away from its hold gets kp (hold - q) - kd dq, clipped; a command
    older than the watchdog timeout latches WATCHDOG."""
    nodes = JointControllers(CONFIG)
    kp = np.array([j.pid.kp for j in CONFIG.joints.values()])
    q = HOME + 1e-3
    tau = nodes.torque(0.0, q, np.zeros(N), watchdog_timeout=0.1)
    limit = CONFIG.joint_array("torque_limit")
    assert np.allclose(tau, np.clip(-kp * 1e-3, -limit, limit))
    nodes.control(Request.ENABLE, ALL, HOME)
    nodes.apply(np.arange(1), CommandSet(CommandMode.TORQUE, (0.1,), 1), 0.0, HOME)
    nodes.torque(0.05, HOME, np.zeros(N), watchdog_timeout=0.1)
    assert nodes.state[0] is NodeState.ENABLED
    nodes.torque(0.2, HOME, np.zeros(N), watchdog_timeout=0.1)
    assert nodes.error[0] is ErrorCode.WATCHDOG


def _sequence():
    stats = DeviceStats(*(np.zeros(2, dtype=np.int64) for _ in range(6)))
    return RequestSequence(2, CODEC, stats), stats


def test_request_sequence_tells_fresh_from_duplicate_stale_and_a_second_stream():
    """Counters in order are fresh; the same again is a duplicate, or a second stream with
    other bytes; an older one is stale; a gap counts the requests lost."""
    seq, stats = _sequence()
    assert seq.judge(0, 1, b"a") is Verdict.FRESH
    assert seq.judge(0, 1, b"a") is Verdict.DUPLICATE
    assert seq.judge(0, 1, b"b") is Verdict.SECOND_STREAM
    assert seq.judge(0, 4, b"c") is Verdict.FRESH
    assert seq.judge(0, 3, b"d") is Verdict.STALE
    assert stats.duplicates[0] == 2
    assert stats.lost[0] == 2
    assert stats.stale[0] == 1
    assert seq.judge(1, 9, b"x") is Verdict.FRESH  # buses are counted apart


def test_request_sequence_after_a_partial_tick_and_a_control_frame():
    """Lockstep: a request of a tick already run without its bus is late; a control frame
    starts a new sequence on its bus (any counter is fresh)."""
    seq, stats = _sequence()
    seq.last_tick = 5
    assert seq.judge(0, 5, b"a") is Verdict.DUPLICATE
    assert seq.judge(0, 4, b"a") is Verdict.STALE
    seq.control(0, 1)
    seq.control(0, 1)
    assert stats.duplicates[0] == 2
    assert seq.judge(0, 2, b"a") is Verdict.FRESH


def test_node_frames_saturate_wrap_and_count_heartbeats():
    """A status carries the reading saturated to the frame's range and the time wrapped;
    each node's heartbeat counter advances; heartbeats are due once per period."""
    frames = NodeFrames(CODEC, np.array([1, 2]), heartbeat_hz=10.0)
    wrap = CODEC.signal_range("STATUS", "time")[1] + CODEC.resolution("STATUS", "time")
    big = CODEC.signal_range("STATUS", "torque")[1] * 2
    reading = JointState(wrap + 0.5, np.zeros(2), np.zeros(2), np.array([big, 0.0]))
    status = frames.status(0, 7, NodeState.ENABLED, ErrorCode.NONE, reading)
    assert status.torque == CODEC.signal_range("STATUS", "torque")[1]
    assert abs(status.time - 0.5) < 1e-9
    counters = [frames.heartbeat(1, NodeState.DISABLED, ErrorCode.NONE).counter for _ in "ab"]
    assert counters == [0, 1]
    frames.start_heartbeats(100.0)
    assert not frames.heartbeat_due(100.05)
    assert frames.heartbeat_due(100.1)
    assert not frames.heartbeat_due(100.15)
