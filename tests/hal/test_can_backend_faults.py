"""Faults injected on the bus while the robot moves, and what must happen: tolerated and
counted (rare drops, short delays, duplicates), or FAULT with the joint and what happened in
plain words (bursts, stale data, corrupted values, device faults, restarts, bus off), with the
nodes holding. Lockstep, host and virtual device on python-can's virtual bus; the frames of
one endpoint pass through an injector before they reach the bus.

Load-proof: the counts of lost statuses and partial ticks are exact at any pace. The host waits
`LOCKSTEP_TIMEOUT` for a tick's statuses (each lost status costs a test that long; a busy machine
does not stall a tick's answers for 2 s); the device runs a tick without a bus after a quarter of
its own `lockstep_timeout`, which is the schema's 30 s (a hang bound) unless a test drops command
frames on purpose, so that a request that comes late on a loaded machine never makes a partial
tick (0.5 s there, and the host's 2 s leave 1.5 s for the partial tick's answers)."""

from __future__ import annotations

import can
import numpy as np
import pytest
import yaml

from tests.can_bench_tools import (
    CommandFaults,
    StatusFaults,
    faulty,
    gains,
    pd_tick,
    private_config,
    run_pd,
)
from torobo.config import load_robot_config
from torobo.hal.backends import make_virtual_torobo, simulation_config
from torobo.hal.can import BusError, CanRobot, Codec, VirtualTorobo
from torobo.hal.can.backend import CAN_ERR_BUSOFF
from torobo.hal.can.messages import CommandSet, ErrorCode, NodeState, Status
from torobo.hal.can.transport import bus_specs, open_bus
from torobo.hal.config import MAX_LOCKSTEP_WAIT_S
from torobo.hal.mujoco import MujocoRobot
from torobo.hal.robot import Command, CommandMode, LifecycleState

LOCKSTEP_TIMEOUT = 2.0  # s of wall clock a missing status costs a test
ELBOW = "left_arm/joint_4"  # node 14 on bus 1
ELBOW_NODE = 14


@pytest.fixture
def config(tmp_path):
    return private_config(tmp_path, lockstep_timeout=LOCKSTEP_TIMEOUT)


def _start(config, *, status_faults=None, command_faults=None):
    """Host and device on the buses, active; the injectors armed from here on. The device
    waits for a late bus only as long as a hang takes, unless command frames are dropped."""
    drops = command_faults is not None and command_faults.drop
    device = make_virtual_torobo(
        config if drops else _with_lockstep_timeout(config, MAX_LOCKSTEP_WAIT_S),
        open_bus=faulty(status_faults) if status_faults else open_bus,
    )
    host_bus = faulty(command_faults) if command_faults else open_bus
    robot = CanRobot(config, device=device, open_bus=host_bus)
    robot.connect()
    robot.activate()
    for injector in (status_faults, command_faults):
        if injector is not None:
            injector.arm()
    return robot, device


def _with_lockstep_timeout(config, seconds: float):
    """The same robot on the same buses with another `backend.can.lockstep_timeout` (the
    device's copy: host and device each read their own YAML)."""
    raw = yaml.safe_load(config.path.read_text())
    raw["backend"]["can"]["lockstep_timeout"] = seconds
    path = config.path.with_name(f"device_{config.path.name}")
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_robot_config(path)


def _direct(config, ticks: int) -> np.ndarray:
    robot = MujocoRobot(load_robot_config(config.path))
    robot.connect()
    robot.activate()
    q = run_pd(robot, config, ticks)
    robot.close()
    return q


def _j(config, name: str) -> int:
    return config.joint_names.index(name)


@pytest.mark.integration
def test_rare_status_drops_are_held_and_counted(config):
    """Single lost statuses (three joints, at different ticks) are tolerated: the last value is
    held for one tick, each loss is counted for its joint, and the motion stays within 1e-3 rad
    of the undisturbed one."""
    faults = StatusFaults()
    faults.drop = {(ELBOW_NODE, 100), (ELBOW_NODE, 400), (3, 250)}
    robot, _ = _start(config, status_faults=faults)
    q = run_pd(robot, config, 500)
    assert robot.fault is None
    expected = np.zeros(20, dtype=int)
    expected[[_j(config, ELBOW), _j(config, "torso/joint_3")]] = [2, 1]
    np.testing.assert_array_equal(robot.stats.lost, expected)
    robot.close()
    assert np.abs(q - _direct(config, 500)).max() < 1e-3


@pytest.mark.integration
def test_burst_of_lost_statuses_faults_naming_the_joint(config):
    """Three statuses of the elbow lost in a row (more than max_missed_status = 2) fault the
    robot, naming the joint, its node and bus; every node then holds."""
    faults = StatusFaults()
    faults.drop = {(ELBOW_NODE, n) for n in (200, 201, 202)}
    robot, device = _start(config, status_faults=faults)
    q = run_pd(robot, config, 400)
    assert len(q) == 203  # the fault came with the third missing status
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == ELBOW
    assert f"no status from {ELBOW} (node 14 on bus 1 (virtual" in robot.fault.reason
    assert "for 3 ticks in a row" in robot.fault.reason
    robot.read()
    assert set(device.node_states().values()) == {(NodeState.HOLD, ErrorCode.HOST_HOLD)}
    robot.close()


@pytest.mark.integration
def test_delayed_status_is_counted_late_and_stale(config):
    """A status that comes one tick late counts as lost in its tick and stale when it arrives;
    no fault."""
    faults = StatusFaults()
    faults.delay = {(ELBOW_NODE, 300)}
    robot, _ = _start(config, status_faults=faults)
    run_pd(robot, config, 400)
    assert robot.fault is None
    j = _j(config, ELBOW)
    assert robot.stats.lost[j] == 1
    assert robot.stats.stale[j] == 1
    assert robot.stats.lost.sum() == 1
    robot.close()


def test_duplicated_statuses_change_nothing(config):
    """Duplicated statuses are counted and ignored: the motion is the undisturbed one."""
    faults = StatusFaults()
    faults.duplicate = {(ELBOW_NODE, n) for n in range(50, 300, 50)} | {(21, 120)}
    robot, _ = _start(config, status_faults=faults)
    q = run_pd(robot, config, 300)
    assert robot.fault is None
    assert robot.stats.duplicates[_j(config, ELBOW)] == 5
    assert robot.stats.duplicates[_j(config, "right_arm/joint_1")] == 1
    robot.close()
    assert np.abs(q - _direct(config, 300)).max() <= 1e-4


@pytest.mark.integration
def test_controller_repeating_stale_data_faults(config):
    """A controller that keeps sending its previous status (an old counter) instead of a fresh
    one faults the robot: its data is stale."""
    faults = StatusFaults()
    for n in (150, 151, 152):
        faults.corrupt[(ELBOW_NODE, n)] = lambda s: s._replace(counter=(s.counter - 1) % 256)
    robot, _ = _start(config, status_faults=faults)
    run_pd(robot, config, 300)
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == ELBOW
    assert "for 3 ticks in a row" in robot.fault.reason
    assert "its last status repeated the old counter" in robot.fault.reason
    robot.close()


@pytest.mark.parametrize(
    ("corrupt", "message"),
    [
        (lambda s: s._replace(position=3.0), "reports position 3.0000 rad, more than 0.1 rad"),
        (lambda s: s._replace(position=s.position + 0.05), "jumps by 0.05"),
        (lambda s: s._replace(velocity=-40.0), "reports velocity -40.000 rad/s"),
        (lambda s: s._replace(torque=200.0), "reports torque 200.00 N m"),
        (lambda s: s._replace(counter=(s.counter + 7) % 256), "which the host has not sent"),
        (lambda s: s._replace(time=s.time / 2), "device time went backwards"),
    ],
)
def test_corrupted_status_faults_at_once(config, corrupt, message):
    """A status with an implausible value faults the robot at that tick, naming the joint and
    the value; the value is not passed on."""
    faults = StatusFaults()
    faults.corrupt[(ELBOW_NODE, 120)] = corrupt
    robot, _ = _start(config, status_faults=faults)
    q = run_pd(robot, config, 200)
    assert len(q) == 121
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == ELBOW
    assert message in robot.fault.reason
    assert abs(q[-1][_j(config, ELBOW)] - q[-2][_j(config, ELBOW)]) < 0.01
    robot.close()


def test_undecodable_status_faults(config):
    """A status frame with an unknown state value does not decode: FAULT, naming the joint."""
    faults = StatusFaults()
    faults.garble[(ELBOW_NODE, 50)] = lambda data: data.__setitem__(1, 9)  # the state byte
    robot, _ = _start(config, status_faults=faults)
    run_pd(robot, config, 100)
    assert robot.fault.joint == ELBOW
    assert "does not decode" in robot.fault.reason
    assert "unknown state value 9" in robot.fault.reason
    robot.close()


def test_dropped_command_frame_runs_a_partial_tick(config):
    """A lost command frame on the left-arm bus: the device runs the tick with that bus's
    previous commands, its nodes do not answer, the host counts one lost status per joint of
    the bus; no fault."""
    faults = CommandFaults()
    faults.drop = {(1, 100)}
    robot, device = _start(config, command_faults=faults)
    run_pd(robot, config, 200)
    assert robot.fault is None
    on_bus1 = [_j(config, j) for j in config.backend.can.buses[1].joints]
    expected = np.zeros(20, dtype=int)
    expected[on_bus1] = 1
    np.testing.assert_array_equal(robot.stats.lost, expected)
    assert list(device.stats.partial_ticks) == [0, 1, 0]
    robot.close()


def test_corrupted_command_frame_makes_the_node_hold(config):
    """A command frame corrupted on the wire to a torque past the joint's limit: the node
    refuses it and holds; the host faults with the node's reason."""
    faults = CommandFaults()
    slot = config.backend.can.buses[2].joints.index("right_arm/joint_4")

    def overdrive(frame):
        values = list(frame.values)
        values[slot] = 500.0  # the joint's limit is 75 N m
        return frame._replace(values=tuple(values))

    faults.corrupt[(2, 80)] = overdrive
    robot, device = _start(config, command_faults=faults)
    run_pd(robot, config, 200)
    assert robot.fault.joint == "right_arm/joint_4"
    assert "holds: it received a command outside the joint's limits" in robot.fault.reason
    assert device.node_states()["right_arm/joint_4"] == (NodeState.HOLD, ErrorCode.COMMAND_RANGE)
    robot.close()


def test_command_frame_with_a_slot_missing_makes_the_bus_hold(config):
    """A command frame that arrives with one slot fewer than its bus has joints (an
    arrangement the host and device do not share): every node of that bus holds; the host
    faults with the reason."""
    faults = CommandFaults()
    faults.corrupt[(2, 80)] = lambda frame: frame._replace(values=frame.values[:-1])
    robot, device = _start(config, command_faults=faults)
    run_pd(robot, config, 200)
    assert robot.fault.joint in config.backend.can.buses[2].joints
    assert "a command frame's slot count differs from the joints on its bus" in robot.fault.reason
    states = device.node_states()
    for name in config.backend.can.buses[2].joints:
        assert states[name] == (NodeState.HOLD, ErrorCode.ARRANGEMENT), name
    robot.close()


def test_simulation_failing_behind_the_device_makes_every_node_hold(config, tmp_path, monkeypatch):
    """The MuJoCo simulation behind the virtual Torobo diverges (an absurd external torque,
    as in the MuJoCo backend's own test): every node holds with the simulation as the
    reason, and the host faults saying so."""
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the warning to MUJOCO_LOG.TXT in the cwd
    plants = []

    def simulation():
        plants.append(MujocoRobot(simulation_config(config)))
        return plants[-1]

    device = VirtualTorobo(config, simulation)
    robot = CanRobot(config, device=device)
    robot.connect()
    robot.activate()
    run_pd(robot, config, 50)
    assert robot.state is LifecycleState.ACTIVE
    plants[-1].apply_joint_torque(config.joint_names[0], 1e300)
    run_pd(robot, config, 50)
    assert robot.state is LifecycleState.FAULT
    assert "the simulation behind the virtual device failed" in robot.fault.reason
    assert set(device.node_states().values()) == {(NodeState.HOLD, ErrorCode.SIMULATION)}
    robot.close()


def test_lockstep_watchdog_holds_a_bus_without_commands(tmp_path):
    """The left-arm bus loses its command frames for 25 ticks: after the watchdog timeout
    (20 ms of device time) its nodes hold, latched; when frames come again the host faults
    with the watchdog as the reason. Load-proof though each dropped tick waits only 50 ms
    (12.5 ms on the device): a request or status that a busy machine makes late costs one lost
    status, and 40 may be missed in a row; the watchdog runs in device time."""
    config = private_config(tmp_path, lockstep_timeout=0.05, max_missed_status=40)
    faults = CommandFaults()
    faults.drop = {(1, n) for n in range(100, 125)}
    robot, device = _start(config, command_faults=faults)
    run_pd(robot, config, 200)
    assert robot.fault.joint in config.backend.can.buses[1].joints
    assert "holds: its watchdog fired" in robot.fault.reason
    robot.read()
    states = device.node_states()
    for name in config.joint_names:
        on_bus1 = name in config.backend.can.buses[1].joints
        expected = (NodeState.HOLD, ErrorCode.WATCHDOG if on_bus1 else ErrorCode.HOST_HOLD)
        assert states[name] == expected, name
    robot.close()


def test_device_restart_faults_and_recovers(config):
    """A power cycle of the joint controllers while moving: FAULT saying the controller
    restarted; clear_fault and activate bring the loop back."""
    robot, device = _start(config)
    run_pd(robot, config, 100)
    device.restart()
    run_pd(robot, config, 100)
    assert robot.state is LifecycleState.FAULT
    assert "restarted (boot-up heartbeat)" in robot.fault.reason
    assert robot.stats.restarts.sum() == 20
    robot.clear_fault()
    robot.activate()
    run_pd(robot, config, 100)
    assert robot.fault is None
    robot.close()


def test_bus_that_refuses_frames_faults(config):
    """A bus that stops taking frames (bus off): FAULT naming the bus with what to check;
    read() keeps answering with the last state; clear_fault() refuses while the bus is off."""
    faults = CommandFaults()
    faults.refuse_from = 60
    robot, _ = _start(config, command_faults=faults)
    q = run_pd(robot, config, 100)
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint is None
    assert "bus 0 (virtual" in robot.fault.reason
    assert "refused a frame" in robot.fault.reason
    assert "120 ohm termination" in robot.fault.reason
    assert np.allclose(robot.read().position, q[-1], atol=0.01)
    with pytest.raises(BusError, match="refused a frame"):
        robot.clear_fault()
    assert robot.state is LifecycleState.FAULT
    robot.close()


def test_bus_off_error_frame_faults(config):
    """An error frame reporting bus-off on the left-arm bus faults the robot naming that bus."""
    robot, _ = _start(config)
    run_pd(robot, config, 50)
    reporter = open_bus(bus_specs(config.backend.can)[1])
    reporter.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, dlc=8))
    reporter.shutdown()
    run_pd(robot, config, 5)
    assert robot.state is LifecycleState.FAULT
    assert "bus 1 (virtual" in robot.fault.reason
    assert "is bus-off" in robot.fault.reason
    assert robot.stats.bus_errors[1] == 1
    robot.close()


def test_status_with_a_device_time_jump_faults(config):
    """One status claiming +3000 s and +0.6 rad (the jump bound speed x dt would allow it):
    the device's time step is bounded by the host's own clock, so the frame faults at once,
    nothing moves, and the device clock is not shifted by a false wrap afterwards."""
    faults = StatusFaults()
    faults.corrupt[(ELBOW_NODE, 120)] = lambda s: s._replace(
        time=s.time + 3000.0, position=s.position + 0.6
    )
    robot, _ = _start(config, status_faults=faults)
    q = run_pd(robot, config, 200)
    assert len(q) == 121
    assert robot.fault.joint == ELBOW
    assert "claims 3000" in robot.fault.reason
    assert "a corrupted frame or a device clock jump" in robot.fault.reason
    j = _j(config, ELBOW)
    assert abs(q[-1][j] - q[-2][j]) < 0.01
    before = robot.read().time
    for _ in range(50):
        later = robot.read()
        robot.write(Command.position(later.position))
    assert 0 < later.time - before < 0.1  # no +4295 s shift
    robot.close()


def test_device_clock_wrap_is_followed(config):
    """A device clock that wraps (u32 microseconds, 4294.97 s) during the run: every status
    is shifted to just before the wrap; the host's time goes on through it, no fault."""
    codec = Codec()
    wrap = codec.signal_range("STATUS", "time")[1] + codec.resolution("STATUS", "time")

    def near_wrap(spec, msg):
        frame = codec.decode(msg)
        if isinstance(frame, Status):
            return [codec.encode(frame._replace(time=(frame.time + wrap - 0.05) % wrap))]
        return [msg]

    device = make_virtual_torobo(config, open_bus=faulty(near_wrap))
    robot = CanRobot(config, device=device)
    robot.connect()
    robot.activate()
    times = [pd_tick(robot, config, *gains(config)).time for _ in range(150)]
    assert robot.fault is None
    steps = np.diff(times)
    assert times[0] < wrap < times[-1]
    np.testing.assert_allclose(steps, 1e-3, atol=1e-6)
    robot.close()


def test_second_sender_on_the_bus_faults_within_one_tick(config):
    """Another sender puts a 75 N m torque frame with the host's next counter on the left-arm
    bus: the host sees a frame with its own id that it did not send and faults at the next
    read; the device sees two different frames for one counter and holds that bus's nodes,
    so the foreign torque moves nothing.

    The intruder sends between the host's read and its write, so that the device gets the
    foreign frame before the host's own one for that counter (otherwise the host may see the
    frame, fault and hold first: also safe, but another outcome)."""
    robot, device = _start(config)
    run_pd(robot, config, 100)
    before = robot.read().position  # the last command's statuses are in: nothing in flight
    spec = bus_specs(config.backend.can)[1]
    joints = config.backend.can.buses[1].joints
    torques = tuple(75.0 if j == ELBOW else 0.0 for j in joints)
    codec = Codec()
    intruder = open_bus(spec)
    intruder.send(codec.encode(CommandSet(CommandMode.TORQUE, torques, robot._counter + 1)))
    intruder.shutdown()
    robot.write(Command.torque(np.zeros(robot.n_joints)))
    q = run_pd(robot, config, 50)
    assert len(q) == 1
    assert robot.fault.joint is None
    assert "carries a frame with the host's id 0x100 that this host did not send" in (
        robot.fault.reason
    )
    assert robot.stats.foreign[1] == 1
    robot.read()  # a round trip: the device has handled every frame sent before
    states = device.node_states()
    assert {states[j] for j in joints} == {(NodeState.HOLD, ErrorCode.SECOND_STREAM)}
    j = _j(config, ELBOW)
    assert abs(robot.read().position[j] - before[j]) < 0.01
    robot.close()


def test_device_clock_that_lags_and_catches_up_is_no_fault(config):
    """A device clock that stands still for 80 ticks (a stalled simulation) and then catches
    up with an 80 ms step, longer than clock_margin, is believed: it never ran ahead of the
    host's clock."""
    faults = StatusFaults()
    stalled = {}

    def frozen(s):
        return s._replace(time=stalled.setdefault(s.node, s.time))

    for node in config.backend.can.node_ids.values():
        for n in range(100, 180):
            faults.corrupt[(node, n)] = frozen
    robot, _ = _start(config, status_faults=faults)
    times = [s.time for s in (pd_tick(robot, config, *gains(config)) for _ in range(200))]
    assert robot.fault is None
    assert max(np.diff(times)) == pytest.approx(0.080, abs=1e-6)
    robot.close()
