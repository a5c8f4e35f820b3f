"""Cost of the simulated experimenter per control tick: compiled (`fast`) beside the reference.

Robots side by side in lockstep on the bundled Torobo (or --config), each ticked with read() +
write() of a constant torque: `bare` has no experimenter; `follow_*` one in follow mode (no
force, hand state still tracked every physics step); `guide_*` one guiding both hands as a
session does (the person's effort, a long path with orientations: spring-dampers, path and
turn interpolation, force and torque limits every physics step). Every tick also reads what
the session's hook reads (`values()`, `mean_force`). `*_fast` uses `Experimenter(fast=True)`,
`*_reference` `fast=False`. The blocks of the cases are interleaved, so machine load affects
them alike; times are medians over blocks; `over_bare` is each case's median minus the bare
one's: the experimenter's cost per tick (one physics step per tick on the bundled model).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.runtime.statistics import summarize_durations
from torobo.hal import Command
from torobo.hal.mujoco import Effort, Experimenter, MujocoRobot

CASES = ("bare", "follow_reference", "follow_fast", "guide_reference", "guide_fast")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default=str(DEFAULT_ROBOT), help="robot YAML (MuJoCo backend)")
    parser.add_argument("--ticks", type=int, default=1000, help="control ticks per timed block")
    parser.add_argument("--blocks", type=int, default=9, help="timed blocks per case")


def run(args: argparse.Namespace) -> dict:
    config = load_robot_config(args.config)
    mujoco_options = config.backend.mujoco.model_copy(
        update={"pacing": "lockstep", "viewer": False}
    )
    backend = config.backend.model_copy(update={"mujoco": mujoco_options})
    config = config.model_copy(update={"backend": backend})
    home = config.joint_array("home")
    robots = {name: MujocoRobot(config) for name in CASES}
    for robot in robots.values():
        robot.connect()
        robot.activate()
    experimenters = {
        name: Experimenter(robots[name], effort=Effort(), fast=name.endswith("fast"))
        for name in CASES[1:]
    }
    ticks_total = (args.blocks + 1) * args.ticks
    steps = int(ticks_total * robots["bare"].period / 0.1) + 2
    hold = np.tile(home[config.planner_indices], (steps, 1))  # a path as long as the run
    for name in ("guide_reference", "guide_fast"):
        guide = experimenters[name]
        positions, orientations = guide.kinematics.frames(hold)
        guide.guide(positions + np.array([0.0, 0.0, 0.02]), orientations=orientations)  # 2 cm up
    zero = Command.torque(np.zeros(len(home)))
    blocks: dict[str, list[float]] = {name: [] for name in robots}
    for b in range(args.blocks + 1):  # the first block of each case is a warm-up
        for name, robot in robots.items():
            t0 = time.perf_counter()
            experimenter = experimenters.get(name)
            for _ in range(args.ticks):
                robot.read()
                robot.write(zero)
                if experimenter is not None:  # what the session's hook reads per tick
                    experimenter.values()
                    experimenter.mean_force  # noqa: B018
            if b:
                blocks[name].append((time.perf_counter() - t0) / args.ticks)
    for robot in robots.values():
        robot.close()
    bare = float(np.median(blocks["bare"]))
    return {
        "config": str(args.config),
        "control_period_s": 1.0 / config.control.rate_hz,
        "ticks_per_block": args.ticks,
        "cases": {
            name: {"per_tick": summarize_durations(t), "over_bare_s": float(np.median(t)) - bare}
            for name, t in blocks.items()
        },
    }
