"""Planners of the planner joints: the `Planner` protocol (anything that, given the observed
angles, returns the next targets), the hold and replay planners, and the one registry of the
planners `torobo run` offers (hold, replay, pvrnn)."""

from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.planners.planner import Planner, PlannerStep
from torobo.controllers.planners.registry import PLANNERS, PlannerEntry, make_planner
from torobo.controllers.planners.replay import ReplayPlanner

__all__ = [
    "PLANNERS",
    "HoldPlanner",
    "Planner",
    "PlannerEntry",
    "PlannerStep",
    "ReplayPlanner",
    "make_planner",
]
