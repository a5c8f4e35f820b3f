"""The simulated experimenter: spring-damper law, force limit, follow and guide behaviours, the
grip blend and path interpolation, hand paths by forward kinematics, and the ground truth."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from scipy.interpolate import CubicHermiteSpline

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT, ROBOTS_DIR
from torobo.hal import Command, LifecycleError
from torobo.hal.config import SensorConfig
from torobo.hal.errors import ExperimenterError
from torobo.hal.mujoco import MujocoRobot
from torobo.hal.mujoco.experimenter import (
    HANDS,
    SIGNALS,
    CartesianPath,
    Experimenter,
    HandImpedance,
    HandKinematics,
    Mode,
)

CONFIG = load_robot_config(DEFAULT_ROBOT).model_copy(update={"sensors": SensorConfig()})
HOME = CONFIG.joint_array("home")
PLANNER = CONFIG.planner_indices
KP = np.array([j.pid.kp for j in CONFIG.joints.values()])
KD = np.array([j.pid.kd for j in CONFIG.joints.values()])
DT = 1e-3  # physics step of the bundled model [s], one per control period


def bump_trajectory(amplitude=(0.6, -0.4, 0.6, -0.4), steps: int = 20) -> np.ndarray:
    """A pattern-like planner trajectory (steps + 1, 4) [rad]: out from home and back in one
    raised-cosine cycle of `steps` planner steps (planner_joints order)."""
    s = np.arange(steps + 1) / steps
    return HOME[PLANNER] + np.outer((1 - np.cos(2 * np.pi * s)) / 2, amplitude)


@pytest.fixture
def robot():
    """A connected, active, noise-free simulated Torobo at home."""
    r = MujocoRobot(CONFIG)
    r.connect()
    r.activate()
    yield r
    r.close()


class Controller:
    """A PD with gravity compensation written for the tests: u = g(q) + kp (q_ref - q) - kd dq,
    config order; g from MuJoCo on a separate MjData (the simulation's data is only read)."""

    def __init__(self, robot: MujocoRobot, kp: np.ndarray, kd: np.ndarray) -> None:
        self.robot, self.kp, self.kd = robot, kp, kd
        self.data = mujoco.MjData(robot.model)
        self.qadr = np.array([robot.model.joint(n).qposadr[0] for n in robot.joint_names])
        self.dofs = np.array([robot.model.joint(n).dofadr[0] for n in robot.joint_names])

    def tick(self, reference: np.ndarray = HOME) -> None:
        s = self.robot.read()
        self.data.qpos[self.qadr] = s.position
        mujoco.mj_forward(self.robot.model, self.data)
        g = self.data.qfrc_bias[self.dofs]
        self.robot.write(
            Command.torque(g + self.kp * (reference - s.position) - self.kd * s.velocity)
        )


def compliant(robot: MujocoRobot) -> Controller:
    """Planner joints free (gravity compensated, 1 N m s/rad damping, no stiffness); the other
    joints held at home by the config's PD gains."""
    kp, kd = KP.copy(), KD.copy()
    kp[PLANNER], kd[PLANNER] = 0.0, 1.0
    return Controller(robot, kp, kd)


def hands_now(robot: MujocoRobot) -> tuple[np.ndarray, np.ndarray]:
    """Positions [m] and linear velocities [m/s] (2, 3) of the hand sites in the current state,
    computed independently on a copy of the state (site Jacobian times qvel)."""
    model = robot.model
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = robot.data.qpos, robot.data.qvel
    mujoco.mj_forward(model, data)
    x, v = np.zeros((2, 3)), np.zeros((2, 3))
    for i, name in enumerate(HANDS):
        site = model.site(name).id
        jac = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jac, None, site)
        x[i], v[i] = data.site_xpos[site], jac @ data.qvel
    return x, v


# -- impedance and input checks ------------------------------------------------------------
def test_default_impedance_is_a_relaxed_human_hand():
    """Defaults: K = 300 N/m, D = 15 N s/m, F_max = 40 N, the same for both hands."""
    h = HandImpedance()
    assert (h.stiffness, h.damping, h.force_limit) == (300.0, 15.0, 40.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"stiffness": -1.0}, "stiffness must be a finite number >= 0 N/m, got -1.0"),
        ({"damping": float("nan")}, "damping must be a finite number >= 0 N s/m, got nan"),
        ({"force_limit": 0}, "force_limit must be a finite number > 0 N, got 0.0"),
        ({"force_limit": float("inf")}, "force_limit must be a finite number > 0 N, got inf"),
        ({"stiffness": "300"}, "stiffness must be a finite number >= 0 N/m, got '300'"),
        ({"damping": True}, "damping must be a finite number >= 0 N s/m, got True"),
    ],
)
def test_bad_impedance_is_rejected(kwargs, message):
    """Negative, non-finite, zero-limit or non-numeric impedance values raise with the unit."""
    with pytest.raises(ExperimenterError, match=re.escape(message)):
        HandImpedance(**kwargs)


def test_bad_experimenter_settings_are_rejected(robot):
    """An impedance that is not one or two HandImpedance, or a negative blend time, raise."""
    with pytest.raises(ExperimenterError, match="one HandImpedance or a pair"):
        Experimenter(robot, (HandImpedance(),) * 3)
    with pytest.raises(ExperimenterError, match="one HandImpedance or a pair"):
        Experimenter(robot, 300.0)
    with pytest.raises(ExperimenterError, match=re.escape("blend_time must be a finite number")):
        Experimenter(robot, blend_time=-0.1)
    assert robot.perturbations == ()  # nothing attached by the failed constructions


@pytest.mark.parametrize(
    ("samples", "kwargs", "message"),
    [
        (np.zeros((5, 3)), {}, "must have shape (n_steps, 2, 3)"),
        (np.zeros((0, 2, 3)), {}, "got shape (0, 2, 3)"),
        (np.full((4, 2, 3), np.nan), {}, "24 NaN or inf values (first at step 0)"),
        (np.zeros((4, 2, 3)), {"step_period": 0.0}, "step_period must be a finite number > 0 s"),
        (np.zeros((4, 2, 3)), {"start_time": float("nan")}, "start_time must be a finite number"),
    ],
)
def test_bad_paths_are_rejected(robot, samples, kwargs, message):
    """Paths of the wrong shape, with NaN, a zero sample period or a NaN start raise."""
    experimenter = Experimenter(robot)
    with pytest.raises(ExperimenterError, match=re.escape(message)):
        experimenter.guide(samples, **kwargs)
    assert experimenter.mode is Mode.FOLLOW


def test_model_without_hand_sites_is_rejected(write_config, robot_yaml, tmp_path):
    """A model without the hand sites cannot be held; the error lists the model's sites."""
    path = write_config(robot_yaml)
    xml = (ROBOTS_DIR / "torobo.xml").read_text()
    (tmp_path / "torobo.xml").write_text(
        re.sub(r'<site name="(left|right)_arm/hand"[^>]*/>', "", xml)
    )
    r = MujocoRobot(load_robot_config(path))
    r.connect()
    with pytest.raises(ExperimenterError, match="no hand site `left_arm/hand` to hold"):
        Experimenter(r)
    with pytest.raises(ExperimenterError, match="needs the hand sites"):
        HandKinematics(r.config, r.model)
    r.close()


def test_experimenter_needs_a_connected_robot():
    """Holding a robot that is not connected raises the HAL's LifecycleError."""
    with pytest.raises(LifecycleError, match="needs a connected robot; call connect"):
        Experimenter(MujocoRobot(CONFIG))


def test_guide_only_from_follow_and_not_after_detach(robot):
    """guide() while guiding or releasing raises and names the mode; after detach() too."""
    experimenter = Experimenter(robot)
    hold = experimenter.kinematics.path(HOME[PLANNER][None])
    experimenter.guide(hold)
    with pytest.raises(ExperimenterError, match="while in mode guide; call follow"):
        experimenter.guide(hold)
    robot.advance(0.5)  # grip at 1
    experimenter.follow()
    assert experimenter.mode is Mode.RELEASE
    with pytest.raises(ExperimenterError, match="while in mode release"):
        experimenter.guide(hold)
    experimenter.detach()
    assert robot.perturbations == ()
    with pytest.raises(ExperimenterError, match="after detach"):
        experimenter.guide(hold)


# -- the force law ---------------------------------------------------------------------------
def test_follow_gives_exactly_zero_force(robot):
    """Following a moving robot, the force and the external torque are exactly zero at every
    step, and the anchors are the hands; also after a guided stretch has been released."""
    controller = Controller(robot, KP, KD)
    experimenter = Experimenter(robot)
    trajectory = np.tile(HOME, (21, 1))
    trajectory[:, PLANNER] = bump_trajectory()
    times = np.arange(21) * 0.1

    def check_following(steps: int) -> None:
        for _ in range(steps):
            t = robot.time
            reference = np.array([np.interp(t, times, q) for q in trajectory.T])
            controller.tick(reference)
            assert experimenter.mode is Mode.FOLLOW
            assert np.all(experimenter.forces == 0.0)
            assert np.all(robot.external_torque == 0.0)
            assert robot.applied_wrenches == ()
            np.testing.assert_array_equal(experimenter.anchors, experimenter.hands)
            np.testing.assert_array_equal(
                experimenter.anchor_velocities, experimenter.hand_velocities
            )

    check_following(500)
    assert np.abs(experimenter.hand_velocities).max() > 0.1  # the hands did move
    experimenter.guide(experimenter.hands[None] + [0.0, 0.0, 0.05], release_at_end=True)
    for _ in range(300):
        controller.tick()
    assert experimenter.mode is Mode.FOLLOW
    assert np.abs(experimenter.forces).max() == 0.0
    check_following(100)


def test_force_law_spring_part_and_sign():
    """At rest, an anchor 5 cm in front of each hand pulls the hand forward with K x 5 cm
    (15 N at 300 N/m) in the first physics step; the hands move toward the anchor (+x)
    compared with the same robot left alone (both fall under gravity, motors off)."""
    moved = []
    for pull in (False, True):
        r = MujocoRobot(CONFIG)
        r.connect()  # inactive: motors off, at rest at home
        experimenter = Experimenter(r, blend_time=0.0)
        x0, _ = hands_now(r)
        offset = np.array([0.05, 0.0, 0.0])
        if pull:
            experimenter.guide((x0 + offset)[None])
        r.advance(DT)
        if pull:
            np.testing.assert_allclose(
                experimenter.forces, np.tile([15.0, 0.0, 0.0], (2, 1)), atol=1e-9
            )
            np.testing.assert_allclose(experimenter.anchors, x0 + offset, atol=1e-12)
        r.advance(0.05)
        moved.append(hands_now(r)[0] - x0)
        r.close()
    assert np.all(moved[1][:, 0] - moved[0][:, 0] > 1e-3)


def test_force_law_damper_part_opposes_hand_velocity():
    """An anchor placed exactly at a falling hand, at rest, gives the damping force -D v_h
    only (against the hand's motion), per hand with its own D."""
    r = MujocoRobot(CONFIG)
    r.connect()
    gains = (HandImpedance(damping=15.0), HandImpedance(damping=25.0))
    experimenter = Experimenter(r, gains, blend_time=0.0)
    r.advance(0.05)  # motors off: the arms fall
    x, v = hands_now(r)
    assert v[:, 2].max() < -0.05  # falling
    experimenter.guide(x[None])
    r.advance(DT)
    expected = -np.array([[15.0], [25.0]]) * v
    np.testing.assert_allclose(experimenter.forces, expected, rtol=1e-9, atol=1e-12)
    assert np.all(experimenter.forces[:, 2] > 0)  # upward, against the fall
    r.close()


def test_hand_velocity_is_the_world_frame_site_velocity(robot):
    """The hand velocity the spring-damper uses equals the site Jacobian times qvel of the
    state the step started from (world frame, linear part)."""
    controller = compliant(robot)
    experimenter = Experimenter(robot)
    experimenter.guide(bump_trajectory_path(experimenter))
    for _ in range(300):
        x, v = hands_now(robot)
        controller.tick()
        np.testing.assert_allclose(experimenter.hands, x, atol=1e-12)
        np.testing.assert_allclose(experimenter.hand_velocities, v, atol=1e-10)
    assert np.abs(v).max() > 0.05


def bump_trajectory_path(experimenter: Experimenter) -> np.ndarray:
    """The hand path (21, 2, 3) [m] of `bump_trajectory()`."""
    return experimenter.kinematics.path(bump_trajectory())


def test_force_never_exceeds_the_limit_under_a_large_displacement(robot):
    """An anchor 1 m from the hands of a PD-held robot: at every physics step the force norm is
    at most F_max per hand (reached exactly), and the applied wrench is the recorded force
    (a pure force; no wrench at all while the grip is still 0)."""
    controller = Controller(robot, KP, KD)
    gains = (HandImpedance(force_limit=40.0), HandImpedance(force_limit=25.0))
    experimenter = Experimenter(robot, gains)
    far = experimenter.kinematics.path(HOME[PLANNER][None]) + np.array([0.0, 0.0, 1.0])
    experimenter.guide(far)
    norms = []
    for _ in range(600):
        controller.tick()
        norms.append(np.linalg.norm(experimenter.forces, axis=1))
        applied = {w.target: w.force for w in robot.applied_wrenches}
        assert len(applied) == (2 if experimenter.grip > 0 else 0)  # none before the grip
        for i, hand in enumerate(HANDS[: len(applied)]):
            np.testing.assert_array_equal(applied[f"site:{hand}"], experimenter.forces[i])
            assert np.all(robot.applied_wrenches[i].torque == 0.0)
    norms = np.array(norms)
    assert np.all(norms <= np.array([40.0, 25.0]) * (1 + 1e-12))
    np.testing.assert_allclose(norms[-1], [40.0, 25.0], rtol=1e-12)
    assert experimenter.saturated.all()


def test_external_torque_is_jacobian_transpose_of_the_forces(robot):
    """The backend's ground-truth external torque is J_l^T F_l + J_r^T F_r of the
    experimenter's forces (site Jacobians at the state of the step), config order."""
    controller = Controller(robot, KP, KD)
    experimenter = Experimenter(robot)
    experimenter.guide(bump_trajectory_path(experimenter))
    dofs = np.array([robot.model.joint(n).dofadr[0] for n in robot.joint_names])
    model = robot.model
    largest = 0.0
    for k in range(400):
        state = mujoco.MjData(model)
        state.qpos[:], state.qvel[:] = robot.data.qpos, robot.data.qvel
        mujoco.mj_forward(model, state)
        controller.tick()
        if k % 50 == 49:
            tau = np.zeros(model.nv)
            for i, hand in enumerate(HANDS):
                jac = np.zeros((3, model.nv))
                mujoco.mj_jacSite(model, state, jac, None, model.site(hand).id)
                tau += jac.T @ experimenter.forces[i]
            np.testing.assert_allclose(robot.external_torque, tau[dofs], atol=1e-10)
            largest = max(largest, float(np.abs(tau).max()))
    assert largest > 5.0  # N m: the check was made under real load


# -- guide: compliant and stiff robots -------------------------------------------------------
def test_compliant_robot_is_guided_along_the_path(robot):
    """Planner joints free: guided along a 2 s pattern-like path (15-18 cm of hand travel),
    the hands stay within 5 cm of the anchor path (they lag it by about 0.1-0.2 s), come within
    1 cm of its end after 1 s of hold, and the shoulders reach 0.8 of the pattern's 0.6 rad
    swing; the force stays below the limit."""
    controller = compliant(robot)
    experimenter = Experimenter(robot)
    path = experimenter.guide(bump_trajectory_path(experimenter))
    travel = np.ptp(path.samples, axis=0).max()
    assert 0.14 < travel < 0.2
    error, shoulder, force = [], [], []
    for _ in range(3000):
        t = robot.time
        controller.tick()
        error.append(np.linalg.norm(experimenter.hands - path.at(t)[0], axis=1).max())
        shoulder.append(robot.read().position[PLANNER[[0, 2]]])
        force.append(np.linalg.norm(experimenter.forces, axis=1).max())
    error = np.array(error)
    assert error[:2000].max() < 0.05
    assert error[-1] < 0.01
    swing = np.array(shoulder).max(axis=0) - HOME[PLANNER[[0, 2]]]
    assert np.all(swing > 0.8 * 0.6)
    assert max(force) < 40.0
    assert not experimenter.saturated.any()


def test_stiff_robot_resists_and_the_force_saturates(robot):
    """Held at home by the config's PD gains, the hands move less than half of the path's
    15-18 cm (the PD-held arm is about 600 N/m at the hand) while the force rises to F_max and
    stays clipped there at mid-path."""
    controller = Controller(robot, KP, KD)
    experimenter = Experimenter(robot)
    x0 = experimenter.kinematics.path(HOME[PLANNER][None])[0]
    path = experimenter.guide(bump_trajectory_path(experimenter))
    asked = np.linalg.norm(path.samples - x0, axis=2).max()
    moved, norms = [], []
    for _ in range(2000):
        controller.tick()
        moved.append(np.linalg.norm(experimenter.hands - x0, axis=1).max())
        norms.append(np.linalg.norm(experimenter.forces, axis=1))
    norms = np.array(norms)
    assert max(moved) < 0.5 * asked
    np.testing.assert_allclose(norms[1000], [40.0, 40.0], rtol=1e-12)  # mid-path
    assert norms.max() <= 40.0 * (1 + 1e-12)


# -- continuity: interpolation and blending --------------------------------------------------
def test_path_passes_through_samples_with_continuous_velocity():
    """The interpolated path goes through every sample at its time; position and velocity are
    continuous across samples; the velocity is the position's derivative; it rests at the
    first sample before the start and holds the last one after the end at zero velocity."""
    rng = np.random.default_rng(0)
    samples = rng.normal(scale=0.1, size=(8, 2, 3))
    path = CartesianPath(samples, start_time=1.0, step_period=0.1)
    assert path.end_time == pytest.approx(1.7)
    for k in range(8):
        np.testing.assert_allclose(path.at(1.0 + 0.1 * k)[0], samples[k], atol=1e-12)
    eps = 1e-7
    for k in range(1, 8):
        t = 1.0 + 0.1 * k
        (p0, v0), (p1, v1) = path.at(t - eps), path.at(t + eps)
        np.testing.assert_allclose(p0, p1, atol=1e-6)
        np.testing.assert_allclose(v0, v1, atol=1e-4)
    for t in np.linspace(1.0 + 1e-3, 1.7 - 1e-3, 97):
        numeric = (path.at(t + 1e-6)[0] - path.at(t - 1e-6)[0]) / 2e-6
        np.testing.assert_allclose(path.at(t)[1], numeric, atol=1e-6)
    for t in (0.0, 0.99):
        p, v = path.at(t)
        np.testing.assert_array_equal(p, samples[0])
        np.testing.assert_array_equal(v, 0.0)
    for t in (1.7 - 1e-9, 2.5):
        p, v = path.at(t)
        np.testing.assert_allclose(p, samples[-1], atol=1e-9)
        np.testing.assert_allclose(v, 0.0, atol=1e-6)


def test_path_equals_a_reference_hermite_spline_with_catmull_rom_tangents():
    """The segment-polynomial evaluation equals SciPy's cubic Hermite spline through the same
    samples with the documented tangents: one-sided at the first sample, central differences
    inside, zero at the last."""
    rng = np.random.default_rng(1)
    samples = rng.normal(scale=0.1, size=(12, 2, 3))
    h = 0.1
    path = CartesianPath(samples, start_time=0.3, step_period=h)
    tangents = np.zeros_like(samples)
    tangents[0] = (samples[1] - samples[0]) / h
    tangents[1:-1] = (samples[2:] - samples[:-2]) / (2 * h)
    np.testing.assert_allclose(path.tangents, tangents, atol=1e-12)
    times = 0.3 + h * np.arange(12)
    reference = CubicHermiteSpline(times, samples, tangents)
    for t in rng.uniform(0.3, path.end_time, 200):
        p, v = path.at(t)
        np.testing.assert_allclose(p, reference(t), atol=1e-12)
        np.testing.assert_allclose(v, reference(t, 1), atol=1e-10)


def test_path_is_a_copy_of_the_samples():
    """Changing the caller's array afterwards does not change the path."""
    samples = np.zeros((3, 2, 3))
    path = CartesianPath(samples, 0.0)
    samples[:] = 1.0
    np.testing.assert_array_equal(path.at(0.1)[0], 0.0)


def guided_forces(blend_time: float) -> tuple[np.ndarray, np.ndarray, Experimenter]:
    """Per-step forces (steps, 2, 3) and modes of a robot moving under its own PD along the
    bump pattern, guided from t = 0.5 s (mid-motion) along a path 3 cm above its own, released
    at t = 1.5 s, and followed to t = 2 s."""
    r = MujocoRobot(CONFIG)
    r.connect()
    r.activate()
    kp, kd = KP.copy(), KD.copy()
    kp[PLANNER] *= 0.1  # a soft PD along the pattern, so the guidance moves it
    controller = Controller(r, kp, kd)
    experimenter = Experimenter(r, blend_time=blend_time)
    trajectory = bump_trajectory()
    times = np.arange(len(trajectory)) * 0.1
    reference = HOME.copy()
    forces, modes = [], []
    for k in range(2000):
        t = r.time
        if k == 500:
            above = experimenter.kinematics.path(trajectory) + np.array([0.0, 0.0, 0.03])
            experimenter.guide(above, start_time=0.0)  # phase-aligned with the robot's motion
        if k == 1500:
            experimenter.follow()
        reference[PLANNER] = [np.interp(t, times, q) for q in trajectory.T]
        controller.tick(reference)
        forces.append(experimenter.forces)
        modes.append(experimenter.values()["experimenter.mode"])
    r.close()
    return np.array(forces), np.array(modes), experimenter


def test_guidance_starts_and_is_released_without_force_jumps():
    """Guidance starting mid-motion 3 cm off the hands, and its release, change the force by
    less than 0.5 N per 1 ms step with the default 0.2 s blend; switching at once (blend 0)
    jumps by more than 5 N. The modes run follow, guide, release, follow."""
    forces, modes, _ = guided_forces(0.2)
    steps = np.linalg.norm(np.diff(forces, axis=0), axis=2).max(axis=1)
    assert steps.max() < 0.5
    assert np.linalg.norm(forces[1200], axis=1).min() > 3.0  # it did pull
    np.testing.assert_array_equal(modes[[499, 900, 1600, 1999]], [0, 1, 2, 0])
    assert np.all(forces[1700:] == 0.0)

    forces, _, _ = guided_forces(0.0)
    steps = np.linalg.norm(np.diff(forces, axis=0), axis=2).max(axis=1)
    assert steps[499] > 5.0
    assert steps[1499] > 5.0


def test_grip_ramps_and_release_at_end(robot):
    """The grip is 0 when guidance begins, 1 after the blend time, and with release_at_end
    the release starts at the path's last sample and ends blend_time later in follow mode."""
    experimenter = Experimenter(robot, blend_time=0.1)
    controller = Controller(robot, KP, KD)
    hold = experimenter.kinematics.path(HOME[PLANNER][None])
    path = experimenter.guide(np.repeat(hold, 4, axis=0), release_at_end=True)  # 0.3 s
    grips, modes = [], []
    for _ in range(500):
        controller.tick()
        grips.append(experimenter.grip)
        modes.append(experimenter.mode)
    grips = np.array(grips)
    assert grips[0] == 0.0
    assert grips[50] == pytest.approx(0.5)
    assert grips[100] == 1.0
    assert np.all(np.diff(grips[:100]) > 0)
    end = round(path.end_time / DT)
    assert grips[end] == 1.0
    assert grips[end + 50] == pytest.approx(0.5)
    assert modes[end - 2] is Mode.GUIDE
    assert modes[end + 10] is Mode.RELEASE
    assert modes[end + 100] is Mode.FOLLOW
    assert experimenter.path is None


# -- hand paths by forward kinematics ---------------------------------------------------------
def test_hand_paths_equal_site_positions_and_leave_the_simulation_alone(robot):
    """FK hand paths equal MuJoCo's site positions with the joints set (others at home) and
    Pinocchio's frames of the same MJCF; the simulation's own state is not touched."""
    before = robot.data.qpos.copy(), robot.data.site_xpos.copy()
    trajectory = bump_trajectory(amplitude=(1.0, 0.5, -0.3, 0.8), steps=10)
    hands = HandKinematics(robot.config, robot.model).path(trajectory)
    np.testing.assert_array_equal(robot.data.qpos, before[0])
    np.testing.assert_array_equal(robot.data.site_xpos, before[1])

    model = robot.model
    data = mujoco.MjData(model)
    pinocchio_model = pin.buildModelFromMJCF(str(CONFIG.model_path))
    pinocchio_data = pinocchio_model.createData()
    frames = [pinocchio_model.getFrameId(h, pin.FrameType.OP_FRAME) for h in HANDS]  # sites
    for k, q_planner in enumerate(trajectory):
        q = HOME.copy()
        q[PLANNER] = q_planner
        for name, value in zip(CONFIG.joint_names, q, strict=True):
            data.qpos[model.joint(name).qposadr[0]] = value
        mujoco.mj_forward(model, data)
        for i, hand in enumerate(HANDS):
            np.testing.assert_allclose(hands[k, i], data.site_xpos[model.site(hand).id], atol=1e-12)
        pin.framesForwardKinematics(pinocchio_model, pinocchio_data, q)  # same joint order
        for i, frame in enumerate(frames):
            np.testing.assert_allclose(
                hands[k, i], pinocchio_data.oMf[frame].translation, atol=1e-9
            )
    assert np.ptp(hands[:, 0], axis=0).max() > 0.1  # the path does move


def test_hand_kinematics_loads_the_model_itself():
    """Without a model, HandKinematics loads the config's MJCF; the path is the same."""
    trajectory = bump_trajectory()
    r = MujocoRobot(CONFIG)
    r.connect()
    np.testing.assert_array_equal(
        HandKinematics(CONFIG).path(trajectory), HandKinematics(CONFIG, r.model).path(trajectory)
    )
    r.close()


@pytest.mark.parametrize(
    ("trajectory", "message"),
    [
        (
            np.zeros((5, 3)),
            "must have shape (n_steps, 4) (time, left_arm/joint_1, left_arm/joint_4",
        ),
        (np.full((2, 4), np.nan), "NaN or inf angles (first at step 0)"),
        (
            np.array([[0.3, 1.2, 0.3, 1.2], [0.3, 3.0, 0.3, 1.2]]),
            "step 1: left_arm/joint_4 = 3 rad is outside its position limits",
        ),
    ],
)
def test_bad_trajectories_are_rejected(trajectory, message):
    """Trajectories of the wrong shape, with NaN, or outside the joint limits raise."""
    with pytest.raises(ExperimenterError, match=re.escape(message)):
        HandKinematics(CONFIG).path(trajectory)


# -- recording -------------------------------------------------------------------------------
def test_values_follow_the_signal_layout(robot):
    """values() has one entry per SIGNALS name, each with one value per column label, and
    repeats the properties (force and hand rows in HANDS order)."""
    experimenter = Experimenter(robot)
    experimenter.guide(bump_trajectory_path(experimenter))
    controller = Controller(robot, KP, KD)
    for _ in range(300):
        controller.tick()
    values = experimenter.values()
    assert list(values) == [name for name, _, _ in SIGNALS]
    for name, unit, labels in SIGNALS:
        assert np.asarray(values[name]).size == (1 if labels is None else len(labels)), name
        assert unit
    np.testing.assert_array_equal(values["experimenter.force"].reshape(2, 3), experimenter.forces)
    np.testing.assert_array_equal(values["experimenter.hand"].reshape(2, 3), experimenter.hands)
    assert values["experimenter.mode"] == Mode.GUIDE
    assert values["experimenter.grip"] == 1.0
    labels = {name: labels for name, _, labels in SIGNALS}
    assert labels["experimenter.force"][3] == "right_arm/hand.x"
