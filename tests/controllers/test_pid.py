"""The PID in isolation: the properties the loop relies on."""

from __future__ import annotations

import numpy as np

from torobo.controllers.law.pid import Pid

DT = 1e-3


def _pid(**kw) -> Pid:
    gains = {
        "kp": [100.0, 50.0],
        "ki": [0.0, 0.0],
        "kd": [10.0, 5.0],
        "i_limit": [0.0, 0.0],
        "torque_limit": [20.0, 20.0],
    }
    gains.update(kw)
    return Pid(**{k: np.array(v) for k, v in gains.items()}, dt=DT, derivative_cutoff_hz=1e3)


def test_pid_proportional_and_damping():
    """At rest the PID is kp times the error; at the target it is -kd times the velocity."""
    pid = _pid()
    np.testing.assert_allclose(
        pid.update(np.array([0.1, -0.2]), np.zeros(2), np.zeros(2)), [10.0, -10.0]
    )
    pid = _pid()
    np.testing.assert_allclose(
        pid.update(np.zeros(2), np.zeros(2), np.array([1.0, -2.0])), [-10.0, 10.0]
    )


def test_pid_output_clamped_and_feedforward_added():
    """Feedforward adds before the clip; the output never exceeds the torque limits."""
    pid = _pid()
    u = pid.update(np.array([1.0, 0.0]), np.zeros(2), np.zeros(2), np.array([0.0, 3.0]))
    np.testing.assert_allclose(u, [20.0, 3.0])
    u = pid.update(np.array([-5.0, 5.0]), np.zeros(2), np.zeros(2), np.array([-50.0, 50.0]))
    np.testing.assert_allclose(u, [-20.0, 20.0])


def test_pid_derivative_on_measurement_no_kick():
    """A step of the target changes the output by kp times the step only (no derivative kick)."""
    pid = _pid()
    pid.update(np.zeros(2), np.zeros(2), np.zeros(2))
    u = pid.update(np.array([0.5, 0.5]), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(u, [20.0, 20.0])  # kp * 0.5 (clipped for joint 0 at 20)
    pid = _pid()
    pid.update(np.zeros(2), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(pid.update(np.full(2, 0.1), np.zeros(2), np.zeros(2)), [10.0, 5.0])


def test_pid_integral_bounded_by_i_limit():
    """A constant error integrates at ki per second until the integral reaches i_limit."""
    pid = _pid(kp=[0.0, 0.0], kd=[0.0, 0.0], ki=[10.0, 10.0], i_limit=[2.0, 0.5])
    for _ in range(100):  # 0.1 s of error 1 rad: ki * 0.1 = 1 N m
        u = pid.update(np.ones(2), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(u, [1.0, 0.5], atol=1e-9)


def test_pid_anti_windup_freezes_while_saturated():
    """While the output saturates in the error's direction the integral does not grow, so the
    joint does not overshoot by the wound-up integral afterwards."""
    pid = _pid(kp=[100.0, 100.0], ki=[100.0, 100.0], i_limit=[100.0, 100.0], kd=[0.0, 0.0])
    for _ in range(1000):  # large error: kp alone saturates the output
        pid.update(np.ones(2), np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(pid.integral, [0.0, 0.0])
    pid.update(np.full(2, 0.01), np.zeros(2), np.zeros(2))  # small error: integrates again
    np.testing.assert_allclose(pid.integral, [1e-3, 1e-3])


def test_pid_damping_follows_the_target_laws_planner_term():
    """With a derivative scale s (k_r on a planner joint) and a base damping b, the damping is
    kd s (v_ref - dq) - b dq: at k_r = 0 only b damps, a reference velocity is not damped
    against, and a hold gets the full kd + b whatever s is."""
    pid = _pid(derivative_scale=np.array([0.0, 1.0]), damping=np.array([2.0, 0.0]))
    dq = np.array([1.0, 1.0])
    np.testing.assert_allclose(pid.update(np.zeros(2), np.zeros(2), dq), [-2.0, -5.0])
    pid = _pid(derivative_scale=np.array([0.0, 1.0]), damping=np.array([2.0, 0.0]))
    u = pid.update(np.zeros(2), np.zeros(2), dq, reference_velocity=np.array([1.0, 1.0]))
    np.testing.assert_allclose(u, [-2.0, 0.0])  # joint 1 moves with its reference: no damping
    pid = _pid(derivative_scale=np.array([0.0, 1.0]), damping=np.array([2.0, 0.0]))
    u = pid.update(np.zeros(2), np.zeros(2), dq, reference_velocity=np.ones(2), hold=True)
    np.testing.assert_allclose(u, [-12.0, -5.0])  # a hold damps with kd + b, ignores v_ref
