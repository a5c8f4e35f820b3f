"""The planners of the command line: the loop's built-in ones and the PV-RNN."""

from __future__ import annotations

from torobo.configs import DEFAULT_MODEL
from torobo.controllers.errors import PlannerError
from torobo.controllers.planner import Planner
from torobo.controllers.planner_registry import PLANNERS as BUILT_IN
from torobo.controllers.planner_registry import PlannerEntry
from torobo.hal.config import RobotConfig
from torobo.pvrnn.planner import PvrnnPlanner


def _pvrnn(config: RobotConfig, args: list[str]) -> Planner:
    if len(args) > 2:
        raise PlannerError(f"planner usage: pvrnn [CHECKPOINT [W]] (got {args})")
    checkpoint = args[0] if args else str(DEFAULT_MODEL)
    try:
        w = None if len(args) < 2 else float(args[1])
    except ValueError:
        raise PlannerError(f"pvrnn: W must be a number, got `{args[1]}`") from None
    planner = PvrnnPlanner.from_checkpoint(checkpoint, joint_names=config.planner_joints)
    if w is not None:
        planner.set_meta_priors(w=[w] * len(planner.regression.model.cfg.layers))
    return planner


PLANNERS: dict[str, PlannerEntry] = {
    **BUILT_IN,
    "pvrnn": PlannerEntry(
        _pvrnn,
        "pvrnn [CHECKPOINT [W]]: PV-RNN with online error regression (default: the bundled "
        "model 1; W: the meta-prior w^i of every layer, default the trained one)",
    ),
}
