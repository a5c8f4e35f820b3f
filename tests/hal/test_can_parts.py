"""The CAN backend's parts, each without a bus: the arrangement of joints on the buses, the
command limits, the device clock, the nodes' reports, the sorting of incoming frames and the
collection of a request's statuses (from frames queued by hand)."""

from __future__ import annotations

from collections import deque

import can
import numpy as np
import pytest

from tests.can_bench_tools import CAN_ROBOT
from torobo.config import load_robot_config
from torobo.hal.can.bus_map import BusMap
from torobo.hal.can.codec import Codec
from torobo.hal.can.command_limits import CommandLimits
from torobo.hal.can.device_clock import DeviceClock
from torobo.hal.can.inbox import CAN_ERR_BUSOFF, Inbox
from torobo.hal.can.messages import ErrorCode, Heartbeat, NodeState, Status, Sync
from torobo.hal.can.node_tracker import NodeTracker
from torobo.hal.can.stats import CanStats
from torobo.hal.can.statuses import StatusCollector
from torobo.hal.plausibility import PlausibilityCheck
from torobo.hal.robot import Command

CONFIG = load_robot_config(CAN_ROBOT, check_model=False)
CODEC = Codec()
N = len(CONFIG.joint_names)


class QueuedTransport:
    """Frames queued per bus, handed out by `recv` until none is left (then: silence)."""

    def __init__(self, n_buses: int) -> None:
        self.queues: list[deque[can.Message]] = [deque() for _ in range(n_buses)]

    def recv(self, b: int, timeout: float) -> can.Message | None:
        return self.queues[b].popleft() if self.queues[b] else None


def _parts():
    bus_map = BusMap(CONFIG, CODEC)
    stats = CanStats.zeros(N, bus_map.n_buses)
    return bus_map, stats, Inbox(bus_map, CODEC, stats)


def _status(bus_map: BusMap, j: int, counter: int, position: float = 0.0, t: float = 0.0):
    node = int(bus_map.node[j])
    frame = Status(node, counter, NodeState.ENABLED, ErrorCode.NONE, position, 0.0, 0.0, t)
    return CODEC.encode(frame)


def test_bus_map_places_every_joint_once():
    """Each joint is in one bus's slots, found back by its bus and node id, and by the id of
    its status frame; a node id on another bus is no joint."""
    bus_map = BusMap(CONFIG, CODEC)
    placed = np.concatenate(bus_map.slots)
    assert sorted(placed.tolist()) == list(range(N))
    for j in range(N):
        b, node = int(bus_map.bus_of[j]), int(bus_map.node[j])
        assert bus_map.joint_at(b, node) == j
        assert bus_map.joint_of_id(b, CODEC.frame_id("STATUS", node)) == j
        assert CONFIG.joint_names[j] in bus_map.where(j)
    if bus_map.n_buses > 1:
        j = int(bus_map.slots[0][0])
        assert bus_map.joint_at(1, int(bus_map.node[j])) != j


def test_command_limits_clip_onto_the_frames_grid():
    """A command past a limit is flagged and clipped to a value the frame carries exactly,
    never past the limit."""
    limits = CommandLimits(CONFIG, CODEC)
    torque_limit = CONFIG.joint_array("torque_limit")
    value = np.where(np.arange(N) % 2 == 0, 2.0, 0.5) * torque_limit
    sent, outside = limits.clip(Command.torque(value))
    assert (outside == (np.arange(N) % 2 == 0)).all()
    assert (np.abs(sent) <= torque_limit).all()
    steps = sent / CODEC.command_resolution(Command.torque(value).mode)
    assert np.allclose(steps, np.round(steps), atol=1e-6)


def test_device_clock_counts_wraps_and_takes_only_what_it_is_given():
    """Device time keeps increasing over a wrap of the field; a reading not taken moves
    nothing."""
    clock = DeviceClock(CODEC)
    t, offset = clock.unwrap(clock.wrap - 0.001)
    clock.take(clock.wrap - 0.001, offset, t)
    t2, offset2 = clock.unwrap(0.002)  # past the wrap
    assert t2 == pytest.approx(clock.wrap + 0.002)
    assert offset2 == clock.wrap
    assert clock.now == t  # not taken yet
    clock.take(0.002, offset2, t2)
    assert clock.now == t2


def test_node_tracker_tells_a_restart_from_a_first_heartbeat():
    """A boot-up heartbeat is a restart only after the node was heard; a status's state and
    error are kept."""
    nodes = NodeTracker(N)
    assert nodes.unheard().tolist() == list(range(N))
    assert not nodes.heartbeat(0, NodeState.BOOT)
    assert not nodes.heartbeat(0, NodeState.DISABLED)
    assert nodes.heartbeat(0, NodeState.BOOT)
    nodes.report(1, NodeState.HOLD, ErrorCode.WATCHDOG)
    assert nodes.holding() == [1]
    assert nodes.error[1] is ErrorCode.WATCHDOG


def test_inbox_sorts_frames():
    """Statuses and heartbeats of configured nodes come out with their joint; the host's own
    echo is passed over; a host's id it did not send, a bus-off error frame and a frame that
    does not decode are problems; a node of no joint is counted as foreign."""
    bus_map, stats, inbox = _parts()
    j = int(bus_map.slots[0][0])
    problems = []
    assert inbox.sort(0, _status(bus_map, j, 3), problems)[0] == j
    hb = CODEC.encode(Heartbeat(int(bus_map.node[j]), 0, NodeState.BOOT, ErrorCode.NONE))
    assert inbox.heartbeat(0, hb)[0] == j
    own = CODEC.encode(Sync(5))
    inbox.sent(0, own)
    assert inbox.sort(0, own, problems) is None
    assert not problems
    assert inbox.sort(0, own, problems) is None  # the same frame again: not ours
    assert "did not send" in problems[-1][1]
    assert stats.foreign[0] == 1
    error = can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True)
    assert inbox.sort(0, error, problems) is None
    assert "bus-off" in problems[-1][1]
    assert stats.bus_errors[0] == 1
    status_id = CODEC.frame_id("STATUS", int(bus_map.node[j]))
    broken = can.Message(arbitration_id=status_id, data=b"\x00", is_extended_id=False, is_fd=True)
    assert inbox.sort(0, broken, problems) is None
    assert problems[-1][0] == CONFIG.joint_names[j]
    unknown = Status(127, 3, NodeState.ENABLED, ErrorCode.NONE, 0.0, 0.0, 0.0, 0.0)
    assert inbox.sort(0, CODEC.encode(unknown), problems) is None
    assert stats.foreign[0] == 2


def _collector():
    bus_map, stats, inbox = _parts()
    nodes = NodeTracker(N)
    plausibility = PlausibilityCheck(CONFIG, CONFIG.backend.can.plausibility)
    home = CONFIG.joint_array("home")
    collector = StatusCollector(
        CONFIG.backend.can,
        bus_map,
        CODEC,
        inbox,
        nodes,
        plausibility,
        DeviceClock(CODEC),
        stats,
        home,
    )
    return bus_map, stats, collector, QueuedTransport(bus_map.n_buses), home


def _answer(bus_map, transport, counter, skip=(), position=None, t=0.001):
    for b, slots in enumerate(bus_map.slots):
        for j in slots:
            if j not in skip:
                q = CONFIG.joint_array("home")[j] if position is None else position
                transport.queues[b].append(_status(bus_map, j, counter, q, t))


def test_collector_takes_a_full_answer():
    """Every joint answers request 1: no problem, the positions are taken."""
    bus_map, stats, collector, transport, home = _collector()
    _answer(bus_map, transport, 1)
    kw = {"tolerate": True, "in_fault": False, "active": True}
    assert collector.collect(transport, 1, 0.0, NodeState.ENABLED, **kw) == []
    assert np.allclose(collector.q, home, atol=1e-6)
    assert stats.lost.sum() == 0


def test_collector_holds_a_missing_joint_until_too_many_ticks():
    """A joint without a status keeps its value and is counted lost; past
    `max_missed_status` ticks in a row it is a problem; a lifecycle call tolerates none."""
    bus_map, stats, collector, transport, _ = _collector()
    j = int(bus_map.slots[0][0])
    limit = CONFIG.backend.can.max_missed_status
    kw = {"in_fault": False, "active": True}
    for c in range(1, limit + 2):
        _answer(bus_map, transport, c, skip={j}, t=0.001 * c)
        problems = collector.collect(transport, c, 0.0, None, tolerate=True, **kw)
        assert stats.lost[j] == c
        assert bool(problems) == (c > limit)
    assert "no status from" in problems[0][1]
    assert problems[0][0] == CONFIG.joint_names[j]
    collector.reset()
    _answer(bus_map, transport, 9, skip={j}, t=0.01)
    assert collector.collect(transport, 9, 0.0, None, tolerate=False, **kw)


def test_collector_refuses_counters_ahead_and_implausible_values():
    """A status answering a request not sent yet is a problem; an implausible one is not
    taken."""
    bus_map, _, collector, transport, home = _collector()
    j = int(bus_map.slots[0][0])
    kw = {"tolerate": True, "in_fault": False, "active": True}
    _answer(bus_map, transport, 2)
    problems = collector.collect(transport, 1, 0.0, None, **kw)
    assert any("has not sent" in p[1] for p in problems)
    _, hi = CONFIG.joints[CONFIG.joint_names[j]].position_limits
    transport.queues[int(bus_map.bus_of[j])].append(_status(bus_map, j, 3, hi + 1.0, 0.002))
    problems = collector.collect(transport, 3, 0.0, None, **kw)
    assert problems[0][0] == CONFIG.joint_names[j]
    assert "the status of" in problems[0][1]
    assert collector.q[j] == home[j]
