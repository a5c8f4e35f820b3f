"""Control tick of the MuJoCo backend: read() + write() per control period, against bare physics.

Cases, each in lockstep on the bundled Torobo (or --config), held still at home by a constant
gravity-compensating torque (or the servo): `physics` is the floor (MuJoCo's
mj_step1 + mj_step2 per physics step, nothing else); `torque` a HAL tick in torque mode;
`position` a HAL tick in position mode (device-side servo); `torque+hook` a torque tick with a
spring-damper wrench hook on one hand, as the simulated experimenter uses. Times are medians
over blocks of ticks; `overhead_vs_physics` is each case's median over the physics floor.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.runtime.statistics import summarize_durations
from torobo.hal import Command
from torobo.hal.mujoco import MujocoRobot, Wrench


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default=str(DEFAULT_ROBOT), help="robot YAML (MuJoCo backend)")
    parser.add_argument("--ticks", type=int, default=1000, help="control ticks per timed block")
    parser.add_argument("--blocks", type=int, default=7, help="timed blocks per case")


def _robot(config) -> MujocoRobot:
    robot = MujocoRobot(config)
    robot.connect()
    robot.activate()
    return robot


def _tick(robot: MujocoRobot, command: Command, hooked: bool = False) -> None:
    """A tick's I/O: read the state, write the command (and, `hooked`, read the torque that
    the wrench hooks applied)."""
    robot.read()
    robot.write(command)
    if hooked:
        _ = robot.external_torque


def _time_blocks(tick, ticks: int, blocks: int) -> np.ndarray:
    """Seconds per tick of each block (one warm-up block first)."""
    out = []
    for b in range(blocks + 1):
        t0 = time.perf_counter()
        for _ in range(ticks):
            tick()
        if b:
            out.append((time.perf_counter() - t0) / ticks)
    return np.array(out)


def run(args: argparse.Namespace) -> dict:
    config = load_robot_config(args.config)
    config = config.model_copy(
        update={
            "backend": config.backend.model_copy(
                update={
                    "mujoco": config.backend.mujoco.model_copy(
                        update={"pacing": "lockstep", "viewer": False}
                    )
                }
            )
        }
    )
    home = config.joint_array("home")
    cases: dict[str, np.ndarray] = {}

    robot = _robot(config)
    model, data = robot.model, robot.data
    substeps = round(robot.period / model.opt.timestep)
    dofs = [model.joint(n).dofadr[0] for n in robot.joint_names]
    hold_torque = data.qfrc_bias[dofs].copy()  # gravity at home, at rest (connect ran mj_forward)
    for name, tau in zip(robot.joint_names, hold_torque, strict=True):
        data.ctrl[model.actuator(name).id] = tau

    def physics() -> None:
        for _ in range(substeps):
            mujoco.mj_step1(model, data)
            mujoco.mj_step2(model, data)

    cases["physics"] = _time_blocks(physics, args.ticks, args.blocks)
    robot.close()

    robot = _robot(config)
    gravity_hold = Command.torque(hold_torque)
    cases["torque"] = _time_blocks(lambda: _tick(robot, gravity_hold), args.ticks, args.blocks)
    robot.close()

    robot = _robot(config)
    hold = Command.position(home)
    cases["position"] = _time_blocks(lambda: _tick(robot, hold), args.ticks, args.blocks)
    robot.close()

    robot = _robot(config)
    site = robot.model.site(robot.model.nsite - 1).id
    anchor = robot.data.site_xpos[site].copy()
    vel = np.zeros(6)

    def spring(model, data) -> Wrench:
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
        return Wrench(300.0 * (anchor - data.site_xpos[site]) - 10.0 * vel[3:])

    robot.add_wrench_hook(spring, site=robot.model.site(site).name)
    cases["torque+hook"] = _time_blocks(
        lambda: _tick(robot, gravity_hold, hooked=True),
        args.ticks,
        args.blocks,
    )
    robot.close()

    floor = float(np.median(cases["physics"]))
    period = 1.0 / config.control.rate_hz
    return {
        "config": str(args.config),
        "control_period_s": period,
        "physics_steps_per_tick": substeps,
        "ticks_per_block": args.ticks,
        "cases": {
            name: {
                "per_tick": summarize_durations(t),
                "overhead_vs_physics": float(np.median(t)) / floor,
                "realtime_factor": period / float(np.median(t)),
            }
            for name, t in cases.items()
        },
    }
