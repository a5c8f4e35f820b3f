"""The stack's control loop through the master controllers (virtual, in this process, over
loopback UDP) records the same run as on the direct MuJoCo backend, with the compliance on
the host (current references) and on the controllers (external force following with the
stack's law), and a push moves the arm the same way on either side."""

from __future__ import annotations

import numpy as np
import pytest

from tests.mcc_tools import DroppableLinks, mcc_config
from torobo.build import build_loop, build_virtual_master_controllers
from torobo.config import load_robot_config, override
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.planners.replay import ReplayPlanner
from torobo.controllers.recording.recorder import load_run
from torobo.hal.master_controller import MasterControllerRobot, NotConfirmedError
from torobo.hal.mujoco import MujocoRobot
from torobo.hal.robot import LifecycleState

pytestmark = pytest.mark.integration

POSITION_TOLERANCE = 2e-4  # rad: a few steps of the simulated encoder (4.8e-5 rad)
TORQUE_TOLERANCE = 0.05  # N m: estimated excess torque, against a deadband of 0.5 N m
PUSH = {"controller.k_p": 0.004}  # rad per N m: the arm yields to a push


def _trajectory(config) -> np.ndarray:
    home = config.joint_array("home")[config.planner_indices]
    steps = np.arange(20)[:, None]
    return home + 0.25 * np.sin(2 * np.pi * steps / 20 + np.arange(4))  # 2 s cycle


def _run(config, robot, folder, seconds: float = 2.0, push=None):
    """The loop in lockstep as `torobo run` builds it, recorded; `push(robot)` starts a
    push on the simulation (given the robot that holds it)."""
    robot.connect()
    if push is not None:
        push()
    loop = build_loop(config, robot, ReplayPlanner(_trajectory(config)), folder=folder)
    result = loop.run(seconds)
    robot.close()
    assert result.status == "completed", result.reason
    return load_run(folder)


def _direct(tmp_path, settings=None, push=None):
    config = load_robot_config(DEFAULT_ROBOT)
    if settings:
        config = override(config, settings)
    robot = MujocoRobot(config)
    return _run(config, robot, tmp_path / "mujoco", push=(lambda: push(robot)) if push else None)


def _over_mcc(tmp_path, compliance, settings=None, push=None, **options):
    controller = {"command": "position"} if compliance == "device" else {}
    config = mcc_config(tmp_path, compliance=compliance, controller=controller, **options)
    if settings:
        config = override(config, settings)
    device = build_virtual_master_controllers(config)
    robot = MasterControllerRobot(config, device=device)
    hook = (lambda: push(device.simulation)) if push else None
    return _run(config, robot, tmp_path / compliance, push=hook)


@pytest.mark.parametrize("compliance", ["host", "device"])
def test_loop_through_the_controllers_records_the_direct_mujoco_run(tmp_path, compliance):
    """2 s of the full loop at 1 kHz: joint angles within 2e-4 rad and estimated excess
    torques within 0.05 N m of the direct MuJoCo run, tick by tick; the arms move by tenths
    of a radian."""
    over = _over_mcc(tmp_path, compliance)
    direct = _direct(tmp_path)
    q, q_direct = over.signal("q"), direct.signal("q")
    assert q.shape == q_direct.shape == (2000, 20)
    assert np.ptp(q_direct[:, [6, 9, 13, 16]], axis=0).min() > 0.3
    assert np.abs(q - q_direct).max() <= POSITION_TOLERANCE
    assert np.abs(over.signal("tau_ext") - direct.signal("tau_ext")).max() <= TORQUE_TOLERANCE
    np.testing.assert_allclose(over.ticks["time"], direct.ticks["time"], atol=1e-9)


def _push(robot) -> None:
    """20 N on the right hand, sideways and down, from 0.3 s to 1.5 s."""
    robot.apply_wrench([0.0, -20.0, -20.0], site="right_arm/hand", start=0.3, duration=1.2)


@pytest.mark.parametrize("compliance", ["host", "device"])
def test_a_push_moves_the_arm_the_same_way_on_either_side(tmp_path, compliance):
    """With k_p = 0.004 rad/(N m) a 1.2 s push on the right hand moves the right arm by more
    than 0.05 rad (0.073 measured); with the compliance on the host or in the controllers, the arm
    moves as in the direct MuJoCo run with the host's law, within 2e-4 rad."""
    over = _over_mcc(tmp_path, compliance, settings=PUSH, push=_push)
    direct = _direct(tmp_path, settings=PUSH, push=_push)
    calm = _direct(tmp_path / "calm", settings=PUSH)
    right = [13, 16]
    moved = np.abs(direct.signal("q")[:, right] - calm.signal("q")[:, right]).max()
    assert moved > 0.05
    assert np.abs(over.signal("q") - direct.signal("q")).max() <= POSITION_TOLERANCE


def test_device_side_compliance_with_the_host_at_100_hz(tmp_path):
    """The controllers run the law at 1 kHz while the host ticks at 100 Hz (as the vendor's
    driver): under the push, every 10th millisecond's angles are those of the direct
    1 kHz run with the host's law, within 2e-4 rad."""
    settings = {**PUSH, "control.rate_hz": 100.0, "estimator.observer_gain": 50.0}
    over = _over_mcc(tmp_path, "device", settings=settings, push=_push)
    direct = _direct(tmp_path, settings=PUSH, push=_push)
    q = over.signal("q")
    assert q.shape == (200, 20)
    assert np.abs(q - direct.signal("q")[::10]).max() <= POSITION_TOLERANCE


def test_a_link_that_drops_mid_run_records_the_fault(tmp_path):
    """The TCP link to one controller drops at tick 200: the run ends in a fault naming the
    controller and the failed send, deactivating at the end fails on the same link and is
    said after it, run.json holds that status (not `running`), and closing the robot still
    releases the links and the virtual controllers."""
    config = mcc_config(tmp_path, transport="tcp")
    device = build_virtual_master_controllers(config)
    links = DroppableLinks()
    robot = MasterControllerRobot(config, device=device, open_link=links)
    robot.connect()

    class Pull:
        signals = ()

        def __call__(self, tick):
            if tick.index == 200:
                links.drop("left_arm")

    folder = tmp_path / "run"
    loop = build_loop(config, robot, ReplayPlanner(_trajectory(config)), folder=folder,
                      hooks=[Pull()])  # fmt: skip
    result = loop.run(0.5)
    port = links.links["left_arm"].spec.port
    dropped = f"left_arm (tcp 127.0.0.1:{port}): send failed: [Errno 32] Broken pipe"
    assert result.status == "fault"
    assert result.reason.startswith(dropped)
    assert f"; then deactivating the robot at the end of the run failed: {dropped}" in (
        result.reason
    )
    meta = load_run(folder).meta
    assert (meta["status"], meta["reason"]) == ("fault", result.reason)
    with pytest.raises(NotConfirmedError, match="send failed"):
        robot.close()
    assert robot.state is LifecycleState.CLOSED
    assert device._thread is None  # the virtual controllers stopped
