"""Every backend keeps the robot interface's contract (torobo_hal/robot.py): the same lifecycle,
read/write and fault checks run over each one, as ros2_control's test_component_interfaces.cpp
runs one set over its components. The backends: the test double (`NullRobot`), MuJoCo, CAN
with the virtual Torobo (python-can's virtual bus, in this process) and the master
controllers with the virtual controllers (loopback UDP, in this process). A new entry of
`torobo.hal.backends.BACKENDS` needs a rig here (a test says so).

Where backends differ the rig says how, and the check asks each for its own documented
behaviour rather than the least they share:
- what "applied" means: the double keeps the command (it has no physics); the others move;
- what losing the device is: the double has none (its faults are the caller's
  `raise_fault`), MuJoCo's is its simulation diverging, CAN's and the master controllers' is
  the device going silent (a pulled cable), which faults after `max_missed_status` ticks;
- a link the host can no longer send on: CAN enters FAULT (a state, as the interface says);
  the master-controller backend raises `NotConfirmedError` from `write()` and stays ACTIVE
  (the loop records it as the run's fault, tests/controllers/test_loop_mcc.py), and the other
  two have no link.

Deterministic: every backend runs in lockstep (time advances one control period per
`write()`, never with the wall clock); what a device thread does is waited for by the host's
own lockstep exchange. A silent device costs its `lockstep_timeout` per missed tick, set to
1 s here so a busy machine's answers are never taken for silence.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from tests.can_bench_tools import CommandFaults, faulty, gains, private_config, run_pd
from tests.mcc_tools import DroppableLinks, mcc_config
from torobo.config import RobotConfig, load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal.backends import (
    BACKENDS,
    make_robot,
    make_virtual_master_controllers,
    make_virtual_torobo,
)
from torobo.hal.can import CanRobot
from torobo.hal.errors import CommandError, LifecycleError
from torobo.hal.master_controller import MasterControllerRobot, NotConfirmedError
from torobo.hal.robot import Command, LifecycleState, Robot
from torobo.hal.testing import NullRobot

SILENT_TICK_S = 1.0  # lockstep_timeout of the wire backends: the wall clock a lost tick costs
MOVED = 0.05  # rad: the planner joints' swing under `run_pd` for 0.2 s is larger than this


@dataclass
class Rig:
    """One backend under test.

    name: its name in the registry (`null`: the test double).
    robot: not yet connected; a wire backend with its virtual device in this process, made
        by the registry's own maker (`make_virtual_*`) so that the test holds the device.
    config: its robot config (joint order, rate).
    lose_device: takes the device away while the robot is ACTIVE; the next writes fault.
    lost: what the fault's reason says then.
    moves: commands move the joints (False: the double, which keeps the command only).
    """

    name: str
    robot: Robot
    config: RobotConfig
    lose_device: Callable[[], None]
    lost: str
    moves: bool = True


def _null(tmp_path: Path) -> Rig:
    config = load_robot_config(DEFAULT_ROBOT)
    robot = NullRobot(config)
    return Rig(
        "null", robot, config, lambda: robot.raise_fault("device lost"), "device lost", False
    )


def _mujoco(tmp_path: Path) -> Rig:
    config = load_robot_config(DEFAULT_ROBOT)
    assert config.backend.mujoco.pacing == "lockstep"
    robot = make_robot(config)

    def diverge() -> None:  # an absurd torque: MuJoCo resets the state, the backend faults
        robot.apply_joint_torque("head/joint_1", 1e300)

    return Rig("mujoco", robot, config, diverge, "diverged")


def _can(tmp_path: Path) -> Rig:
    config = private_config(tmp_path, lockstep_timeout=SILENT_TICK_S, max_missed_status=0)
    device = make_virtual_torobo(config)
    return Rig("can", CanRobot(config, device=device), config, device.stop, "no status from")


def _master_controller(tmp_path: Path) -> Rig:
    config = mcc_config(tmp_path, lockstep_timeout=SILENT_TICK_S, max_missed_status=0)
    device = make_virtual_master_controllers(config)
    robot = MasterControllerRobot(config, device=device)

    def pull_a_cable() -> None:
        device.silence("left_arm")

    return Rig("master_controller", robot, config, pull_a_cable, "no status from the controller")


RIGS: dict[str, Callable[[Path], Rig]] = {
    "null": _null,
    "mujoco": _mujoco,
    "can": _can,
    "master_controller": _master_controller,
}


@pytest.fixture(params=list(RIGS))
def rig(request, tmp_path) -> Iterator[Rig]:
    made = RIGS[request.param](tmp_path)
    try:
        yield made
    finally:
        made.robot.close()


@pytest.fixture
def active(rig: Rig) -> Rig:
    rig.robot.connect()
    rig.robot.activate()
    return rig


def _zero(robot: Robot) -> Command:
    return Command.torque(np.zeros(robot.n_joints))


def test_every_registered_backend_has_a_rig():
    """The contract runs over every backend of the registry, and over the test double."""
    assert set(RIGS) == set(BACKENDS) | {"null"}


# -- lifecycle -----------------------------------------------------------------------------
def test_lifecycle_runs_in_order_and_refuses_calls_out_of_it(rig):
    """connect -> INACTIVE -> activate -> ACTIVE -> deactivate -> INACTIVE -> close ->
    CLOSED; every call out of order is a LifecycleError naming the state it needs and the one
    the robot is in, and leaves the state as it was."""
    robot = rig.robot
    assert robot.state is LifecycleState.UNCONFIGURED
    with pytest.raises(LifecycleError, match=r"read\(\) needs a connected robot; it is uncon"):
        robot.read()
    for call, needs in ((robot.activate, "inactive"), (robot.clear_fault, "fault")):
        with pytest.raises(LifecycleError, match=f"needs state {needs}, the robot is uncon"):
            call()
    with pytest.raises(LifecycleError, match=r"write\(\) needs state active, the robot is un"):
        robot.write(_zero(robot))
    assert robot.state is LifecycleState.UNCONFIGURED

    robot.connect()
    assert robot.state is LifecycleState.INACTIVE
    with pytest.raises(LifecycleError, match=r"connect\(\) needs state unconfigured, the ro"):
        robot.connect()
    with pytest.raises(LifecycleError, match=r"write\(\) needs state active, the robot is in"):
        robot.write(_zero(robot))
    robot.deactivate()  # already inactive: nothing to do
    assert robot.state is LifecycleState.INACTIVE

    robot.activate()
    assert robot.state is LifecycleState.ACTIVE
    with pytest.raises(LifecycleError, match=r"activate\(\) needs state inactive, the robot"):
        robot.activate()
    robot.write(_zero(robot))
    robot.deactivate()
    assert robot.state is LifecycleState.INACTIVE
    robot.read()  # reads go on with the motors off
    robot.activate()  # and the robot powers up again
    robot.write(_zero(robot))

    robot.close()  # from ACTIVE: deactivates first
    assert robot.state is LifecycleState.CLOSED
    with pytest.raises(LifecycleError, match=r"read\(\) needs a connected robot; it is closed"):
        robot.read()
    with pytest.raises(LifecycleError, match=r"connect\(\) needs state unconfigured, the ro"):
        robot.connect()


def test_close_is_idempotent_in_every_state(rig, tmp_path):
    """close() is safe in any state and more than once: never connected, and faulted (as
    the context manager closes on the way out)."""
    robot = rig.robot
    robot.close()  # never connected
    robot.close()
    assert robot.state is LifecycleState.CLOSED
    with RIGS[rig.name](tmp_path).robot as again:
        again.connect()
        again.activate()
        again.raise_fault("closing a faulted robot")
    assert again.state is LifecycleState.CLOSED
    again.close()


# -- read / write --------------------------------------------------------------------------
def test_read_gives_a_finite_state_in_config_order(rig):
    """read() while INACTIVE: the config's joints in its order, every array of one value per
    joint, finite, the home posture, device time zero, and time stands while only reading."""
    robot, config = rig.robot, rig.config
    robot.connect()
    assert robot.joint_names == config.joint_names
    assert robot.n_joints == len(config.joint_names)
    s = robot.read()
    for values in (s.position, s.velocity, s.torque):
        assert values.shape == (robot.n_joints,)
        assert np.isfinite(values).all()
    assert s.time == 0.0
    np.testing.assert_allclose(s.position, config.joint_array("home"), atol=1e-3)
    assert robot.read().time == 0.0


def test_a_finite_command_is_applied_one_period_per_write(active):
    """Each write() of a finite command advances device time by one control period (lockstep)
    and counts in stats.commands; the commands act: the joints follow a PD (the double keeps
    the last command, having no physics)."""
    robot, config = active.robot, active.config
    period = 1.0 / config.control.rate_hz
    q = run_pd(robot, config, 200)
    assert robot.fault is None
    assert robot.stats.commands == 200
    assert robot.read().time == pytest.approx(200 * period, abs=1e-6)
    swing = np.ptp(q[:, config.planner_indices], axis=0).max()
    if active.moves:
        assert swing > MOVED
    else:
        assert swing == 0.0
        u = np.arange(robot.n_joints, dtype=float)
        robot.write(Command.torque(u))
        np.testing.assert_array_equal(robot.last_command.value, u)


def test_a_command_for_one_joint_moves_that_joint(active):
    """Joint order on the way in and out: the home posture held by a PD, plus 5 N m on the
    last joint (a wrist, light) for 0.1 s, moves that joint (6e-2 rad in MuJoCo) three times
    as far as gravity sags any other (2e-2 rad); the double keeps the command value for
    value."""
    robot, config = active.robot, active.config
    home = config.joint_array("home")
    kp, kd = gains(config)
    bump = np.zeros(robot.n_joints)
    bump[-1] = 5.0
    for _ in range(100):
        s = robot.read()
        u = kp * (home - s.position) - kd * s.velocity + bump
        robot.write(Command.torque(u))
    if not active.moves:
        np.testing.assert_array_equal(robot.last_command.value, u)
        return
    moved = np.abs(robot.read().position - home)
    assert moved.argmax() == robot.n_joints - 1
    assert moved[-1] > 0.04


def test_a_command_of_the_wrong_shape_is_refused(active):
    """A command with one value too few is a CommandError saying the shape; nothing changes."""
    robot = active.robot
    with pytest.raises(CommandError, match=rf"expected \({robot.n_joints},\) in config order"):
        robot.write(Command.torque(np.zeros(robot.n_joints - 1)))
    assert robot.state is LifecycleState.ACTIVE
    assert robot.stats.commands == 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_command_faults_naming_the_joint(active, bad):
    """A non-finite value is never sent: FAULT naming the joint and the value; later writes
    are dropped (no error), reads go on and stay finite, deactivate() keeps the fault,
    clear_fault() returns to INACTIVE and activate() resumes."""
    robot, config = active.robot, active.config
    run_pd(robot, config, 5)
    u = np.zeros(robot.n_joints)
    u[9] = bad
    robot.write(Command.torque(u))
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == config.joint_names[9]
    assert f"non-finite torque command ({bad})" in robot.fault.reason
    assert robot.stats.commands == 5
    for _ in range(3):
        robot.write(_zero(robot))
    assert robot.stats.commands == 5
    assert np.isfinite(robot.read().position).all()
    robot.deactivate()
    assert robot.state is LifecycleState.FAULT
    robot.clear_fault()
    assert (robot.state, robot.fault) == (LifecycleState.INACTIVE, None)
    robot.activate()
    run_pd(robot, config, 5)
    assert (robot.state, robot.fault) == (LifecycleState.ACTIVE, None)


# -- faults --------------------------------------------------------------------------------
def test_a_lost_device_faults_and_the_robot_stays_safe_to_use(active):
    """The device taken away while moving: FAULT within a tick, with the backend's plain
    words and a finite device time; writes in FAULT are dropped, not raised; the first fault
    is kept; close() still releases everything."""
    robot, config = active.robot, active.config
    run_pd(robot, config, 10)
    active.lose_device()
    run_pd(robot, config, 3)
    assert robot.state is LifecycleState.FAULT
    fault = robot.fault
    assert active.lost in fault.reason
    assert np.isfinite(fault.time)
    robot.write(_zero(robot))
    robot.raise_fault("a second fault")
    assert robot.fault is fault
    robot.close()
    assert robot.state is LifecycleState.CLOSED


@pytest.mark.parametrize("name", ["can", "master_controller"])
def test_a_link_the_host_cannot_send_on(tmp_path, name):
    """The host's own link refuses to send (a bus off, a dropped TCP connection). CAN: FAULT
    naming the bus, reads go on. Master controllers: write() raises NotConfirmedError naming
    the controller and the failed send (the robot stays ACTIVE: the loop ends the run on it),
    and close(), whose deactivation fails on the same link, releases the robot and then
    raises it. MuJoCo and the double have no link."""
    if name == "can":
        config = private_config(tmp_path, lockstep_timeout=SILENT_TICK_S)
        faults = CommandFaults()
        robot = CanRobot(config, device=make_virtual_torobo(config), open_bus=faulty(faults))
        with robot:
            robot.connect()
            robot.activate()
            run_pd(robot, config, 5)
            faults.refuse_from = 0
            faults.arm()
            run_pd(robot, config, 2)
            assert robot.state is LifecycleState.FAULT
            assert "refused a frame" in robot.fault.reason
            assert np.isfinite(robot.read().position).all()
        return
    config = mcc_config(tmp_path, transport="tcp")
    links = DroppableLinks()
    robot = MasterControllerRobot(
        config, device=make_virtual_master_controllers(config), open_link=links
    )
    robot.connect()
    robot.activate()
    run_pd(robot, config, 5)
    links.drop("left_arm")
    with pytest.raises(NotConfirmedError, match=r"left_arm .*send failed"):
        run_pd(robot, config, 2)
    assert robot.state is LifecycleState.ACTIVE
    with pytest.raises(NotConfirmedError, match="send failed"):
        robot.close()
    assert robot.state is LifecycleState.CLOSED
