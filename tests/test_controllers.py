"""PID, target law and safety limiter in isolation: the properties the loop relies on."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.controllers.errors import NonFiniteTargetError
from torobo.controllers.law.fusion import GainFusion
from torobo.controllers.law.limiter import SafetyLimiter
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


def test_fusion_follows_planner_and_yields_to_push():
    """Eq. target joint angle: k_r = 1 gives the planner's target; k_r = 0 gives the measured
    angle plus k_p times the excess torque; non-planner joints target home."""
    home = np.array([0.0, 0.5, 1.0])
    q = np.array([0.1, 0.2, 0.3])
    e = np.array([2.0, -4.0, 8.0])
    follow = GainFusion(np.ones(2), np.zeros(2), np.array([0, 2]), home)
    np.testing.assert_allclose(follow.target(q, np.array([0.7, 0.9]), e), [0.7, 0.5, 0.9])
    yield_ = GainFusion(np.zeros(2), np.array([0.01, 0.02]), np.array([0, 2]), home)
    np.testing.assert_allclose(yield_.target(q, np.array([0.7, 0.9]), e), [0.12, 0.5, 0.46])
    mixed = GainFusion(np.array([0.5, 0.5]), np.array([0.01, 0.0]), np.array([0, 2]), home)
    np.testing.assert_allclose(mixed.target(q, np.array([0.7, 0.9]), e), [0.42, 0.5, 0.6])


def _limiter(**kw) -> SafetyLimiter:
    args = {
        "lower": [-1.0, -1.0],
        "upper": [1.0, 1.0],
        "margin": 0.1,
        "max_speed": 2.0,
        "max_tracking_error": 0.3,
        "dt": DT,
        "joint_names": ("a", "b"),
    }
    args.update(kw)
    limiter = SafetyLimiter(**args)
    limiter.reset(np.zeros(2))
    return limiter


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_limiter_non_finite_target_faults(bad):
    """A NaN or infinite target raises NonFiniteTargetError naming the joint."""
    limiter = _limiter()
    with pytest.raises(NonFiniteTargetError, match="the target of b is") as info:
        limiter.limit(np.array([0.0, bad]), np.zeros(2))
    assert info.value.joint == 1


def test_limiter_target_outside_range_is_kept_inside_margin():
    """A target past the limits ends at the limit minus the margin, however long it is held."""
    limiter = _limiter(max_speed=1e3, max_tracking_error=10.0)
    for _ in range(5):
        out = limiter.limit(np.array([5.0, -5.0]), np.zeros(2))
    np.testing.assert_allclose(out, [0.9, -0.9])
    assert list(limiter.stats.range) == [5, 5]


def test_limiter_too_fast_target_ramps_at_max_speed():
    """A jump of the target becomes a ramp at max_speed: max_speed * dt per tick."""
    limiter = _limiter()
    outs = [limiter.limit(np.array([0.5, -0.5]), np.zeros(2)) for _ in range(3)]
    np.testing.assert_allclose(outs, [[0.002, -0.002], [0.004, -0.004], [0.006, -0.006]])
    assert list(limiter.stats.speed) == [3, 3]


def test_limiter_tracking_bound_near_measured_position():
    """The target stays within max_tracking_error of the measured position."""
    limiter = _limiter(max_speed=1e3)
    out = limiter.limit(np.array([0.8, 0.8]), np.array([0.0, 0.6]))
    np.testing.assert_allclose(out, [0.3, 0.8])
    assert list(limiter.stats.tracking) == [1, 0]


def test_limiter_passes_safe_targets_unchanged():
    """A slow target inside the range and near the joint passes exactly."""
    limiter = _limiter()
    target = np.array([0.001, -0.0015])
    np.testing.assert_array_equal(limiter.limit(target, np.zeros(2)), target)
    assert limiter.stats.speed.sum() == limiter.stats.tracking.sum() == 0


def test_limiter_margin_too_large_is_refused():
    """A margin that leaves no room inside a joint's range is refused, naming the joint."""
    with pytest.raises(ValueError, match="leaves no room in the range of a"):
        _limiter(lower=[-0.1, -1.0], upper=[0.1, 1.0])
