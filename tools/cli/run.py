"""`torobo run CONFIG`: run the control loop on the configured robot with a chosen planner,
record everything into a run folder, and report what happened."""

from __future__ import annotations

import argparse
import datetime
import math
import sys
from pathlib import Path

from torobo.build import MODES, build_loop, default_mode
from torobo.config import load_robot_config, override
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.planners.registry import PLANNERS, make_planner
from torobo.controllers.runtime.statistics import LoopStats
from torobo.hal.errors import ConfigError
from torobo.hal.factory import make_robot
from torobo.tools.cli.inputs import parse_settings

EXIT = {"completed": 0, "fault": 1, "interrupted": 130}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run the control loop with a planner and record it",
        description="Run the control loop on the robot of CONFIG (its backend) with a planner; "
        "record every tick into a run folder. Ctrl-C holds the posture, then stops. Exit code "
        "0 when the run completed, 1 on a fault, 130 when stopped. Give CONFIG before "
        "--planner (which takes the words after it).",
    )
    p.add_argument(
        "config", nargs="?", default=str(DEFAULT_ROBOT), help="robot YAML (default: bundled)"
    )
    p.add_argument(
        "--planner",
        nargs="+",
        default=["hold"],
        metavar=("NAME", "ARG"),
        help="planner and its arguments: " + "; ".join(e.usage for e in PLANNERS.values()),
    )
    p.add_argument("--duration", type=float, default=10.0, help="run length [s] (default 10)")
    p.add_argument("--seed", type=int, default=None, help="simulation noise seed (MuJoCo)")
    p.add_argument("--mode", choices=MODES, default=None, help="loop mode (default: from config)")
    p.add_argument(
        "--out", default=None, help="run folder (default: runs/<robot>-<date>-<time>-<planner>)"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a robot YAML setting, e.g. --set controller.k_p=0.004 (repeatable)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    config = load_robot_config(args.config)
    settings = parse_settings(args.set)
    if args.seed is not None:
        settings["backend.mujoco.seed"] = args.seed
    if settings:
        config = override(config, settings)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ConfigError(f"--duration {args.duration}: give a positive number of seconds")
    name, planner_args = args.planner[0], args.planner[1:]
    planner = make_planner(config, name, planner_args)
    folder = Path(args.out) if args.out else _default_folder(config.name, name)
    mode = args.mode or default_mode(config)
    with make_robot(config) as robot:
        robot.connect()
        loop = build_loop(
            config,
            robot,
            planner,
            folder=folder,
            mode=mode,
            metadata={"planner": {"name": name, "args": planner_args}, "command": sys.argv},
        )
        print(
            f"running {config.name} ({config.backend.type}, {mode}) with planner {name} for "
            f"{args.duration:g} s; Ctrl-C stops safely",
            flush=True,
        )
        progress = None if args.quiet else _Progress(args.duration)
        result = loop.run(args.duration, progress=progress)
    if progress is not None and progress.shown:
        print(file=sys.stderr)
    print(result.summary())
    return EXIT[result.status]


def _default_folder(robot: str, planner: str) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{robot}-{stamp}-{planner}"


class _Progress:
    """One status line on stderr, rewritten in place."""

    def __init__(self, duration: float) -> None:
        self.duration = duration
        self.shown = False

    def __call__(self, s: LoopStats) -> None:
        self.shown = True
        median = s.tick_s.get("median_s", float("nan")) * 1e6
        print(
            f"\r  t {s.sim_time_s:7.2f} / {self.duration:g} s  {s.realtime_factor:5.1f}x real "
            f"time  tick {median:5.0f} us  overruns {s.overruns}  planner misses "
            f"{s.planner_misses}",
            end="",
            file=sys.stderr,
            flush=True,
        )
