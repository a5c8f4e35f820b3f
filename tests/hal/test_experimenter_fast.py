"""The experimenter's compiled grip (`Experimenter(fast=True)`) against the reference
(`fast=False`): the same forces, torques, anchors, grip, saturation, stiffness, wrenches and
robot trajectory, bit for bit, over guided transitions; its MuJoCo and numpy parts against
the functions they repeat."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from tests.hal.test_mujoco_experimenter import CONFIG, HOME, KD, KP, PLANNER
from torobo.hal import Command
from torobo.hal.mujoco import Effort, MujocoRobot
from torobo.hal.mujoco import grip_kernel as kernel
from torobo.hal.mujoco.experimenter import (
    Experimenter,
    HandImpedance,
    rotation_matrix,
    rotation_vector,
)


def session(fast: bool, ticks: int, free_planner: bool, **options) -> np.ndarray:
    """One row per control tick: the experimenter's values(), mean force, wrenches, the
    external torque and the robot's qpos, qvel. A PD holds the robot at home (the planner
    joints only damped when `free_planner`); the experimenter guides both hands along a
    pattern-like cycle with orientations from tick 100, phase-aligned 50 ms into the past,
    and lets go at tick ticks - 300."""
    kp, kd = KP.copy(), KD.copy()
    if free_planner:
        kp[PLANNER], kd[PLANNER] = 0.0, 1.0
    robot = MujocoRobot(CONFIG)
    robot.connect()
    robot.activate()
    experimenter = Experimenter(robot, fast=fast, **options)
    s = np.arange(21) / 20
    trajectory = HOME[PLANNER] + np.outer((1 - np.cos(2 * np.pi * s)) / 2, (0.6, -0.4, 0.6, -0.4))
    positions, orientations = experimenter.kinematics.frames(trajectory)
    rows = []
    for k in range(ticks):
        if k == 100:
            experimenter.guide(positions, robot.time - 0.05, orientations=orientations)
        if k == ticks - 300:
            experimenter.follow()
        state = robot.read()
        robot.write(Command.torque(kp * (HOME - state.position) - kd * state.velocity))
        wrenches = [np.r_[w.point, w.force, w.torque] for w in robot.applied_wrenches]
        rows.append(
            np.concatenate(
                [np.ravel(v) for v in experimenter.values().values()]
                + [[experimenter.mean_force, float(experimenter.mode)], *wrenches]
                + [np.zeros(9 * (2 - len(wrenches))), robot.external_torque]
                + [experimenter.anchors.ravel(), experimenter.hand_velocities.ravel()]
                + [experimenter.stiffness, robot.data.qpos, robot.data.qvel]
            )
        )
    robot.close()
    return np.array(rows)


@pytest.mark.parametrize(
    ("free_planner", "options"),
    [
        (True, {"effort": Effort()}),  # guided: the robot goes along
        (False, {"effort": Effort(), "impedance": HandImpedance(force_limit=15.0)}),  # clipped
        (True, {}),  # constant impedance
    ],
    ids=["person", "person-saturating", "constant"],
)
def test_fast_grip_equals_the_reference_bit_for_bit(free_planner, options):
    """1.5 s of a guided transition (ramp up, guidance with orientations, release): every
    recorded value and the robot's trajectory are the same float64 numbers."""
    fast = session(True, 1500, free_planner, **options)
    reference = session(False, 1500, free_planner, **options)
    assert np.abs(reference[:, :6]).max() > 1.0  # the hands were pulled
    if not free_planner:
        assert reference[:, kernel.SATURATED : kernel.GRIP].max() == 1.0  # and clipped
    if "effort" in options:
        assert reference[:, kernel.STIFFNESS].max() > 300.0  # and the grip firmed up
    np.testing.assert_array_equal(fast, reference)


_rotation_vector = njit(lambda m, out: kernel.rotation_vector(m, out))
_rotation_matrix = njit(lambda v, out: kernel.rotation_matrix(v[0], v[1], v[2], out))
_product = njit(lambda a, b, out, transposed: kernel._product3(a, b, out, transposed))
_dist = njit(lambda p, q: kernel._dist(p, q))


def test_kernel_parts_equal_the_functions_they_repeat():
    """Rotation vector and matrix (MuJoCo's quaternion functions), 3 x 3 products (numpy's),
    and the distance (math.dist) are the same numbers on random inputs."""
    rng = np.random.default_rng(7)
    out3, out33 = np.zeros(3), np.zeros((3, 3))
    for _ in range(500):
        v = rng.normal(size=3) * rng.choice([1e-6, 0.1, 1.0, 3.0])
        r = rotation_matrix(v)
        _rotation_matrix(v, out33)
        np.testing.assert_array_equal(out33, r)
        _rotation_vector(r, out3)
        np.testing.assert_array_equal(out3, rotation_vector(r))
        a, b = rng.normal(size=(2, 3, 3))
        _product(a, b, out33, False)
        np.testing.assert_array_equal(out33, a @ b)
        _product(a, b, out33, True)
        np.testing.assert_array_equal(out33, a @ b.T)
        p, q = rng.normal(size=(2, 3)) * rng.choice([1e-3, 1.0, 50.0])
        assert _dist(p, q) == math.dist(p, q)
