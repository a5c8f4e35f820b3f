"""The experimenter's parts without a robot: the guidance schedule (follow, guide, release in
sim time), the shared hand state, and the reference grip's force law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from torobo.hal.mujoco.experimenter import CartesianPath, HandImpedance
from torobo.hal.mujoco.guidance import Guidance, Mode, Ramp
from torobo.hal.mujoco.hand_state import HandState
from torobo.hal.mujoco.reference_grip import ReferenceGrip, clip_norm

STILL = np.zeros((3, 2, 3))  # a path of three samples at the origin


def path(start: float = 1.0) -> CartesianPath:
    """Three samples 0.1 s apart from sim time `start`, ending at start + 0.2."""
    return CartesianPath(STILL + 0.1, start, 0.1)


def test_ramp_is_a_smoothstep_between_its_ends():
    """w goes from w_from to w_to, half way at the middle."""
    ramp = Ramp(1.0, 0.2, 0.0, 1.0)
    assert ramp.at(0.5) == 0.0
    assert ramp.at(1.1) == pytest.approx(0.5)
    assert ramp.at(2.0) == 1.0


def test_guidance_follows_guides_and_releases():
    """Follow, then guide with the grip ramping up, release ramping down, follow again."""
    g = Guidance(0.2)
    assert g.update(0.0) is Mode.FOLLOW
    assert g.grip_at(0.0) == 0.0
    g.guide(path(), now=1.0, release_at_end=False)
    assert g.update(1.1) is Mode.GUIDE
    assert g.grip_at(1.1) == pytest.approx(0.5)
    assert g.update(5.0) is Mode.GUIDE  # holds the last sample until released
    g.release(5.0)
    assert g.update(5.1) is Mode.RELEASE
    assert g.update(5.2) is Mode.FOLLOW
    assert g.path is None


def test_guidance_releases_by_itself_at_the_path_end():
    """release_at_end: the release starts at the last sample's time."""
    g = Guidance(0.2)
    g.guide(path(), now=1.0, release_at_end=True)
    assert g.update(1.25) is Mode.RELEASE
    assert g.update(1.4) is Mode.FOLLOW


def test_hand_state_begins_a_step_and_lets_go():
    """A step's mode and grip come from the schedule; after let_go no force is recorded."""
    g, s = Guidance(0.0), HandState()
    g.guide(path(), now=1.0, release_at_end=False)
    s.begin(g, 1.0)
    assert (s.mode, s.grip, s.step_time) == (Mode.GUIDE, 1.0, 1.0)
    s.target[:] = 1.0
    np.testing.assert_array_equal(s.anchors(), np.ones((2, 3)))
    s.force[:] = 3.0
    s.let_go()
    assert not s.force.any()
    assert (s.mode, s.grip) == (Mode.FOLLOW, 0.0)
    assert math.isnan(s.step_time)


def test_reference_grip_pulls_toward_the_path_and_records_it():
    """At full grip the force is K (p - x) + D (v_p - v), clipped to F_max, recorded."""
    g, s = Guidance(0.0), HandState()
    g.guide(path(0.0), now=0.0, release_at_end=False)
    gains = HandImpedance()
    grip = ReferenceGrip(s, g, (gains, gains), None)
    x, v = np.full(3, 0.05), np.zeros(3)  # 26 N away from the path: within F_max
    wrench = grip.hand_wrench(0, 0.3, x, v, np.eye(3), np.zeros(3))
    expected = gains.stiffness * (0.1 - x)  # the path holds its last sample: v_p = 0
    np.testing.assert_allclose(wrench.force, expected)
    np.testing.assert_array_equal(s.force[0], wrench.force)
    assert not s.saturated[0]
    far = grip.hand_wrench(1, 0.3, np.full(3, -1.0), v, np.eye(3), np.zeros(3))
    assert np.linalg.norm(far.force) == pytest.approx(gains.force_limit)
    assert s.saturated[1]


def test_clip_norm_scales_down_only_longer_vectors():
    """A vector over the limit keeps its direction at the limit's norm."""
    v, clipped = clip_norm(np.array([3.0, 4.0, 0.0]), 1.0)
    np.testing.assert_allclose(v, [0.6, 0.8, 0.0])
    assert clipped
    v, clipped = clip_norm(np.array([0.3, 0.4, 0.0]), 1.0)
    assert not clipped
