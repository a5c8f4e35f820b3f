"""The MuJoCo robot's parts, each without a robot: the joint map, the command bounds (fast
against the reference), the data views, the physics period, the viewer sync and the named
wrench look-up."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal import CommandMode, ConfigError
from torobo.hal.errors import SimulationRequestError
from torobo.hal.mujoco.command_bounds import CommandBounds
from torobo.hal.mujoco.data_views import DataViews
from torobo.hal.mujoco.joint_map import JointMap, at_home, load_model
from torobo.hal.mujoco.perturbation import Perturbations, constant, named_wrench
from torobo.hal.mujoco.physics_period import PhysicsPeriod
from torobo.hal.mujoco.viewer_sync import ViewerSync

CONFIG = load_robot_config(DEFAULT_ROBOT)
PERIOD = 1.0 / CONFIG.control.rate_hz


@pytest.fixture(scope="module")
def loaded():
    """The bundled model loaded and mapped."""
    return load_model(CONFIG, PERIOD)


def test_joint_map_finds_each_joint_by_name(loaded):
    """Each configured joint's qpos and dof address and motor are the model's of that name."""
    model, joints = loaded
    for i, name in enumerate(CONFIG.joint_names):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert joints.qadr[i] == model.jnt_qposadr[jid]
        assert joints.dadr[i] == model.jnt_dofadr[jid]
        assert model.actuator_trnid[joints.act[i], 0] == jid
    assert joints.substeps * model.opt.timestep == pytest.approx(PERIOD)


def test_joint_map_refuses_a_period_of_no_whole_number_of_steps(loaded):
    """A control period that is not a whole number of timesteps is a ConfigError."""
    model, _ = loaded
    with pytest.raises(ConfigError, match="not a whole number"):
        JointMap.of(model, CONFIG, 1.5 * model.opt.timestep)


def test_at_home_puts_the_joints_at_rest_at_home(loaded):
    """New data holds the home posture with zero velocity."""
    model, joints = loaded
    data = at_home(model, joints, CONFIG.joint_array("home"))
    np.testing.assert_array_equal(data.qpos[joints.qadr], CONFIG.joint_array("home"))
    assert not data.qvel.any()


def test_data_views_are_live(loaded):
    """The views see the data's own arrays, not copies."""
    model, joints = loaded
    data = at_home(model, joints, CONFIG.joint_array("home"))
    views = DataViews.of(data)
    data.qpos[0] = 0.25
    data.ctrl[0] = 1.5
    assert views.qpos[0] == 0.25
    assert views.ctrl[0] == 1.5
    assert views.bad_acceleration.number == 0


@pytest.mark.parametrize("mode", [CommandMode.TORQUE, CommandMode.POSITION])
def test_command_bounds_fast_equals_reference(mode):
    """The compiled clip gives the numpy clip's values and counts, bit for bit."""
    rng = np.random.default_rng(3)
    fast, reference = CommandBounds(CONFIG), CommandBounds(CONFIG, fast=False)
    fast.warm_up()
    n = len(CONFIG.joint_names)
    counts = {True: np.zeros(n, np.int64), False: np.zeros(n, np.int64)}
    for _ in range(50):
        value = rng.normal(0.0, 200.0 if mode is CommandMode.TORQUE else 3.0, n)
        a = fast.clip(mode, value, counts[True]).copy()
        b = reference.clip(mode, value, counts[False])
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(counts[True], counts[False])
    assert counts[True].any()


def test_command_bounds_hold_is_within_the_position_limits():
    """The safe hold's target is the position clipped to the limits."""
    bounds = CommandBounds(CONFIG)
    q = np.full(len(CONFIG.joint_names), 100.0)
    np.testing.assert_array_equal(bounds.hold(q), bounds.position_hi)


def test_physics_period_steps_one_period_and_counts_saturation(loaded):
    """One period advances time by the period; a servo torque at the limit is saturated."""
    model, joints = loaded
    data = at_home(model, joints, CONFIG.joint_array("home"))
    limit = CONFIG.joint_array("torque_limit")
    physics = PhysicsPeriod(
        model, data, joints, DataViews.of(data), Perturbations(model, data), limit
    )
    assert physics.run(servo=False) == (None, False)
    assert data.time == pytest.approx(PERIOD)
    saturated, diverged = physics.run(servo=True)
    assert not diverged
    assert not saturated.any()  # no torque yet: no motor at its limit
    zero = PhysicsPeriod(
        model, data, joints, DataViews.of(data), Perturbations(model, data), limit * 0
    )
    saturated, _ = zero.run(servo=True)
    assert saturated.all()  # every torque is at a limit of zero


def test_viewer_sync_without_a_viewer_does_nothing():
    """No viewer: sync and close are no-ops."""
    viewer = ViewerSync()
    viewer.sync()
    viewer.close()
    assert viewer.handle is None


def test_viewer_sync_forgets_a_closed_viewer():
    """A viewer whose window was closed is let go of at the next sync."""

    class Closed:
        def is_running(self):
            return False

    viewer = ViewerSync()
    viewer.handle = Closed()
    viewer.sync()
    assert viewer.handle is None


def test_named_wrench_finds_a_site_or_body_and_names_the_known_ones(loaded):
    """A site's wrench acts on its body; an unknown name lists the model's names."""
    model, _ = loaded
    site = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, 0)
    hook = constant(np.array([1.0, 0.0, 0.0]))
    wrench = named_wrench(model, hook, site=site, body=None, start=0.0, duration=1.0)
    assert wrench.target == f"site:{site}"
    assert wrench.body == model.site_bodyid[0]
    with pytest.raises(SimulationRequestError, match=f"sites: .*{site}"):
        named_wrench(model, hook, site="nowhere", body=None, start=0.0, duration=1.0)
    with pytest.raises(SimulationRequestError, match="exactly one"):
        named_wrench(model, hook, site=site, body="x", start=0.0, duration=1.0)
