"""Excess-torque estimators (the RNEA residual and the momentum observer behind the
`ExcessTorqueEstimator` interface) in isolation, against the closed-form pendulum and
two-link arm of tests/analytic.py with a known external torque (no MuJoCo)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.analytic import Pendulum, TwoLink, simulate
from torobo.estimators import MomentumObserver, RigidBodyDynamics, RneaResidual

ROBOTS = [Pendulum(), TwoLink()]


IDS = ["pendulum", "two_link"]


DT = 1e-3


def _dynamics(robot) -> RigidBodyDynamics:
    return RigidBodyDynamics(robot.path, robot.names)


def _posture(robot) -> np.ndarray:
    return np.array([0.4]) if len(robot.names) == 1 else np.array([0.3, 0.8])


def _estimate(estimator, r, with_ddq=False) -> np.ndarray:
    return np.array(
        [
            estimator.update(r.q[k], r.dq[k], r.tau[k], r.ddq[k] if with_ddq else None)
            for k in range(len(r.t))
        ]
    )


def _multisine(n: int):
    """A push on every joint: 0.7 Hz and 2 Hz, a few N m, different per joint."""
    amp = np.array([3.0, -2.0])[:n]
    return lambda t: amp * (np.sin(2 * np.pi * 0.7 * t) + 0.5 * np.sin(2 * np.pi * 2 * t + 1))


@pytest.mark.parametrize("robot", ROBOTS, ids=IDS)
def test_rnea_with_true_acceleration_is_exact(robot):
    """Given the true acceleration, the RNEA residual is the external torque to 1e-9 N m."""
    r = simulate(robot, _posture(robot), _multisine(len(robot.names)), 1.0)
    est = _estimate(RneaResidual(_dynamics(robot), DT, 20.0), r, with_ddq=True)
    np.testing.assert_allclose(est, r.tau_ext, atol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS, ids=IDS)
def test_rnea_filtered_tracks_multisine(robot):
    """With the filtered derivative, the estimate is the push delayed by the filter's nominal
    delay, within 3% of the amplitude."""
    r = simulate(robot, _posture(robot), _multisine(len(robot.names)), 3.0)
    estimator = RneaResidual(_dynamics(robot), DT, 20.0)
    est = _estimate(estimator, r)
    lag = round(estimator.delay_s / DT)
    err = est[500 + lag :] - r.tau_ext[500 : len(r.t) - lag]
    amplitude = np.abs(r.tau_ext).max(axis=0)
    assert np.all(np.sqrt(np.mean(err**2, axis=0)) < 0.03 * amplitude)


@pytest.mark.parametrize("robot", ROBOTS, ids=IDS)
@pytest.mark.parametrize("output_hz", [None, 20.0])
def test_momentum_observer_tracks_multisine(robot, output_hz):
    """The momentum observer follows the push with its nominal delay, within 3% of the
    amplitude, with and without its output filter."""
    r = simulate(robot, _posture(robot), _multisine(len(robot.names)), 3.0)
    estimator = MomentumObserver(_dynamics(robot), DT, gain=100.0, output_cutoff_hz=output_hz)
    est = _estimate(estimator, r)
    lag = round(estimator.delay_s / DT)
    err = est[500 + lag :] - r.tau_ext[500 : len(r.t) - lag]
    amplitude = np.abs(r.tau_ext).max(axis=0)
    assert np.all(np.sqrt(np.mean(err**2, axis=0)) < 0.03 * amplitude)


@pytest.mark.parametrize(
    "make",
    [
        lambda d: RneaResidual(d, DT, 20.0),
        lambda d: MomentumObserver(d, DT, gain=100.0),
        lambda d: MomentumObserver(d, DT, gain=100.0, output_cutoff_hz=20.0),
    ],
    ids=["rnea", "momentum", "momentum_filtered"],
)
@pytest.mark.parametrize("robot", ROBOTS, ids=IDS)
def test_step_push_sign_and_steady_state(robot, make):
    """A step push of +2 N m on the last joint gives a positive estimate that settles on 2 N m
    on that joint and 0 on the others (the sign convention of ARCHITECTURE.md)."""
    n = len(robot.names)
    push = np.zeros(n)
    push[-1] = 2.0
    r = simulate(robot, _posture(robot), lambda t: push * (t >= 0.2), 1.5)
    est = _estimate(make(_dynamics(robot)), r)
    assert np.all(est[:200] == pytest.approx(0.0, abs=1e-6))
    assert est[260, -1] > 0.5
    np.testing.assert_allclose(est[-100:], np.tile(push, (100, 1)), atol=2e-3)


def test_reset_forgets_history():
    """After reset, the estimators give what a fresh one gives."""
    robot = TwoLink()
    r = simulate(robot, _posture(robot), _multisine(2), 0.5)
    for make in (lambda d: RneaResidual(d, DT, 20.0), lambda d: MomentumObserver(d, DT, 100.0)):
        used, fresh = make(_dynamics(robot)), make(_dynamics(robot))
        _estimate(used, r)
        used.reset()
        np.testing.assert_array_equal(_estimate(used, r), _estimate(fresh, r))


def test_unstable_observer_gain_is_refused():
    """An observer gain with K_O dt >= 1 is refused, saying to lower it."""
    with pytest.raises(ValueError, match="lower the gain"):
        MomentumObserver(_dynamics(Pendulum()), DT, gain=1000.0)


@pytest.mark.parametrize(
    "make",
    [lambda d: RneaResidual(d, DT, 20.0), lambda d: MomentumObserver(d, DT, 300.0, 16.0)],
    ids=["rnea", "momentum"],
)
def test_first_reading_with_motors_off_is_not_a_push(make):
    """A first reading whose measured torque is zero (motors not yet on) followed by readings
    of the gravity-holding torque gives no excess torque: estimators start from 'no push'."""
    robot = TwoLink()
    r = simulate(robot, _posture(robot), lambda t: np.zeros(2), 0.3)
    r.tau[0] = 0.0
    est = _estimate(make(_dynamics(robot)), r)
    assert np.abs(est).max() < 0.2


def test_fast_estimators_equal_the_reference_bit_for_bit():
    """On the bundled Torobo (20 joints) and seeded noisy readings, the fast RNEA residual and
    momentum observer give the reference code's float64 estimates, reading by reading."""
    from torobo.build import build_dynamics
    from torobo.config import load_robot_config
    from torobo.configs import DEFAULT_ROBOT

    dynamics = build_dynamics(load_robot_config(DEFAULT_ROBOT))
    rng = np.random.default_rng(11)
    n = dynamics.n
    for make in (
        lambda fast: RneaResidual(dynamics, DT, 70.0, fast=fast),
        lambda fast: MomentumObserver(dynamics, DT, 300.0, 16.0, fast=fast),
    ):
        fast, reference = make(True), make(False)
        q, dq = 0.3 * rng.normal(size=n), np.zeros(n)
        for _ in range(300):
            dq = 0.99 * dq + 0.05 * rng.normal(size=n)
            q = q + DT * dq
            tau = 3.0 * rng.normal(size=n)
            np.testing.assert_array_equal(fast.update(q, dq, tau), reference.update(q, dq, tau))
