"""The planner reference between planner steps: `hold` jumps to each prediction, `smooth`
reaches it in one planner period with continuous position, velocity and acceleration, within
the speed bound, and rests there when no new prediction comes; an unknown interpolation is
refused."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.controllers.errors import ControllerError
from torobo.controllers.runtime.reference import PlannerReference

DT, EVERY = 1e-3, 100


def test_hold_jumps_to_each_prediction():
    ref = PlannerReference("hold", EVERY, DT)
    ref.reset(np.zeros(2))
    ref.apply(np.array([0.1, -0.2]))
    for _ in range(EVERY):
        ref.advance()
        np.testing.assert_array_equal(ref.position, [0.1, -0.2])
        np.testing.assert_array_equal(ref.velocity, [0.0, 0.0])


def test_smooth_reaches_each_prediction_in_one_period_smoothly():
    """Predictions of a ramp at 1 rad/s: the reference arrives at each one exactly after
    `every` ticks, at the ramp's velocity, with no jump of position, velocity or acceleration
    at a planner step; its acceleration is its velocity's derivative."""
    ref = PlannerReference("smooth", EVERY, DT)
    ref.reset(np.zeros(1))
    positions, velocities, accelerations = [], [], []
    for k in range(1, 5):
        ref.apply(np.array([0.1 * k]))
        for _ in range(EVERY):
            ref.advance()
            positions.append(ref.position[0])
            velocities.append(ref.velocity[0])
            accelerations.append(ref.acceleration[0])
        assert ref.position[0] == pytest.approx(0.1 * k, abs=1e-12)
        assert ref.velocity[0] == pytest.approx(1.0, abs=1e-9)
    p, v, a = map(np.array, (positions, velocities, accelerations))
    assert np.abs(np.diff(p)).max() < 2e-3  # no jump: at most a tick at 2 rad/s
    assert np.abs(np.diff(v)).max() < 0.05
    assert np.abs(np.diff(a)).max() < 5.0  # rad/s^2 per tick: no step of the acceleration
    np.testing.assert_allclose(np.diff(v) / DT, (a[1:] + a[:-1]) / 2, rtol=0, atol=0.05)
    assert v[-EVERY:] == pytest.approx(1.0, abs=1e-6)  # on the ramp, it moves at its speed


def test_smooth_rests_at_a_prediction_when_no_new_one_comes():
    ref = PlannerReference("smooth", EVERY, DT)
    ref.reset(np.zeros(1))
    ref.apply(np.array([0.2]))
    for _ in range(EVERY + 5):
        ref.advance()
    assert ref.position[0] == pytest.approx(0.2, abs=1e-12)
    assert ref.velocity[0] == 0.0
    assert ref.acceleration[0] == 0.0


def test_unknown_interpolation_is_refused():
    with pytest.raises(ControllerError, match=r"unknown planner interpolation `linear`"):
        PlannerReference("linear", EVERY, DT)


def test_smooth_stretches_to_respect_the_speed_bound():
    """A prediction 0.5 rad away (5 rad/s for one planner period) under a bound of 2 rad/s:
    the reference never exceeds the bound, and gets there in the shortest stretch that keeps
    it (from rest to the bound's speed, with continuous acceleration: 5 planner periods)."""
    ref = PlannerReference("smooth", EVERY, DT, max_speed=np.array([2.0]))
    ref.reset(np.zeros(1))
    ref.apply(np.array([0.5]))
    speeds, ticks = [], 0
    while ref.position[0] < 0.5 - 1e-12:
        ref.advance()
        speeds.append(abs(ref.velocity[0]))
        ticks += 1
    assert max(speeds) <= 2.0
    assert ticks == 5 * EVERY


@pytest.mark.parametrize("bounded", [True, False])
def test_fast_reference_equals_the_reference_bit_for_bit(bounded):
    """The compiled search and evaluation give the numpy code's float64 numbers, tick by
    tick, over seeded predictions near and far (segments stretched, accelerations
    restarted) and over rests where no prediction comes."""
    rng = np.random.default_rng(7)
    bound = np.array([1.8, 1.8, 0.9, 0.9]) if bounded else None
    fast, reference = (PlannerReference("smooth", EVERY, DT, bound, fast=f) for f in (True, False))
    theta = rng.normal(size=4)
    for ref in (fast, reference):
        ref.reset(theta)
    for step in range(40):
        prediction = theta + rng.normal(scale=1.5 if step % 5 == 0 else 0.2, size=4)
        for ref in (fast, reference):
            ref.apply(prediction)
        assert fast._span == reference._span
        for _ in range(int(rng.integers(20, 3 * EVERY))):
            for ref in (fast, reference):
                ref.advance()
            for a, b in (
                (fast.position, reference.position),
                (fast.velocity, reference.velocity),
                (fast.acceleration, reference.acceleration),
            ):
                np.testing.assert_array_equal(a, b)
