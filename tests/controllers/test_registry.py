"""The one planner registry `torobo run` chooses from."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.errors import PlannerError
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.planners.registry import PLANNERS, make_planner
from torobo.controllers.planners.replay import ReplayPlanner


def test_registry_builds_planners_and_refuses_bad_usage(tmp_path):
    """The registry builds hold and replay, and refuses unknown names and wrong arguments."""
    config = load_robot_config(DEFAULT_ROBOT)
    assert set(PLANNERS) >= {"hold", "replay"}
    assert isinstance(make_planner(config, "hold"), HoldPlanner)
    np.save(tmp_path / "t.npy", np.zeros((3, 4)))
    assert isinstance(make_planner(config, "replay", [str(tmp_path / "t.npy")]), ReplayPlanner)
    with pytest.raises(PlannerError, match="unknown planner `dance`; choose one of: hold"):
        make_planner(config, "dance")
    with pytest.raises(PlannerError, match=r"planner usage: replay FILE \(got 0 argument"):
        make_planner(config, "replay")
