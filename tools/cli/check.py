"""`torobo check CONFIG`: validate a robot YAML against the schema and its model."""

from __future__ import annotations

import argparse

from torobo.config import RobotConfig, load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal.can.arrangement import bus_loads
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
        f"backend  {config.backend.type}"
        + (f" ({config.backend.mujoco.pacing})" if config.backend.type == "mujoco" else "")
        + (_can_summary(config) if config.backend.type == "can" else "")
        + (_mcc_summary(config) if config.backend.type == "master_controller" else ""),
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


def _can_summary(config: RobotConfig) -> str:
    """Interface, pacing and every bus with its worst-case load (docs/can.md)."""
    can = config.backend.can
    lines = [f" ({can.interface}, {can.pacing}, device {can.device})"]
    for i, (bus, load) in enumerate(zip(can.buses, bus_loads(config), strict=True)):
        lines.append(
            f"\n  bus {i} {bus.channel}: {len(bus.joints)} joints, {load.frames_per_s:.0f} "
            f"frames/s, worst-case load {100 * load.load:.1f}% at {can.bitrate}/"
            f"{can.data_bitrate} bit/s"
        )
    return "".join(lines)


def _mcc_summary(config: RobotConfig) -> str:
    """Transport, compliance and every controller, then what is still unverified
    (docs/hardware.md)."""
    from torobo.hal.master_controller.protocol import UNVERIFIED
    from torobo.hal.master_controller.transport import link_specs

    mc = config.backend.master_controller
    lines = [f" ({mc.transport}, compliance {mc.compliance}, {mc.pacing}, device {mc.device})"]
    for spec, c in zip(link_specs(mc), mc.controllers, strict=True):
        lines.append(f"\n  controller {spec}: {len(c.joints)} joints")
    lines.append("\n  unverified (check with `torobo probe`, docs/hardware.md):")
    lines += [f"\n    {name}: {value}" for name, value in UNVERIFIED.items()]
    return "".join(lines)
