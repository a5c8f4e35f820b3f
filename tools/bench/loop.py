"""Control-loop cost: tick overhead without physics, and the lockstep real-time factor.

`overhead`: the full control tick (read, estimate, planner, fuse, limit, PID, write, record)
on a robot without physics (NullRobot: 20 joints, readings at home), timed by the loop
itself per tick; cases for each estimator, without recording, and with the reference objects
instead of the compiled fast path. Goal (issue 3): median at most 50 us. `lockstep`: the loop
with the hold planner on the MuJoCo backend in lockstep, robot time over wall time; goal at
least 10x. `physics_only` is the same backend ticked
with a constant command and no stack, the ceiling the loop's factor is measured against.
Numbers are medians over repeats (each repeat's median or factor).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from torobo.build import build_dynamics, build_loop
from torobo.config import load_robot_config, override
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.planners.hold import HoldPlanner
from torobo.hal.backends import make_robot
from torobo.hal.robot import Command
from torobo.hal.testing import NullRobot


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default=str(DEFAULT_ROBOT), help="robot YAML")
    parser.add_argument("--ticks", type=int, default=5000, help="ticks per overhead repeat")
    parser.add_argument("--seconds", type=float, default=5.0, help="robot time per lockstep repeat")
    parser.add_argument("--repeats", type=int, default=5, help="repeats per case")


def _overhead(config, record: bool, fast: bool, ticks: int) -> dict:
    gravity = build_dynamics(config).gravity(config.joint_array("home"))
    robot = NullRobot(config, torque=gravity)
    robot.connect()
    with tempfile.TemporaryDirectory() as tmp:
        folder = f"{tmp}/run" if record else None
        loop = build_loop(config, robot, HoldPlanner(), folder=folder)
        loop.fast = fast
        result = loop.run(ticks / config.control.rate_hz)
    return result.stats.tick_s


def _lockstep(config, seconds: float) -> float:
    robot = make_robot(config)
    robot.connect()
    with tempfile.TemporaryDirectory() as tmp:
        result = build_loop(config, robot, HoldPlanner(), folder=f"{tmp}/run").run(seconds)
    robot.close()
    return result.stats.realtime_factor


def _physics_only(config, seconds: float) -> float:
    robot = make_robot(config)
    robot.connect()
    robot.activate()
    command = Command.torque(build_dynamics(config).gravity(config.joint_array("home")))
    n = round(seconds * config.control.rate_hz)
    t0 = time.perf_counter()
    for _ in range(n):
        robot.read()
        robot.write(command)
    wall = time.perf_counter() - t0
    robot.close()
    return n / config.control.rate_hz / wall


def _median_of(summaries: list[dict]) -> dict:
    return {k: float(np.median([s[k] for s in summaries])) for k in ("median_s", "p99_s", "max_s")}


def run(args: argparse.Namespace) -> dict:
    config = load_robot_config(args.config)
    config = override(config, {"backend.mujoco.pacing": "lockstep", "backend.mujoco.viewer": False})
    momentum = override(config, {"estimator.method": "momentum"})
    out: dict = {"joints": len(config.joints), "goal": {"median_s_max": 50e-6, "rtf_min": 10.0}}
    cases = {
        "rnea_recorded": (config, True, True),
        "momentum_recorded": (momentum, True, True),
        "rnea_unrecorded": (config, False, True),
        "rnea_recorded_reference_path": (config, True, False),
    }
    overhead = {}
    for name, (cfg, record, fast) in cases.items():
        runs = [_overhead(cfg, record, fast, args.ticks) for _ in range(args.repeats)]
        overhead[name] = {**_median_of(runs), "per_repeat_median_s": [r["median_s"] for r in runs]}
    out["overhead"] = overhead
    lockstep = [_lockstep(config, args.seconds) for _ in range(args.repeats)]
    physics = [_physics_only(config, args.seconds) for _ in range(args.repeats)]
    out["lockstep"] = {
        "realtime_factor": float(np.median(lockstep)),
        "per_repeat": lockstep,
        "physics_only_realtime_factor": float(np.median(physics)),
        "physics_only_per_repeat": physics,
    }
    return out
