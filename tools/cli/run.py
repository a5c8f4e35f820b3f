"""`torobo run CONFIG`: run the control loop on the configured robot with a chosen planner,
record everything into a run folder, and report what happened."""

from __future__ import annotations

import argparse
import contextlib
import datetime
import math
import sys
from pathlib import Path

from torobo.build import MODES
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.planners.registry import PLANNERS, make_planner
from torobo.errors import ToroboError
from torobo.hal.errors import ConfigError
from torobo.tools.cli.inputs import add_record_argument, add_rerun_argument, parse_settings

EXIT = {"completed": 0, "fault": 1, "interrupted": 130}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        description="Run the control loop on the robot of CONFIG (its backend) with a planner; "
        "record every tick into a run folder. Ctrl-C holds the posture, then stops. Exit code "
        "0 when the run completed, 1 on a fault, 130 when stopped. Give CONFIG before "
        "--planner (which takes the words after it).",
    )
    p.add_argument("config", nargs="?", default=str(DEFAULT_ROBOT), help="robot YAML")
    p.add_argument(
        "--planner",
        nargs="+",
        default=["hold"],
        metavar=("NAME", "ARG"),
        help="planner and its arguments: " + "; ".join(e.usage for e in PLANNERS.values()),
    )
    p.add_argument(
        "--sequence",
        type=int,
        default=None,
        help="replay: which sequence of a teaching-data or generated .npz; default: 0",
    )
    p.add_argument("--duration", type=float, default=10.0, help="run length [s of robot time]")
    p.add_argument("--seed", type=int, default=None, help="simulation noise seed (MuJoCo)")
    p.add_argument("--mode", choices=MODES, default=None, help="loop mode; default: from config")
    add_record_argument(p, "full")
    p.add_argument(
        "--out", default=None, help="run folder; default: runs/<robot>-<date>-<time>-<planner>"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a robot YAML setting, e.g. --set controller.k_p=0.004 (repeatable)",
    )
    add_rerun_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from torobo.build import build_loop, default_mode  # deferred: the whole stack
    from torobo.config import load_robot_config, override
    from torobo.hal.backends import make_robot
    from torobo.tools.cli.progress import LoopBar, bars
    from torobo.tools.interaction.recording import recording

    config = load_robot_config(args.config)
    settings = parse_settings(args.set)
    if args.seed is not None:
        settings["backend.mujoco.seed"] = args.seed
    if settings:
        config = override(config, settings)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ConfigError(f"--duration {args.duration}: give a positive number of seconds")
    name, planner_args = args.planner[0], args.planner[1:]
    if args.sequence is not None:
        if name != "replay":
            raise ConfigError(f"--sequence {args.sequence}: only for --planner replay FILE.npz")
        planner_args = [*planner_args, str(args.sequence)]
    planner = make_planner(config, name, planner_args)
    folder = Path(args.out) if args.out else _default_folder(config.name, name)
    mode = args.mode or default_mode(config)
    robot = make_robot(config)
    try:
        robot.connect()
        hooks = []
        if args.rerun:
            from torobo.tools.view.stream import live_hooks

            hooks = live_hooks(args.rerun, f"torobo run {name}", config)
        loop = build_loop(
            config,
            robot,
            planner,
            folder=folder,
            mode=mode,
            hooks=hooks,
            recording=recording(args.record, tuple(config.planner_joints)),
            metadata={"planner": {"name": name, "args": planner_args}, "command": sys.argv},
        )
        print(
            f"running {config.name} ({config.backend.type}, {mode}) with planner {name} for "
            f"{args.duration:g} s; Ctrl-C stops safely",
            flush=True,
        )
        with bars(quiet=args.quiet) as progress:
            bar = LoopBar(progress, "run", args.duration)
            result = loop.run(args.duration, progress=bar)
            if result.status == "completed":
                bar.finish()
    except BaseException:
        with contextlib.suppress(ToroboError):  # the error that ended the run is the one to tell
            robot.close()
        raise
    for hook in hooks:  # the live streams: all sent before the command ends
        hook.rec.flush()
    print(result.summary())
    try:
        robot.close()
    except ToroboError as exc:  # e.g. the link that ended the run in a fault, still down
        print(f"error: closing the robot failed: {exc}", file=sys.stderr)
        return max(EXIT[result.status], EXIT["fault"])
    return EXIT[result.status]


def _default_folder(robot: str, planner: str) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{robot}-{stamp}-{planner}"
