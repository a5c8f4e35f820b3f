"""`torobo check CONFIG`: validate a robot YAML against the schema and its model."""

from __future__ import annotations

import argparse

from torobo.config import RobotConfig, load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal.backends import backend_entry
from torobo.schema_doc import schema_markdown


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check")
    p.add_argument(
        "config", nargs="?", default=str(DEFAULT_ROBOT), help="robot YAML"
    )
    p.add_argument(
        "--schema", action="store_true", help="print the reference of every key and exit"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.schema:
        print(schema_markdown(), end="")
        return 0
    config = load_robot_config(args.config)
    print(summary(config))
    return 0


def summary(config: RobotConfig) -> str:
    c = config.control
    lines = [
        f"{config.path}: ok",
        f"robot    {config.name}, model {config.model_path.name}",
        f"backend  {config.backend.type}{backend_entry(config).summary(config)}",
        f"rates    control {c.rate_hz:g} Hz, planner {c.planner_rate_hz:g} Hz "
        f"(every {config.planner_period_ticks} ticks)",
        f"planner  {', '.join(config.planner_joints)}",
        f"joints   {len(config.joints)}",
        f"  {'name':<20} {'home [rad]':>10} {'limits [rad]':>20} {'vel [rad/s]':>11} "
        f"{'torque [N m]':>12}",
    ]
    for name, j in config.joints.items():
        lo, hi = j.position_limits
        lines.append(
            f"  {name:<20} {j.home:10.3f} {f'[{lo:.3f}, {hi:.3f}]':>20} "
            f"{j.velocity_limit:11.2f} {j.torque_limit:12.1f}"
        )
    return "\n".join(lines)
