"""The robot's rigid-body dynamics from its MJCF (Pinocchio) against the closed-form pendulum
and two-link arm of tests/analytic.py, and models it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from tests.analytic import MODELS, Pendulum, TwoLink
from torobo.estimators import ModelError, RigidBodyDynamics

ROBOTS = [Pendulum(), TwoLink()]


IDS = ["pendulum", "two_link"]


def _dynamics(robot) -> RigidBodyDynamics:
    return RigidBodyDynamics(robot.path, robot.names)


@pytest.mark.parametrize("robot", ROBOTS, ids=IDS)
def test_dynamics_equal_closed_form(robot):
    """Pinocchio's rnea, M, C and g from the MJCF equal the hand-written dynamics."""
    d = _dynamics(robot)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, dq, ddq = rng.normal(size=(3, d.n))
        np.testing.assert_allclose(
            d.inverse_dynamics(q, dq, ddq), robot.mass(q) @ ddq + robot.bias(q, dq), atol=1e-12
        )
        np.testing.assert_allclose(d.mass_matrix(q), robot.mass(q), atol=1e-12)
        np.testing.assert_allclose(d.coriolis_matrix(q, dq), robot.coriolis(q, dq), atol=1e-12)
        np.testing.assert_allclose(d.gravity(q), robot.bias(q, 0 * q), atol=1e-12)


def test_joint_order_mismatch_is_refused():
    """Joint names in another order than the model's are refused, naming both orders."""
    with pytest.raises(ModelError, match=r"not the config's joints in config order"):
        RigidBodyDynamics(MODELS / "two_link.xml", ["joint2", "joint1"])


def test_missing_model_is_refused(tmp_path):
    """A model path that does not exist is refused with the path."""
    with pytest.raises(ModelError, match="does not exist"):
        RigidBodyDynamics(tmp_path / "nope.xml", ["joint"])
