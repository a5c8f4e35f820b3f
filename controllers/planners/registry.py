"""The planners `torobo run` can use, by name: the one registry. Adding a planner is one entry
in `PLANNERS`: a factory `(config, args) -> Planner` of the robot config and the command
line's words after the planner's name, and a one-line usage."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from torobo.configs import DEFAULT_MODEL
from torobo.controllers.errors import PlannerError
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.planners.planner import Planner
from torobo.controllers.planners.replay import ReplayPlanner
from torobo.hal.config import HalConfig


class PlannerEntry(NamedTuple):
    """How to build a planner from the robot config and the command line's words after its
    name, and what to tell the user about it."""

    factory: Callable[[HalConfig, list[str]], Planner]
    usage: str


def _hold(config: HalConfig, args: list[str]) -> Planner:
    _expect(args, 0, "hold")
    return HoldPlanner()


def _replay(config: HalConfig, args: list[str]) -> Planner:
    """`replay FILE [K]`: K (`torobo run --sequence K`) picks a sequence of an .npz."""
    if len(args) not in (1, 2):
        _expect(args, 1, "replay FILE")
    path, sequence = args[0], args[1] if len(args) == 2 else None
    if not path.lower().endswith(".npz"):
        if sequence is not None:
            raise PlannerError(f"--sequence {sequence}: only an .npz file has sequences")
        return ReplayPlanner.from_file(path, config.planner_joints)
    from torobo.pvrnn.errors import PvrnnError  # deferred: the PV-RNN's file formats
    from torobo.pvrnn.movement import load_movement

    try:
        k = int(sequence) if sequence is not None else 0
        trajectory = load_movement(path).sequence(k, tuple(config.planner_joints))
    except ValueError:
        raise PlannerError(f"--sequence {sequence}: a whole number") from None
    except PvrnnError as exc:
        raise PlannerError(f"replay {path}: {exc}") from None
    return ReplayPlanner(trajectory)


def _pvrnn(config: HalConfig, args: list[str]) -> Planner:
    from torobo.pvrnn.planner import PvrnnPlanner  # deferred: torch only for this planner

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
    "hold": PlannerEntry(_hold, "hold: keep the planner joints where they start"),
    "replay": PlannerEntry(
        _replay,
        "replay FILE: play a trajectory of the planner joints (.npy or .csv, rad; or a "
        "teaching-data or generated .npz, its sequence --sequence K)",
    ),
    "pvrnn": PlannerEntry(
        _pvrnn,
        "pvrnn [CHECKPOINT [W]]: PV-RNN with online error regression (without CHECKPOINT the "
        "bundled model 1; W: the meta-prior w^i of every layer, else the trained one)",
    ),
}


def make_planner(
    config: HalConfig,
    name: str,
    args: list[str] | None = None,
    planners: dict[str, PlannerEntry] = PLANNERS,
) -> Planner:
    """The planner called `name` in `planners` (default: the registry), built with its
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
