"""The simulated joint sensors' fast path (one draw, one compiled kernel) against their numpy
code: the same float64 readings and the same random stream, alone and behind the MuJoCo
backend, which also clips and counts commands the same way."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.config import load_robot_config, override
from torobo.configs import DEFAULT_ROBOT
from torobo.hal import Command
from torobo.hal.config import SensorConfig
from torobo.hal.mujoco import MujocoRobot
from torobo.hal.mujoco.sensors import JointSensors

CONFIGS = {
    "bundled": SensorConfig(),
    "all noisy": SensorConfig(
        position_noise_std=1e-4,
        velocity_noise_std=0.01,
        torque_noise_std=0.1,
        position_resolution=1e-4,
        torque_resolution=0.02,
    ),
    "noiseless": SensorConfig(position_noise_std=0.0, velocity_noise_std=0.0, torque_noise_std=0.0),
}


@pytest.mark.parametrize("config", CONFIGS.values(), ids=CONFIGS.keys())
def test_fast_sensors_equal_the_reference_and_keep_the_stream(config):
    """Seeded true values at scattered addresses: the same readings, bit for bit, reading
    after reading, and the generators left in the same state."""
    rng = np.random.default_rng(5)
    n = 20
    fast, reference = (JointSensors(config, 42, n, fast=f) for f in (True, False))
    position_index = rng.permutation(30)[:n].astype(np.intp)
    index = rng.permutation(25)[:n].astype(np.intp)
    for _ in range(200):
        qpos, qvel, qfrc = rng.normal(size=30), rng.normal(size=25), 10 * rng.normal(size=25)
        rows = fast.measure_at(qpos, qvel, qfrc, position_index, index)
        expected = reference.measure(qpos[position_index], qvel[index], qfrc[index])
        for got, want in zip(rows, expected, strict=True):
            np.testing.assert_array_equal(got, want)
    assert fast._rng.standard_normal() == reference._rng.standard_normal()


def test_fast_mujoco_robot_equals_the_reference():
    """Two robots from one seeded config driven by the same commands (clipped at times): the
    same readings bit for bit, the same clip counts, readings that cannot be changed."""
    config = override(load_robot_config(DEFAULT_ROBOT), {"backend.mujoco.seed": 3})
    robots = [MujocoRobot(config, fast=f) for f in (True, False)]
    limit = config.joint_array("torque_limit")
    rng = np.random.default_rng(0)
    for robot in robots:
        robot.connect()
        robot.activate()
    try:
        for _ in range(300):
            command = Command.torque(0.6 * limit * rng.normal(size=limit.size))
            fast, reference = (robot.read() for robot in robots)
            assert fast.time == reference.time
            for name in ("position", "velocity", "torque"):
                np.testing.assert_array_equal(getattr(fast, name), getattr(reference, name))
                assert not getattr(fast, name).flags.writeable
            for robot in robots:
                robot.write(command)
        np.testing.assert_array_equal(robots[0].stats.clamped, robots[1].stats.clamped)
        assert robots[0].stats.clamped.sum() > 0
        np.testing.assert_array_equal(robots[0].external_torque, robots[1].external_torque)
    finally:
        for robot in robots:
            robot.close()
