"""The control law: its parameters, the reference composition of the excess filter and the
estimate, and the compiled fast path equal to the reference objects (ExcessFilter,
GainFusion, SafetyLimiter, Pid), tick by tick and over whole runs."""

from __future__ import annotations

import numpy as np
import pytest

from tests.analytic import Pendulum
from torobo.build import build_law, build_loop
from torobo.config import load_robot_config, override
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.errors import NonFiniteTargetError
from torobo.controllers.law import ExcessFilter, FastLaw, LawParams, ReferenceLaw
from torobo.controllers.planners.replay import ReplayPlanner
from torobo.controllers.recording.recorder import load_run
from torobo.estimators import RigidBodyDynamics, RneaResidual
from torobo.hal.backends import make_robot

SETTINGS = {
    "controller.k_r": 0.6,
    "controller.k_p": 0.01,
    "estimator.alpha": 0.9,
    "estimator.threshold": 0.3,
    "estimator.e_max": 5.0,
    "joints.right_arm/joint_4.pid.ki": 200.0,
    "joints.right_arm/joint_4.pid.i_limit": 3.0,
    "joints.left_arm/joint_1.pid.ki": 50.0,
    "joints.left_arm/joint_1.pid.i_limit": 10.0,
}


INTERACTION_TERMS = {  # the torque assist, the planner joints' own and band-pass damping
    "controller.assist": 4.0,
    "controller.assist_limit": 6.0,
    "controller.damping": 1.5,
    "controller.resonance_damping": 12.0,
    "controller.resonance_hz": 9.0,
    "controller.resonance_q": 0.8,
}


@pytest.fixture(scope="module", params=["paper", "interaction"])
def config(request):
    extra = INTERACTION_TERMS if request.param == "interaction" else {}
    return override(load_robot_config(DEFAULT_ROBOT), {**SETTINGS, **extra})


def _pair(config):
    params = build_law(config)
    return ReferenceLaw(params), FastLaw(params)


@pytest.mark.parametrize("mode", ["torque", "position", "hold"])
def test_kernel_equals_reference_on_random_ticks(config, mode):
    """Random readings, estimates, planner outputs and reference velocities (with
    saturation, speed, tracking and range limiting, integral windup, and, in the interaction
    settings, the torque assist at its bound and the band-pass damping): the kernel's outputs
    and limiter counts equal the reference objects' exactly."""
    ref, fast = _pair(config)
    rng = np.random.default_rng(7)
    home = config.joint_array("home")
    n, idx = len(home), config.planner_indices
    q = home.copy()
    ref.limiter.reset(q)
    fast.reset(q)
    for k in range(3000):
        q = q + rng.normal(0, 0.01, n)
        dq = rng.normal(0, 0.5, n)
        raw = rng.normal(0, 4.0, n)
        theta_bar = home[idx] + rng.normal(0, 0.5 if k % 50 == 0 else 0.05, len(idx))
        gravity = rng.normal(0, 5.0, n)
        velocity = rng.normal(0, 1.0, len(idx)) if k % 3 else None
        hold = home + 0.1 if mode == "hold" else None
        kwargs = {"theta_bar_velocity": velocity, "limit_only": mode == "position", "hold": hold}
        out = fast.step(raw, q, dq, theta_bar, gravity, **kwargs)
        expected = ref.step(raw, q, dq, theta_bar, gravity, **kwargs)
        np.testing.assert_array_equal(out.excess.thresholded, expected.excess.thresholded)
        np.testing.assert_array_equal(out.excess.filtered, expected.excess.filtered)
        np.testing.assert_array_equal(out.target_raw, expected.target_raw)
        np.testing.assert_array_equal(out.target, expected.target)
        if mode != "position":
            np.testing.assert_array_equal(out.torque, expected.torque)
    s_ref, s_fast = ref.limiter.stats, fast.stats
    for rule in ("range", "speed", "tracking"):
        np.testing.assert_array_equal(getattr(s_fast, rule), getattr(s_ref, rule))
    assert s_ref.speed.sum() > 0
    assert s_ref.tracking.sum() > 0


def test_kernel_refuses_non_finite_target_like_reference(config):
    """A NaN planner output raises NonFiniteTargetError naming the same joint in both."""
    ref, fast = _pair(config)
    home = config.joint_array("home")
    ref.limiter.reset(home)
    fast.reset(home)
    theta_bar = home[config.planner_indices].copy()
    theta_bar[2] = np.nan
    with pytest.raises(NonFiniteTargetError, match="right_arm/joint_1 is nan") as fast_info:
        fast.step(np.zeros(len(home)), home, np.zeros(len(home)), theta_bar, None)
    target_raw = ref.fusion.target(home, theta_bar, np.zeros(len(home)))
    with pytest.raises(NonFiniteTargetError, match="right_arm/joint_1 is nan") as ref_info:
        ref.limiter.limit(target_raw, home)
    assert fast_info.value.joint == ref_info.value.joint


def test_fast_and_reference_loops_record_the_same_run(tmp_path, config):
    """The same simulated run (replay planner, a push on the hand) recorded with the fast
    path and with the reference path: every recorded signal agrees to 1e-12."""
    traj = config.joint_array("home")[config.planner_indices] + 0.2 * np.sin(
        np.arange(20)[:, None] * 0.3 + np.arange(4)
    )
    runs = {}
    for fast in (True, False):
        robot = make_robot(config)
        robot.connect()
        robot.apply_wrench(np.array([5.0, 0.0, -15.0]), site="right_arm/hand", start=0.3)
        loop = build_loop(config, robot, ReplayPlanner(traj), folder=tmp_path / str(fast))
        loop.fast = fast
        loop.run(1.5)
        runs[fast] = load_run(tmp_path / str(fast)).ticks
    skip = {"tick_s", "io_s"}
    for name in runs[True].dtype.names:
        if name not in skip:
            np.testing.assert_allclose(runs[True][name], runs[False][name], rtol=0, atol=1e-12)


def _pendulum_law(names: tuple[str, ...], threshold) -> LawParams:
    """A control law for the pendulum with the deadband `threshold` [N m]."""
    one = [1.0]
    return LawParams(
        joint_names=names,
        dt=1e-3,
        threshold=threshold,
        alpha=0.5,
        e_max=3.0,
        planner_indices=[0],
        k_r=one,
        k_p=[0.0],
        home=[0.0],
        lower=[-3.0],
        upper=[3.0],
        margin=0.05,
        max_speed=[2.0],
        max_tracking_error=0.3,
        kp=[10.0],
        ki=[0.0],
        kd=one,
        i_limit=[0.0],
        torque_limit=[10.0],
        derivative_cutoff_hz=100.0,
    )


def test_law_runs_the_filter_on_the_estimate():
    """The control law's excess-torque stages agree with running the estimator and the filter
    by hand."""
    p = Pendulum()
    make = lambda: RneaResidual(RigidBodyDynamics(p.path, p.names), 1e-3, 20.0)  # noqa: E731
    law = ReferenceLaw(_pendulum_law(tuple(p.names), [0.2]))
    law.reset(np.zeros(1))
    pipeline_estimator, estimator, f = make(), make(), ExcessFilter(0.2, 0.5, 3.0)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q, dq, tau = rng.normal(size=(3, 1))
        out = law.step(pipeline_estimator.update(q, dq, tau), q, dq, q, None).excess
        raw = estimator.update(q, dq, tau)
        e, filtered = f.update(raw)
        np.testing.assert_array_equal(out.raw, raw)
        np.testing.assert_array_equal(out.thresholded, e)
        np.testing.assert_array_equal(out.filtered, filtered)


def test_law_refuses_wrong_threshold_count():
    """A deadband with another number of joints than the law's is refused."""
    p = Pendulum()
    with pytest.raises(ValueError, match="2 thresholds for 1 joints"):
        _pendulum_law(tuple(p.names), np.array([0.1, 0.2]))
