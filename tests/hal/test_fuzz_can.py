"""Property-based tests (hypothesis) of the CAN codec and the CAN host: random frames, and a
device that answers with random faults at random ticks (statuses dropped, repeated,
corrupted in any field, device time jumps, foreign frames with any id and bytes).

The host must never raise from read() or write(): a fault is a state. Whatever the bus
says, what read() passes on is plausible (inside the limits and bounds of
`backend.can.plausibility`), and every command frame the host sends is within the joint's
limits; after a fault, no command frame at all. FUZZ_EXAMPLES examples each, deterministic
(hypothesis's `derandomize`)."""

from __future__ import annotations

from collections import deque

import can
import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from tests.can_bench_tools import private_config
from tests.test_fuzz_loaders import FUZZ, FUZZ_EXAMPLES
from torobo.hal.can import CanRobot, Codec, ProtocolError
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
from torobo.hal.robot import Command, CommandMode, LifecycleState

pytestmark = pytest.mark.integration

CODEC = Codec()
NEXT_STATE = {
    Request.ENABLE: NodeState.ENABLED,
    Request.DISABLE: NodeState.DISABLED,
    Request.HOLD: NodeState.HOLD,
    Request.CLEAR_FAULT: NodeState.DISABLED,
}
PROTOCOL_IDS = sorted(
    CODEC.frame_ids("NODE_CONTROL", "SYNC", "COMMAND_TORQUE", "COMMAND_POSITION")
    | {CODEC.frame_id("STATUS", n) for n in (1, 14, 21, 127)}
    | {CODEC.frame_id("HEARTBEAT", n) for n in (1, 14, 21, 127)}
)
FD_LENGTHS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64]
FRAMES = st.builds(
    lambda i, data: can.Message(arbitration_id=i, data=data, is_fd=True, is_extended_id=False),
    st.one_of(st.sampled_from(PROTOCOL_IDS), st.integers(0, 0x7FF)),
    st.sampled_from(FD_LENGTHS).flatmap(lambda n: st.binary(min_size=n, max_size=n)),
)


@FUZZ
@given(FRAMES)
def test_fuzz_codec(msg):
    """Any 11-bit frame decodes to a protocol frame, None (not ours) or ProtocolError; a
    decoded frame encodes back to bytes that decode to the same frame."""
    try:
        frame = CODEC.decode(msg)
    except ProtocolError:
        return
    if frame is None:
        assert msg.arbitration_id not in PROTOCOL_IDS or msg.arbitration_id > 0x77F
        return
    again = CODEC.encode(frame)
    assert again.arbitration_id == msg.arbitration_id
    assert CODEC.decode(again) == frame


# -- the host against a device that misbehaves --------------------------------------------
TICKS = 10
FIELDS = {
    "counter": st.integers(0, 255),
    "state": st.sampled_from(list(NodeState)),
    "error": st.sampled_from(list(ErrorCode)),
    "position": st.floats(-8.3, 8.3),
    "velocity": st.floats(-83.0, 83.0),
    "torque": st.floats(-838.0, 838.0),
    "time": st.floats(0.0, 4294.9),
}
FAULTS = st.one_of(
    st.tuples(st.just("drop"), st.integers(0, 19)),
    st.tuples(st.just("repeat"), st.integers(0, 19)),
    st.sampled_from(sorted(FIELDS)).flatmap(
        lambda f: st.tuples(st.just("corrupt"), st.integers(0, 19), st.just(f), FIELDS[f])
    ),
    st.tuples(st.just("jump"), st.floats(-10.0, 5000.0)),
    st.tuples(st.just("foreign"), FRAMES),
    st.tuples(st.just("restart"), st.integers(0, 19)),
)
PLANS = st.lists(st.tuples(st.integers(0, TICKS - 1), FAULTS), max_size=6)


class FakeDevice:
    """The joint controllers as a script on in-memory buses: they answer every request at
    once with one status per node, one control period later in device time each tick, and
    at the planned ticks misbehave. Keeps every command frame the host sent."""

    def __init__(self, config, plan) -> None:
        can_config = config.backend.can
        self.names = config.joint_names
        self.slots = [[self.names.index(j) for j in b.joints] for b in can_config.buses]
        self.node = [can_config.node_ids[j] for j in self.names]
        self.q = config.joint_array("home").copy()
        self.state = [NodeState.DISABLED] * len(self.names)
        self.period = 1.0 / config.control.rate_hz
        self.time = 1.0
        self.tick: int | None = None  # the host's tick since it activated
        self.last_counter: int | None = None
        self.plan = plan
        self.inboxes: list[deque] = [deque() for _ in self.slots]
        self.commands: list[tuple[int, CommandSet, bool]] = []  # (bus, frame, robot faulted)
        self.robot: CanRobot | None = None
        for b, slots in enumerate(self.slots):
            for j in slots:
                self._put(b, Heartbeat(self.node[j], 0, NodeState.BOOT, ErrorCode.NONE))

    def bus(self, spec) -> can.BusABC:
        return _FakeBus(self, spec.index)

    def _put(self, b: int, frame) -> None:
        self.inboxes[b].append(CODEC.encode(frame))

    def on_frame(self, b: int, msg: can.Message) -> None:
        frame = CODEC.decode(msg)
        if isinstance(frame, NodeControl):
            for j in self.slots[b]:
                self.state[j] = NEXT_STATE[frame.request]
            if frame.request is Request.ENABLE:
                self.tick = -2  # activate()'s round is tick -1, the first read()'s SYNC tick 0
            return
        if isinstance(frame, CommandSet):
            faulted = self.robot.state is LifecycleState.FAULT
            self.commands.append((b, frame, faulted))
        if isinstance(frame, Sync | CommandSet):
            if frame.counter != self.last_counter:
                self.last_counter = frame.counter
                self.time += self.period
                if self.tick is not None:
                    self.tick += 1
            self._answer(b, frame.counter)

    def _answer(self, b: int, counter: int) -> None:
        faults = [f for t, f in self.plan if t == self.tick]
        time = self.time + sum(f[1] for f in faults if f[0] == "jump")
        for j in self.slots[b]:
            status = Status(self.node[j], counter, self.state[j], ErrorCode.NONE, self.q[j],
                            0.0, 0.0, time % 4294.967296)  # fmt: skip
            mine = [f for f in faults if len(f) > 1 and f[0] != "jump" and f[1] == j]
            if any(f[0] == "drop" for f in mine):
                continue
            for f in mine:
                if f[0] == "corrupt":
                    status = status._replace(**{f[2]: f[3]})
                elif f[0] == "restart":
                    self._put(b, Heartbeat(self.node[j], 0, NodeState.BOOT, ErrorCode.NONE))
            self._put(b, status)
            if any(f[0] == "repeat" for f in mine):
                self._put(b, status)
        for f in faults:
            if f[0] == "foreign" and b == 1:
                self.inboxes[b].append(f[1])


class _FakeBus(can.BusABC):
    def __init__(self, device: FakeDevice, index: int) -> None:
        self._device, self._index = device, index
        super().__init__(channel=f"fake{index}")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._device.on_frame(self._index, msg)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame, or None at once: nothing more comes (python-can's recv would
        wait out the timeout)."""
        inbox = self._device.inboxes[self._index]
        return inbox.popleft() if inbox else None

    def _recv_internal(self, timeout: float | None):
        return self.recv(timeout), False


@pytest.fixture(scope="module")
def can_config(tmp_path_factory):
    return private_config(tmp_path_factory.mktemp("fuzz_can"), lockstep_timeout=0.01)


COMMANDS = st.lists(
    st.floats(-2.0, 2.0), min_size=TICKS, max_size=TICKS
)  # per tick: torque as a fraction of each joint's limit (past it: the host clips)


@FUZZ
@given(PLANS, COMMANDS)
def test_fuzz_can_host(can_config, plan, scales):
    """The host over a misbehaving device: read() and write() never raise; what read()
    passes on is plausible; every command frame is within the limits, none after a fault."""
    config = can_config
    device = FakeDevice(config, plan)
    robot = CanRobot(config, open_bus=device.bus, codec=CODEC)
    device.robot = robot
    robot.connect()
    robot.activate()
    limit = config.joint_array("torque_limit")
    lo, hi = np.array([j.position_limits for j in config.joints.values()]).T
    p = config.backend.can.plausibility
    speed = p.velocity_factor * config.joint_array("velocity_limit")
    times = []
    for scale in scales:
        s = robot.read()
        times.append(s.time)
        margin = p.position_margin
        assert np.all((s.position >= lo - margin) & (s.position <= hi + margin))
        assert np.all(np.abs(s.velocity) <= speed)
        assert np.all(np.abs(s.torque) <= p.torque_factor * limit)
        robot.write(Command.torque(scale * limit))
    event("the host faulted" if robot.fault is not None else "the host ran without a fault")
    robot.close()
    assert np.all(np.diff(times) >= 0)
    for b, frame, faulted in device.commands:
        assert not faulted
        assert frame.mode is CommandMode.TORQUE
        joints = device.slots[b]
        assert np.all(np.abs(frame.values) <= limit[joints] + 1e-12)
    if robot.fault is None:
        assert robot.state is not LifecycleState.FAULT


def test_fuzz_examples_are_counted():
    """The README quotes FUZZ_EXAMPLES per loader; keep them in step."""
    assert FUZZ_EXAMPLES >= 2000
