"""The planners `torobo run` can use, by name. Adding a planner is one entry in `PLANNERS`:
a factory `(config, args) -> Planner` and a one-line help."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from torobo.controllers.errors import PlannerError
from torobo.controllers.hold import HoldPlanner
from torobo.controllers.planner import Planner
from torobo.controllers.replay import ReplayPlanner
from torobo.hal.config import RobotConfig


class PlannerEntry(NamedTuple):
    """How to build a planner from the robot config and the command line's words after its
    name, and what to tell the user about it."""

    factory: Callable[[RobotConfig, list[str]], Planner]
    usage: str


def _hold(config: RobotConfig, args: list[str]) -> Planner:
    _expect(args, 0, "hold")
    return HoldPlanner()


def _replay(config: RobotConfig, args: list[str]) -> Planner:
    _expect(args, 1, "replay FILE")
    return ReplayPlanner.from_file(args[0], config.planner_joints)


PLANNERS: dict[str, PlannerEntry] = {
    "hold": PlannerEntry(_hold, "hold: keep the planner joints where they start"),
    "replay": PlannerEntry(
        _replay, "replay FILE: play a trajectory of the planner joints (.npy or .csv, rad)"
    ),
}


def make_planner(
    config: RobotConfig,
    name: str,
    args: list[str] | None = None,
    planners: dict[str, PlannerEntry] = PLANNERS,
) -> Planner:
    """The planner called `name` in `planners` (default: the built-in ones), built with its
    arguments `args`.

    Raises:
        PlannerError: unknown name, wrong arguments, or a planner that cannot be built.
    """
    entry = planners.get(name)
    if entry is None:
        raise PlannerError(
            f"unknown planner `{name}`; choose one of: "
            + "; ".join(e.usage for e in planners.values())
        )
    return entry.factory(config, list(args or []))


def _expect(args: list[str], n: int, usage: str) -> None:
    if len(args) != n:
        raise PlannerError(f"planner usage: {usage} (got {len(args)} argument(s): {args})")
