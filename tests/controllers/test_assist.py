"""The torque assist: c e~ on the planner joints, bounded; bad settings refused."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.controllers.errors import ControlSettingError
from torobo.controllers.law.assist import TorqueAssist


def test_assist_multiplies_the_planner_joints_excess_torque_within_its_bound():
    """c e~ on each planner joint (config index 1 and 3), clipped to +-limit; zero elsewhere."""
    assist = TorqueAssist(np.array([6.0, 2.0]), np.array([30.0, 3.0]), np.array([1, 3]), 4)
    torque = assist.torque(np.array([9.0, 2.0, 9.0, -4.0]))
    np.testing.assert_array_equal(torque, [0.0, 12.0, 0.0, -3.0])


@pytest.mark.parametrize(
    ("gain", "limit", "message"),
    [
        ([-1.0], [1.0], r"assist gain must be finite and >= 0"),
        ([1.0], [np.inf], r"assist limit must be finite and >= 0"),
    ],
)
def test_assist_refuses_negative_or_infinite_settings(gain, limit, message):
    with pytest.raises(ControlSettingError, match=message):
        TorqueAssist(np.array(gain), np.array(limit), np.array([0]), 1)
