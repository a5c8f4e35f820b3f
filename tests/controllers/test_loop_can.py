"""The stack's control loop (excess-torque estimator, gain fusion, safety limiter, PID with
gravity feedforward, a replayed planner) over the virtual CAN bus records the same run as on
the direct MuJoCo backend."""

from __future__ import annotations

import numpy as np
import pytest

from tests.can_bench_tools import private_config
from torobo.build import build_dynamics, build_estimator, build_law, build_watchdog
from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.law.feedforward import ModelFeedforward
from torobo.controllers.planners.replay import ReplayPlanner
from torobo.controllers.recording.recorder import Recorder, load_run
from torobo.controllers.runtime.clock import Lockstep
from torobo.controllers.runtime.loop import ControlLoop
from torobo.hal.backends import make_virtual_torobo
from torobo.hal.can import CanRobot
from torobo.hal.mujoco import MujocoRobot

pytestmark = pytest.mark.integration

POSITION_TOLERANCE = 2e-4  # rad: a few steps of the simulated encoder (4.8e-5 rad)
TORQUE_TOLERANCE = 0.05  # N m: estimated excess torque, against a deadband of 0.5 N m


def _run(config, robot, folder) -> object:
    """Two seconds of the loop in lockstep, built from the config's parts, recorded."""
    home = config.joint_array("home")[config.planner_indices]
    steps = np.arange(20)[:, None]
    trajectory = home + 0.25 * np.sin(2 * np.pi * steps / 20 + np.arange(4))  # 2 s cycle
    dynamics = build_dynamics(config)
    loop = ControlLoop(
        robot,
        ReplayPlanner(trajectory),
        build_estimator(config, dynamics),
        build_law(config),
        planner_every=config.planner_period_ticks,
        watchdog=build_watchdog(config),
        # the bundled robot's torque command with gravity feedforward
        feedforward=ModelFeedforward(dynamics, config.planner_indices, np.ones(4), False),
        clock=Lockstep(),  # the CAN robot's virtual device steps once per write, in lockstep
        recorder=Recorder(folder, {"backend": config.backend.type}),
        stop_hold_s=config.safety.stop_hold_s,
    )
    robot.connect()
    result = loop.run(2.0)
    robot.close()
    assert result.status == "completed", result.reason
    return load_run(folder)


def test_stack_loop_over_can_records_the_direct_mujoco_run(tmp_path):
    """2 s of the full loop: joint angles within 2e-4 rad and estimated excess torques within
    0.05 N m of the direct MuJoCo run, tick by tick; the arms move by tenths of a radian."""
    can_config = private_config(tmp_path)
    direct_config = load_robot_config(DEFAULT_ROBOT)
    over_can = _run(
        can_config, CanRobot(can_config, device=make_virtual_torobo(can_config)), tmp_path / "can"
    )
    direct = _run(direct_config, MujocoRobot(direct_config), tmp_path / "mujoco")
    q_can, q_direct = over_can.signal("q"), direct.signal("q")
    assert q_can.shape == q_direct.shape == (2000, 20)
    assert np.ptp(q_direct[:, direct_config.planner_indices], axis=0).min() > 0.3
    assert np.abs(q_can - q_direct).max() <= POSITION_TOLERANCE
    assert np.abs(over_can.signal("tau_ext") - direct.signal("tau_ext")).max() <= TORQUE_TOLERANCE
    np.testing.assert_allclose(over_can.ticks["time"], direct.ticks["time"], atol=1e-9)
