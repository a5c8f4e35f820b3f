"""The hold planner: it keeps the planner joints where the run started."""

from __future__ import annotations

import numpy as np

from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.planners.planner import Planner


def test_hold_returns_reset_posture():
    """Hold returns the angles it was reset with, whatever it observes later."""
    p = HoldPlanner()
    p.reset(np.array([0.1, 0.2]))
    np.testing.assert_array_equal(p.step(np.array([5.0, 5.0])), [0.1, 0.2])
    assert p.diagnostics() == {}
    assert isinstance(p, Planner)
