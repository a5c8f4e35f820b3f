"""The safety limiter in isolation: the properties the loop relies on."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.controllers.errors import NonFiniteTargetError
from torobo.controllers.law.limiter import SafetyLimiter

DT = 1e-3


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


def test_limiter_takes_huge_finite_targets_as_the_fast_path_does():
    """Targets near 1e308 are finite: both are clipped to the speed ramp (the reference
    path's finiteness check summed them to inf and faulted; the fast law did not)."""
    limiter = _limiter()
    out = limiter.limit(np.array([1e308, 1.7e308]), np.zeros(2))
    np.testing.assert_allclose(out, [0.002, 0.002])


def test_fast_law_and_reference_limiter_agree_on_huge_targets():
    """A hold target of +-1e308 on every joint: the compiled law and the reference limiter
    give the same safe target (docs/control.md says the two paths are equal)."""
    from torobo.build import build_law
    from torobo.config import load_robot_config
    from torobo.configs import DEFAULT_ROBOT
    from torobo.controllers.law import FastLaw, ReferenceLaw

    params = build_law(load_robot_config(DEFAULT_ROBOT))
    ref, fast = ReferenceLaw(params), FastLaw(params)
    q = np.zeros(len(params.joint_names))
    ref.limiter.reset(q)
    fast.reset(q)
    huge = np.where(np.arange(len(q)) % 2 == 0, 1e308, -1e308)
    zeros = np.zeros(len(q))
    out = fast.step(zeros, q, zeros, zeros[params.planner_indices], None, limit_only=True,
                    hold=huge)  # fmt: skip
    np.testing.assert_array_equal(out.target, ref.limiter.limit(huge, q))
