"""The CAN backend against the virtual Torobo on python-can's virtual bus (one process, as
python-canopen tests a client against a simulated node): lifecycle and fault semantics of the
MuJoCo backend, closed loops that track the direct MuJoCo backend, limits on every command."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.can_bench_tools import (
    BusSniffer,
    command_values,
    private_config,
    reference_motion,
    run_pd,
)
from torobo.config import load_robot_config
from torobo.hal.backends import make_robot, make_virtual_torobo
from torobo.hal.can import CanRobot, DeviceNotReadyError
from torobo.hal.can.messages import ErrorCode, NodeState
from torobo.hal.errors import LifecycleError
from torobo.hal.mujoco import MujocoRobot
from torobo.hal.robot import Command, LifecycleState

ROOT = Path(__file__).resolve().parents[2]
TORQUE_TOLERANCE = 1e-4  # rad: two encoder steps of the simulated 17-bit encoder (4.8e-5 rad)
POSITION_TOLERANCE = 2e-3  # rad: the device's servo runs once per period, MuJoCo's implicitly


@pytest.fixture
def config(tmp_path):
    """The CAN robot on private virtual buses, lockstep."""
    return private_config(tmp_path)


def _pair(config):
    device = make_virtual_torobo(config)
    return CanRobot(config, device=device), device


def _states(device) -> set:
    return set(device.node_states().values())


def _held(device, within_s: float = 10.0) -> set:
    """The nodes' states once every node holds, or as they are after `within_s` [s]: a
    faulting host sends its hold without waiting for an answer, so the device's thread may
    not have handled it yet when the host's write returns (the bound only ends a hang)."""
    deadline = time.monotonic() + within_s
    while _states(device) != {(NodeState.HOLD, ErrorCode.HOST_HOLD)}:
        if time.monotonic() > deadline:
            break
        time.sleep(0.001)
    return _states(device)


def test_lifecycle_over_the_bus(config):
    """connect disables every node, activate enables them, write advances one period,
    read alone does not (lockstep), deactivate disables, close stops the device."""
    robot, device = _pair(config)
    with pytest.raises(LifecycleError):
        robot.read()
    robot.connect()
    assert robot.state is LifecycleState.INACTIVE
    assert _states(device) == {(NodeState.DISABLED, ErrorCode.NONE)}
    s0 = robot.read()
    np.testing.assert_allclose(s0.position, config.joint_array("home"), atol=1e-4)
    assert robot.read().time == s0.time == 0.0
    with pytest.raises(LifecycleError, match="write\\(\\) needs state active"):
        robot.write(Command.torque(np.zeros(robot.n_joints)))
    robot.activate()
    assert _states(device) == {(NodeState.ENABLED, ErrorCode.NONE)}
    robot.write(Command.torque(np.zeros(robot.n_joints)))
    assert robot.read().time == pytest.approx(0.001)
    robot.deactivate()
    assert robot.state is LifecycleState.INACTIVE
    robot.read()  # the device has handled every frame sent before this read's SYNC
    assert _states(device) == {(NodeState.DISABLED, ErrorCode.NONE)}
    robot.close()
    assert robot.state is LifecycleState.CLOSED
    assert device._thread is None
    robot.close()  # twice is fine


@pytest.mark.integration
def test_torque_loop_tracks_direct_mujoco(config):
    """A PD loop in torque mode over the bus follows the direct MuJoCo backend's trajectory
    within two encoder steps (1e-4 rad) for 1.5 s: the bus adds only its 1 urad quantization."""
    robot, _ = _pair(config)
    direct = MujocoRobot(load_robot_config(config.path))
    runs = []
    for r in (robot, direct):
        r.connect()
        r.activate()
        runs.append(run_pd(r, config, 1500))
        assert r.fault is None
        r.close()
    over_can, in_mujoco = runs
    assert over_can.shape == in_mujoco.shape == (1500, 20)
    assert np.ptp(in_mujoco, axis=0).max() > 0.4  # the arms really moved
    assert np.abs(over_can - in_mujoco).max() <= TORQUE_TOLERANCE


@pytest.mark.integration
def test_position_mode_tracks_direct_mujoco(config):
    """Position targets over the bus (the device's position loop) follow the direct MuJoCo
    backend's POSITION mode within 2e-3 rad for 1 s."""
    robot, _ = _pair(config)
    direct = MujocoRobot(load_robot_config(config.path))
    runs = []
    for r in (robot, direct):
        r.connect()
        r.activate()
        q = []
        for _ in range(1000):
            s = r.read()
            r.write(Command.position(reference_motion(config, s.time)))
            q.append(s.position)
        assert r.fault is None
        r.close()
        runs.append(np.array(q))
    assert np.ptp(runs[1], axis=0).max() > 0.2  # the arms really moved
    assert np.abs(runs[0] - runs[1]).max() <= POSITION_TOLERANCE


def test_commands_outside_limits_never_reach_the_bus(config):
    """Commands past the torque or position limits are clipped on the host and counted; the
    frames on the bus stay within every joint's limits."""
    robot, device = _pair(config)
    sniffer = BusSniffer(config)
    limit = config.joint_array("torque_limit")
    lo = np.array([j.position_limits[0] for j in config.joints.values()])
    robot.connect()
    robot.activate()
    robot.read()
    robot.write(Command.torque(3 * limit))  # every joint over its limit
    robot.read()
    robot.write(Command.position(lo - 1.0))  # every joint below its lower limit
    robot.read()
    assert list(robot.stats.clamped) == [2] * 20
    assert robot.fault is None
    assert _states(device) == {(NodeState.ENABLED, ErrorCode.NONE)}  # nothing past a limit
    seen = command_values(sniffer.frames(), config)
    robot.close()
    sniffer.close()
    for i, j in enumerate(config.joint_names):
        (tmode, torque), (pmode, position) = seen[j]
        assert tmode.value == "torque"
        assert torque <= limit[i] + 1e-9
        assert torque == pytest.approx(limit[i], abs=1e-4)
        assert pmode.value == "position"
        assert position >= lo[i] - 1e-9
        assert position == pytest.approx(lo[i], abs=1e-6)


def test_non_finite_command_faults_and_the_device_holds(config):
    """A NaN command faults the robot naming the joint; every node holds (asked by the
    host), writes in FAULT still advance time, the arms stay put; clear_fault and activate
    resume."""
    robot, device = _pair(config)
    robot.connect()
    robot.activate()
    run_pd(robot, config, 100)
    u = np.zeros(robot.n_joints)
    u[9] = np.nan
    robot.write(Command.torque(u))
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == "left_arm/joint_4"
    assert "non-finite torque command" in robot.fault.reason
    assert _held(device) == {(NodeState.HOLD, ErrorCode.HOST_HOLD)}
    before = robot.read()
    for _ in range(500):
        robot.write(Command.torque(np.zeros(robot.n_joints)))  # dropped; time passes
    after = robot.read()
    assert after.time == pytest.approx(before.time + 0.5)
    assert np.abs(after.position - before.position).max() < 0.1  # held (gravity sag g/kp)
    assert np.abs(after.velocity).max() < 0.1  # settling, not falling
    robot.deactivate()  # in FAULT the hold stays
    robot.read()
    assert _states(device) == {(NodeState.HOLD, ErrorCode.HOST_HOLD)}
    robot.clear_fault()
    assert robot.state is LifecycleState.INACTIVE
    assert robot.fault is None
    assert _states(device) == {(NodeState.DISABLED, ErrorCode.NONE)}
    robot.activate()
    run_pd(robot, config, 50)
    assert robot.fault is None
    robot.close()


def test_connect_without_device_says_what_to_check(tmp_path):
    """With nobody on the buses connect fails after connect_timeout, naming the silent
    nodes and what to check. The 30 s only bound a hang (a busy machine may take seconds)."""
    config = private_config(tmp_path, connect_timeout=0.2)
    robot = CanRobot(config)
    t0 = time.perf_counter()
    with pytest.raises(DeviceNotReadyError) as info:
        robot.connect()
    assert 0.2 <= time.perf_counter() - t0 < 30
    msg = str(info.value)
    assert "no heartbeat within 0.2 s from torso/joint_1 (node 1 on bus 0 (virtual" in msg
    assert "is the robot powered (or `torobo device` running)" in msg
    assert robot.state is LifecycleState.UNCONFIGURED


def test_connect_finds_a_hold_latched_before(config):
    """A second host connecting to nodes that still hold after the first host's fault starts
    in FAULT with the nodes' reason; clear_fault acknowledges it."""
    device = make_virtual_torobo(config)
    device.start()
    try:
        first = CanRobot(config)
        first.connect()
        first.activate()
        first.write(Command.torque(np.full(first.n_joints, np.inf)))
        assert first.state is LifecycleState.FAULT
        first.close()  # leaves the nodes holding
        second = CanRobot(config)
        second.connect()
        assert second.state is LifecycleState.FAULT
        assert "holds from before (and 19 more joints)" in second.fault.reason
        assert "the host asked it to hold" in second.fault.reason
        second.clear_fault()
        second.activate()
        assert second.state is LifecycleState.ACTIVE
        second.close()
    finally:
        device.stop()


def test_make_robot_starts_the_virtual_device(tmp_path):
    """make_robot on a CAN config with `device: virtual` gives a CanRobot that starts and
    stops its virtual Torobo itself: the stack needs nothing else."""
    config = private_config(tmp_path, device="virtual")
    with make_robot(config) as robot:
        assert isinstance(robot, CanRobot)
        robot.connect()
        robot.activate()
        run_pd(robot, config, 20)
        assert robot.read().time == pytest.approx(0.02)
    assert robot.state is LifecycleState.CLOSED


def test_realtime_device_follows_the_wall_clock_and_its_watchdog_holds(tmp_path):
    """pacing realtime: device time advances and is never ahead of the wall clock; when the
    host stops sending commands the watchdog latches a hold, and the host's next read reports
    it. Load-proof: the host holds home through the device's position loop (a host-side torque
    PD is not stable with a real-time round trip, docs/can.md), every bound on time holds at
    any pace (nothing asks how far behind a starved thread may fall; a status later than the
    schema's longest status timeout, 50 ms, is held over, 50 in a row), a host starved past the
    watchdog may only meet that same hold, and the quiet host waits for the hold and for a
    read that reports it as events (the 30 s only bound a hang)."""
    config = private_config(
        tmp_path, pacing="realtime", status_timeout=0.05, max_missed_status=50, watchdog_timeout=0.1
    )
    period = 1.0 / config.control.rate_hz
    robot, device = _pair(config)
    started = time.perf_counter()  # at or before the device's anchor of its time 0
    robot.connect()
    robot.activate()
    home = Command.position(config.joint_array("home"))
    t0 = robot.read().time
    while (s := robot.read()).time - t0 < 0.3:
        assert s.time <= time.perf_counter() - started + period  # never ahead
        assert time.perf_counter() - started < 30, "the device's time stopped"
        robot.write(home)
        time.sleep(0.002)
    starved = robot.fault is not None  # the watchdog fired while the host still sent
    if starved:  # the device held, nothing else (the host then asked the rest to hold)
        assert "holds: its watchdog fired" in robot.fault.reason
    np.testing.assert_allclose(s.position, config.joint_array("home"), atol=0.1)
    quiet = time.perf_counter()  # the host goes quiet
    while {state for state, _ in _states(device)} != {NodeState.HOLD}:
        assert time.perf_counter() - quiet < 30, f"no watchdog hold: {_states(device)}"
        time.sleep(0.01)
    if not starved:
        assert _states(device) == {(NodeState.HOLD, ErrorCode.WATCHDOG)}
    robot.read()
    while robot.fault is None:  # a late status is held over (tolerated), not yet a report
        assert time.perf_counter() - quiet < 30, "the host's reads never report the hold"
        robot.read()
    assert robot.state is LifecycleState.FAULT
    assert "holds: its watchdog fired" in robot.fault.reason
    robot.close()

# A host that leaves its real-time virtual Torobo running as the interpreter exits. Its first
# exit hook (the last to run) lists the device threads still alive by then.
LEFT_RUNNING = """
import atexit, pathlib, sys, threading
atexit.register(lambda: print("alive at exit:", [t.name for t in threading.enumerate()
                                                 if t.name.startswith("virtual-torobo")]))
from tests.can_bench_tools import private_config
from torobo.hal.can import CanRobot
from torobo.hal.backends import make_virtual_torobo
config = private_config(pathlib.Path(sys.argv[1]), pacing="realtime", status_timeout=0.05)
robot = CanRobot(config, device=make_virtual_torobo(config))
robot.connect()
robot.activate()
print("running", robot.read().time >= 0, flush=True)
"""


@pytest.mark.integration
def test_a_device_left_running_is_stopped_at_exit(tmp_path):
    """A host that never closes its real-time virtual Torobo (a test that failed before its
    close) exits cleanly: the device's daemon thread is stopped at exit, before finalization
    (left stepping MuJoCo, it crashed pytest with a segmentation fault at exit). Load-proof:
    the exit hooks run in a fixed order, and only a hang is bounded (120 s)."""
    run = subprocess.run(
        [sys.executable, "-c", LEFT_RUNNING, str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines() == ["running True", "alive at exit: []"]
