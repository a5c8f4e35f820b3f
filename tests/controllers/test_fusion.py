"""The gain-fusion target law (paper Eq. target joint angle) in isolation."""

from __future__ import annotations

import numpy as np

from torobo.controllers.law.fusion import GainFusion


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
