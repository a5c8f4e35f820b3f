"""The MuJoCo backend behind the HAL: lifecycle, torque and position modes, sensors, faults,
perturbations with their ground truth, pacing, and the backend factory."""

from __future__ import annotations

import logging
import re
import time

import mujoco
import numpy as np
import pytest

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT, ROBOTS_DIR
from torobo.hal import Command, ConfigError, LifecycleError, LifecycleState
from torobo.hal.backends import make_robot
from torobo.hal.config import ControlConfig, SensorConfig
from torobo.hal.mujoco import MujocoRobot, Wrench

CONFIG = load_robot_config(DEFAULT_ROBOT)
QUIET = CONFIG.model_copy(update={"sensors": SensorConfig()})  # noise-free sensors
HOME = CONFIG.joint_array("home")
KP = np.array([j.pid.kp for j in CONFIG.joints.values()])
KD = np.array([j.pid.kd for j in CONFIG.joints.values()])
LIMIT = CONFIG.joint_array("torque_limit")
J = {name: i for i, name in enumerate(CONFIG.joint_names)}


def with_mujoco(config, **options):
    """`config` with some backend.mujoco options changed."""
    mujoco_options = config.backend.mujoco.model_copy(update=options)
    backend = config.backend.model_copy(update={"mujoco": mujoco_options})
    return config.model_copy(update={"backend": backend})


@pytest.fixture
def robot():
    """A connected, active, noise-free simulated Torobo at home."""
    r = MujocoRobot(QUIET)
    r.connect()
    r.activate()
    yield r
    r.close()


def dof_index(robot: MujocoRobot) -> np.ndarray:
    """MuJoCo dof address of every joint, config order (computed from names, independently)."""
    return np.array([robot.model.joint(n).dofadr[0] for n in robot.joint_names])


class Gravity:
    """Gravity torque [N m] at joint angles q (config order) of a robot's model, from MuJoCo in
    a separate MjData (independent of the backend's state)."""

    def __init__(self, robot: MujocoRobot) -> None:
        self.model = robot.model
        self.data = mujoco.MjData(robot.model)
        self.qadr = np.array([robot.model.joint(n).qposadr[0] for n in robot.joint_names])
        self.dofs = dof_index(robot)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        self.data.qpos[self.qadr] = q
        mujoco.mj_forward(self.model, self.data)
        return self.data.qfrc_bias[self.dofs].copy()


def gravity(robot: MujocoRobot, q: np.ndarray) -> np.ndarray:
    """Gravity torque [N m] at q (config order), for one-off checks."""
    return Gravity(robot)(q)


def pd_hold(robot: MujocoRobot, target: np.ndarray, seconds: float) -> float:
    """Run a PD with gravity compensation to `target` for `seconds`; return the largest
    position error [rad] seen in the readings."""
    worst, g = 0.0, Gravity(robot)
    for _ in range(round(seconds / robot.period)):
        s = robot.read()
        worst = max(worst, float(np.abs(s.position - target).max()))
        u = KP * (target - s.position) - KD * s.velocity + g(s.position)
        robot.write(Command.torque(u))
    return worst


# -- lifecycle -----------------------------------------------------------------------------
def test_write_before_activate_is_refused():
    """write() while INACTIVE raises LifecycleError saying the robot must be active."""
    r = MujocoRobot(QUIET)
    r.connect()
    with pytest.raises(
        LifecycleError, match="write\\(\\) needs state active, the robot is inactive"
    ):
        r.write(Command.torque(np.zeros(r.n_joints)))
    r.close()


def test_read_while_inactive_gives_home_at_rest():
    """After connect() the robot reads its home posture at rest, time 0, zero motor torque."""
    r = MujocoRobot(QUIET)
    with pytest.raises(LifecycleError, match="read\\(\\) needs a connected robot"):
        r.read()
    r.connect()
    s = r.read()
    assert s.time == 0.0
    np.testing.assert_allclose(s.position, HOME, atol=1e-12)
    np.testing.assert_array_equal(s.velocity, 0.0)
    np.testing.assert_array_equal(s.torque, 0.0)
    r.close()


def test_close_is_idempotent_and_ends_reading(robot):
    """close() may be called twice; reading after it is a LifecycleError."""
    robot.close()
    robot.close()
    assert robot.state is LifecycleState.CLOSED
    with pytest.raises(LifecycleError, match="needs a connected robot; it is closed"):
        robot.read()


def test_clear_fault_returns_to_inactive_and_can_resume(robot):
    """A faulted robot goes back to INACTIVE on clear_fault(), and activates again."""
    robot.raise_fault("test fault")
    assert robot.state is LifecycleState.FAULT
    robot.clear_fault()
    assert robot.state is LifecycleState.INACTIVE
    assert robot.fault is None
    robot.activate()
    robot.write(Command.torque(np.zeros(robot.n_joints)))
    assert robot.state is LifecycleState.ACTIVE


def test_inactive_robot_is_unpowered_and_sags(robot):
    """After deactivate() the motors give zero torque: advanced in time, the arms fall."""
    pd_hold(robot, HOME, 0.05)
    robot.deactivate()
    robot.advance(0.2)
    s = robot.read()
    np.testing.assert_array_equal(s.torque, 0.0)
    assert s.position[J["right_arm/joint_1"]] < HOME[J["right_arm/joint_1"]] - 0.05


def test_joint_order_is_the_config_order(write_config, robot_yaml):
    """With the joints listed in reverse, readings and commands follow the config order."""
    robot_yaml["joints"] = dict(reversed(list(robot_yaml["joints"].items())))
    robot_yaml["sensors"] = {}
    config = load_robot_config(write_config(robot_yaml))
    r = MujocoRobot(config)
    r.connect()
    np.testing.assert_allclose(r.read().position, config.joint_array("home"), atol=1e-12)
    r.activate()
    u = np.zeros(r.n_joints)
    u[config.joint_names.index("left_arm/joint_4")] = 7.0
    r.write(Command.torque(u))
    assert r.data.qfrc_actuator[r.model.joint("left_arm/joint_4").dofadr[0]] == pytest.approx(7.0)
    assert r.read().torque[config.joint_names.index("left_arm/joint_4")] == pytest.approx(7.0)
    r.close()


def test_geared_or_dynamic_actuator_is_refused(write_config, robot_yaml):
    """A joint whose actuator is geared (commands would not be joint torques) is refused at
    connect() with a ConfigError naming the joint."""
    path = write_config(robot_yaml)
    model = path.parent / "torobo.xml"
    xml = model.read_text().replace(
        '<motor name="left_arm/joint_4" joint="left_arm/joint_4"',
        '<motor name="left_arm/joint_4" joint="left_arm/joint_4" gear="2"',
    )
    model.write_text(xml)
    r = MujocoRobot(load_robot_config(path))
    with pytest.raises(
        ConfigError,
        match=re.escape("joints.left_arm/joint_4: its actuator in torobo.xml must be a direct"),
    ):
        r.connect()


# -- torque control, perturbations, ground truth -------------------------------------------
def test_pd_holds_home_against_gravity():
    """A PD with gravity compensation holds home within 2e-4 rad for 2 s (noisy sensors)."""
    r = MujocoRobot(CONFIG)
    r.connect()
    r.activate()
    assert pd_hold(r, HOME, 2.0) < 2e-4
    np.testing.assert_allclose(r.true_state().position, HOME, atol=2e-4)
    r.close()


def test_external_joint_torque_changes_measured_torque_by_minus_it(robot):
    """Static equilibrium under a +5 N m push on right_arm/joint_4 (positive along its axis):
    motor torque + external torque = gravity, so the measured torque changes by -5 N m (plus
    the gravity change of the 0.02 rad deflection), and the ground truth reports +5 N m."""
    pd_hold(robot, HOME, 0.3)
    before = robot.read()
    j = J["right_arm/joint_4"]
    robot.apply_joint_torque("right_arm/joint_4", 5.0)
    pd_hold(robot, HOME, 1.5)
    after = robot.read()
    expected = np.zeros(robot.n_joints)
    expected[j] = 5.0
    np.testing.assert_array_equal(robot.external_torque, expected)
    # static balance at the deflected posture (to the settling left after 1.5 s)
    np.testing.assert_allclose(after.torque, gravity(robot, after.position) - expected, atol=2e-3)
    assert after.position[j] > before.position[j] + 0.01  # pushed in +q, yields in +q
    delta = after.torque - before.torque
    assert delta[j] == pytest.approx(-5.0, abs=0.2)


def test_joint_torque_acts_for_its_window(robot):
    """A joint torque from t=0.010 s for 0.020 s acts in exactly the 20 physics steps between."""
    robot.apply_joint_torque("left_arm/joint_1", -3.0, duration=0.020, start=0.010)
    seen = []
    for _ in range(40):
        robot.write(Command.torque(np.zeros(robot.n_joints)))
        seen.append(robot.external_torque[J["left_arm/joint_1"]])
    seen = np.array(seen)
    np.testing.assert_array_equal(seen[10:30], -3.0)
    np.testing.assert_array_equal(seen[:10], 0.0)
    np.testing.assert_array_equal(seen[30:], 0.0)
    assert robot.perturbations == ()


def test_force_at_hand_site_ground_truth_is_jacobian_transpose(robot):
    """A world-frame wrench at the right hand site: the reported external joint torque equals
    J^T [F; T] from mj_jacSite at the state of that step, computed in a separate MjData."""
    force, torque = np.array([10.0, -5.0, -20.0]), np.array([0.5, 0.0, -0.3])
    robot.apply_wrench(force, torque, site="right_arm/hand")
    check = mujoco.MjData(robot.model)
    site = robot.model.site("right_arm/hand").id
    for _ in range(5):
        q_step = robot.data.qpos.copy()  # the state this step's force is computed at
        robot.write(Command.torque(gravity(robot, robot.read().position)))
        check.qpos[:] = q_step
        mujoco.mj_kinematics(robot.model, check)
        mujoco.mj_comPos(robot.model, check)
        jacp, jacr = np.zeros((3, robot.model.nv)), np.zeros((3, robot.model.nv))
        mujoco.mj_jacSite(robot.model, check, jacp, jacr, site)
        expected = (jacp.T @ force + jacr.T @ torque)[dof_index(robot)]
        np.testing.assert_allclose(robot.external_torque, expected, atol=1e-9)
        (w,) = robot.applied_wrenches
        assert w.target == "site:right_arm/hand"
        np.testing.assert_allclose(w.point, check.site_xpos[site], atol=1e-12)
        np.testing.assert_array_equal(w.force, force)
    left = [J[n] for n in robot.joint_names if n.startswith("left_arm")]
    np.testing.assert_array_equal(robot.external_torque[left], 0.0)


def test_wrench_hook_runs_every_physics_step():
    """A spring-damper hook holding the hand is evaluated at each of the 2 physics steps of a
    2 ms control period, with the state of that step, and its wrench is the ground truth."""
    config = QUIET.model_copy(
        update={"control": ControlConfig(rate_hz=500.0, planner_rate_hz=10.0)}
    )
    r = MujocoRobot(config)
    r.connect()
    r.activate()
    site = r.model.site("left_arm/hand").id
    anchor = r.data.site_xpos[site] + np.array([0.0, 0.0, 0.05])
    times = []

    def spring(model, data):
        times.append(data.time)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
        return Wrench(200.0 * (anchor - data.site_xpos[site]) - 5.0 * vel[3:])

    r.add_wrench_hook(spring, site="left_arm/hand")
    for _ in range(50):
        r.write(Command.torque(np.zeros(r.n_joints)))
    np.testing.assert_allclose(times, np.arange(100) * 0.001, atol=1e-12)
    (w,) = r.applied_wrenches
    assert w.force[2] > 0  # the spring pulls the sagging hand up
    assert np.abs(r.external_torque).max() > 0
    r.close()


def test_perturbation_inputs_are_checked(robot):
    """Unknown joints, sites and bodies, a missing point of application and non-finite wrenches
    are refused with messages that say what is wrong."""
    with pytest.raises(ValueError, match="no joint `elbow` in the robot config"):
        robot.apply_joint_torque("elbow", 1.0)
    with pytest.raises(ValueError, match="no site `hand` in the model \\(sites: left_arm/hand"):
        robot.apply_wrench([0, 0, 1], site="hand")
    with pytest.raises(ValueError, match="no body `hand`"):
        robot.apply_wrench([0, 0, 1], body="hand")
    with pytest.raises(ValueError, match="exactly one of site= or body="):
        robot.apply_wrench([0, 0, 1])
    with pytest.raises(ValueError, match="wrench must be finite"):
        robot.apply_wrench([0, np.nan, 1], body="left_arm/hand")
    with pytest.raises(ValueError, match="duration must be >= 0 s"):
        robot.apply_joint_torque("left_arm/joint_1", 1.0, duration=-1.0)
    robot.add_wrench_hook(lambda m, d: Wrench(np.full(3, np.inf)), body="left_arm/hand")
    with pytest.raises(ValueError, match="hook returned a non-finite wrench"):
        robot.write(Command.torque(np.zeros(robot.n_joints)))


# -- commands: limits, faults, position mode -----------------------------------------------
def test_over_limit_torque_is_clamped_and_counted(robot):
    """A torque past its limit is applied at the limit and counted for that joint only."""
    u = np.zeros(robot.n_joints)
    u[J["left_arm/joint_1"]] = 1000.0
    u[J["head/joint_2"]] = -7.0
    robot.write(Command.torque(u))
    robot.write(Command.torque(u))
    counted = np.zeros(robot.n_joints, dtype=int)
    counted[[J["left_arm/joint_1"], J["head/joint_2"]]] = 2
    np.testing.assert_array_equal(robot.stats.clamped, counted)
    tau = robot.read().torque
    assert tau[J["left_arm/joint_1"]] == pytest.approx(135.0)
    assert tau[J["head/joint_2"]] == pytest.approx(-6.0)
    assert robot.stats.commands == 2


@pytest.mark.parametrize("fast", [True, False])
def test_huge_finite_command_is_clamped_and_an_infinite_one_refused(fast):
    """A finite torque whose square overflows (1e200 N m) is clamped like any other, not
    taken for a non-finite one; -inf on another joint faults naming that joint."""
    robot = MujocoRobot(QUIET, fast=fast)
    robot.connect()
    robot.activate()
    try:
        u = np.zeros(robot.n_joints)
        u[J["left_arm/joint_1"]] = 1e200
        robot.write(Command.torque(u))
        assert robot.state is LifecycleState.ACTIVE
        assert robot.stats.clamped[J["left_arm/joint_1"]] == 1
        assert robot.read().torque[J["left_arm/joint_1"]] == pytest.approx(135.0)
        u[J["head/joint_2"]] = -np.inf
        robot.write(Command.torque(u))
        assert robot.state is LifecycleState.FAULT
        assert robot.fault.joint == "head/joint_2"
        assert robot.stats.commands == 1
    finally:
        robot.close()


def test_non_finite_command_faults_and_holds_with_damping(robot):
    """A NaN command faults the backend naming the joint; in FAULT commands are dropped, time
    still passes, and the servo law clip(kp (q_fault - q) - kd dq) holds the posture."""
    pd_hold(robot, HOME, 0.1)
    q_fault = robot.true_state().position.copy()
    u = np.zeros(robot.n_joints)
    u[J["right_arm/joint_4"]] = np.nan
    robot.write(Command.torque(u))
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == "right_arm/joint_4"
    assert "non-finite torque command" in robot.fault.reason
    assert "right_arm/joint_4" in str(robot.fault)
    t = robot.time
    for _ in range(10):
        before = robot.true_state()
        robot.write(Command.torque(np.full(robot.n_joints, 50.0)))  # dropped
        law = np.clip(KP * (q_fault - before.position) - KD * before.velocity, -LIMIT, LIMIT)
        np.testing.assert_allclose(robot.read().torque, law, atol=1e-9)
    assert robot.time == pytest.approx(t + 10 * robot.period)
    assert robot.stats.commands == 100  # only the PD hold's writes were applied
    robot.advance(1.0)
    robot.deactivate()  # stays in FAULT with the hold on
    robot.advance(0.5)
    s = robot.true_state()
    droop = np.abs(gravity(robot, s.position)) / np.maximum(KP, 1e-9)
    assert np.all(np.abs(s.position - q_fault) <= droop * 1.05 + 1e-4)
    assert np.abs(s.velocity).max() < 1e-3


def test_position_mode_servo_tracks_target(robot):
    """POSITION mode runs kp (target - q) - kd dq inside MuJoCo: the elbow moves 0.3 rad to its
    target and settles where the servo balances gravity, q = target - g(q)/kp."""
    target = HOME.copy()
    j = J["right_arm/joint_4"]
    target[j] += 0.3
    for _ in range(1500):
        before = robot.true_state()
        robot.write(Command.position(target))
    law = np.clip(KP * (target - before.position) - KD * before.velocity, -LIMIT, LIMIT)
    np.testing.assert_allclose(robot.read().torque, law, atol=1e-9)
    s = robot.true_state()
    np.testing.assert_allclose(s.position, target - gravity(robot, s.position) / KP, atol=1e-4)
    assert s.position[j] - HOME[j] > 0.25  # 0.3 rad less the gravity droop 11.6 N m / kp


def test_position_target_past_limit_is_clipped_and_counted(robot):
    """A position target outside position_limits is clipped to the limit and counted."""
    target = HOME.copy()
    target[J["left_arm/joint_4"]] = 5.0
    robot.write(Command.position(target))
    assert robot.stats.clamped[J["left_arm/joint_4"]] == 1
    assert robot.data.ctrl[robot.model.actuator("left_arm/joint_4").id] == pytest.approx(2.35619)


def test_servo_torque_saturation_is_counted(robot):
    """A far position target drives the servo into its torque limit, counted per period."""
    target = HOME.copy()
    target[J["head/joint_1"]] = 2.5  # kp 30 x 2.5 rad = 75 N m > 6 N m
    for _ in range(5):
        robot.write(Command.position(target))
    assert robot.stats.saturated[J["head/joint_1"]] == 5
    assert robot.read().torque[J["head/joint_1"]] == pytest.approx(6.0)
    assert robot.stats.clamped.sum() == 0


def test_diverged_physics_is_a_fault(robot, tmp_path, monkeypatch):
    """An absurd external torque makes MuJoCo reset the state: the backend reports a fault."""
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the warning to MUJOCO_LOG.TXT in the cwd
    robot.apply_joint_torque("head/joint_1", 1e300)
    robot.write(Command.torque(np.zeros(robot.n_joints)))
    assert robot.state is LifecycleState.FAULT
    assert "diverged" in robot.fault.reason


# -- sensors ---------------------------------------------------------------------------------
def test_sensor_noise_and_quantization_statistics():
    """Readings differ from the truth by white noise of the configured std (5% over 20000
    samples) and sit on the resolution grid (position 4.8e-5 rad, torque 0.01 N m)."""
    r = MujocoRobot(CONFIG)
    r.connect()
    r.activate()
    s_cfg = CONFIG.sensors
    dq_err, tau_err, q_read, tau_read = [], [], [], []
    u = gravity(r, HOME)
    for _ in range(1000):
        r.write(Command.torque(u))
        s, true = r.read(), r.true_state()
        dq_err.append(s.velocity - true.velocity)
        tau_err.append(s.torque - true.torque)
        q_read.append(s.position)
        tau_read.append(s.torque)
    assert np.std(dq_err) == pytest.approx(s_cfg.velocity_noise_std, rel=0.05)
    # quantization adds resolution^2/12 to the noise variance
    expected = np.hypot(s_cfg.torque_noise_std, s_cfg.torque_resolution / np.sqrt(12))
    assert np.std(tau_err) == pytest.approx(expected, rel=0.05)
    for x, res in ((np.array(q_read), s_cfg.position_resolution), (np.array(tau_read), 0.01)):
        steps = x / res
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    r.close()


def test_same_seed_same_readings_and_repeated_reads_agree():
    """Two runs with one seed read identically; another seed differs; a second read() of the
    same physics state returns the same sample."""

    def run(seed: int) -> np.ndarray:
        r = MujocoRobot(with_mujoco(CONFIG, seed=seed))
        r.connect()
        r.activate()
        out = []
        for _ in range(50):
            r.write(Command.torque(np.ones(r.n_joints)))
            a, b = r.read(), r.read()
            assert a is b
            out.append(np.concatenate([a.position, a.velocity, a.torque]))
        r.close()
        return np.array(out)

    first = run(3)
    np.testing.assert_array_equal(first, run(3))
    assert not np.array_equal(first, run(4))


# -- pacing ----------------------------------------------------------------------------------
def test_realtime_pacing_tracks_the_wall_clock_and_catches_up():
    """Realtime: after every write() sim time has caught up with the wall clock since the
    anchor and is not ahead of it; after a 30 ms stall the next write() runs the missed periods
    with the held command. Load-proof: each write is bracketed by wall clock read before and
    after it (sim time within [before - anchor, after - anchor]), which holds at any pace; a
    busy machine only widens the bracket."""
    r = MujocoRobot(with_mujoco(QUIET, pacing="realtime"))
    r.connect()
    r.activate()
    u = np.zeros(r.n_joints)
    wall0 = time.perf_counter()  # at or before the anchor of sim time 0 (in the next write)
    r.write(Command.torque(u))
    wall1 = time.perf_counter()  # at or after the anchor

    def write_bracketed() -> None:
        before = time.perf_counter()
        r.write(Command.torque(u))
        assert before - wall1 - 1e-9 <= r.time <= time.perf_counter() - wall0 + 1e-9

    for _ in range(300):
        write_bracketed()
    late = r.stats.late_periods
    time.sleep(0.03)
    write_bracketed()
    assert r.stats.late_periods - late >= 29  # the stall's whole periods, at any pace
    r.close()


# -- viewer, rendering -------------------------------------------------------------------------
def test_viewer_without_display_warns_and_runs_on(monkeypatch, caplog):
    """viewer: true without a display logs a warning naming the problem; the robot still runs."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    r = MujocoRobot(with_mujoco(QUIET, viewer=True))
    with caplog.at_level(logging.WARNING):
        r.connect()
    assert "no display" in caplog.text
    r.activate()
    r.write(Command.torque(np.zeros(r.n_joints)))
    r.close()


# -- factory -------------------------------------------------------------------------------
def test_factory_makes_the_configured_backend():
    """make_robot builds a MujocoRobot for `mujoco` and a CanRobot for `can` (not connected)."""
    from torobo.hal.can import CanRobot

    assert isinstance(make_robot(CONFIG), MujocoRobot)
    can = load_robot_config(ROBOTS_DIR / "torobo_can.yaml")
    assert isinstance(make_robot(can), CanRobot)
