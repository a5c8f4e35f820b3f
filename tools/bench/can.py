"""CAN backend: command-status round trip and highest loop rate for 20 joints, beside MuJoCo.

Cases, in one run on the bundled CAN robot (or --config), holding the home posture:

- `mujoco`: the direct MuJoCo backend in lockstep, read() + write() of a torque PD per tick.
- `can_lockstep`: CanRobot and the virtual Torobo in this process on python-can's virtual bus,
  lockstep, the same PD: every tick is a command round trip (3 command frames out, 20
  statuses back) with one physics step inside. The highest loop rate is 1 / median tick.
- `can_realtime`: the device paced to the wall clock in its own thread, one position command
  per period: the round trip of a command and its status without physics in the path (the
  device answers at once).
- `can_loopback` (unless --no-loopback): the device in another process (`torobo device`),
  over udp_loopback (127.0.0.1 only), realtime: the round trip between processes.

`host_cpu_per_tick` is the CPU time of the host's thread alone per tick (encode, decode,
checks): what a host on a real bus would spend, where the device is hardware.
"""

from __future__ import annotations

import argparse
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from torobo.config import RobotConfig, load_robot_config
from torobo.configs import ROBOTS_DIR
from torobo.controllers.runtime.statistics import summarize_durations
from torobo.hal import Command
from torobo.hal.backends import make_virtual_torobo, require_backend, simulation_config
from torobo.hal.can import CanRobot
from torobo.hal.config import CanBackend
from torobo.hal.mujoco import MujocoRobot
from torobo.tools.bench.errors import BenchmarkError

CAN_ROBOT = ROBOTS_DIR / "torobo_can.yaml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default=str(CAN_ROBOT), help="robot YAML (CAN backend)")
    parser.add_argument("--ticks", type=int, default=2000, help="control ticks per case")
    parser.add_argument(
        "--no-loopback", action="store_true", help="skip the two-process case (udp_loopback)"
    )


def _variant(config: RobotConfig, folder: Path, name: str, **can) -> RobotConfig:
    """`config` with `backend.can` fields replaced, written beside its model."""
    assert config.path is not None  # set by the loader
    raw = yaml.safe_load(Path(config.path).read_text())
    raw["model"] = str(config.model_path)
    raw["backend"]["can"].update(can)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_robot_config(path)


def _pd(config: RobotConfig):
    home = config.joint_array("home")
    kp = np.array([j.pid.kp for j in config.joints.values()])
    kd = np.array([j.pid.kd for j in config.joints.values()])
    return lambda s: Command.torque(kp * (home - s.position) - kd * s.velocity)


def _lockstep(robot, config: RobotConfig, ticks: int) -> dict:
    """Tick times as fast as the backend goes; for CAN also round trip and host CPU."""
    law = _pd(config)
    robot.connect()
    robot.activate()
    for _ in range(200):  # warm-up
        robot.write(law(robot.read()))
    tick, trip, cpu = np.empty(ticks), np.empty(ticks), np.empty(ticks)
    s = robot.read()
    for k in range(ticks):
        t0, c0 = time.perf_counter(), time.thread_time()
        robot.write(law(s))
        s = robot.read()  # the statuses answering this write
        t1 = time.perf_counter()
        trip[k], cpu[k], tick[k] = t1 - t0, time.thread_time() - c0, t1 - t0
    fault = robot.fault
    robot.close()
    if fault is not None:
        raise BenchmarkError(f"the benchmark faulted: {fault}")
    out = {"per_tick": summarize_durations(tick), "max_rate_hz": 1.0 / float(np.median(tick))}
    if isinstance(robot, CanRobot):
        out["round_trip"] = summarize_durations(trip)
        out["host_cpu_per_tick"] = summarize_durations(cpu)
    return out


def _realtime(robot: CanRobot, config: RobotConfig, ticks: int) -> dict:
    """Round trips of a command and its status, one per control period of wall time. The
    command is a position hold (the device's servo): a host-side torque PD with the bundled
    gains is not stable with the extra loop delay of a real-time device (docs/can.md)."""
    hold = Command.position(config.joint_array("home"))
    robot.connect()
    robot.activate()
    period = 1.0 / config.control.rate_hz
    trip, cpu = np.empty(ticks), np.empty(ticks)
    robot.read()
    next_tick = time.perf_counter()
    for k in range(ticks):
        next_tick += period
        t0, c0 = time.perf_counter(), time.thread_time()
        robot.write(hold)
        robot.read()
        trip[k], cpu[k] = time.perf_counter() - t0, time.thread_time() - c0
        time.sleep(max(0.0, next_tick - time.perf_counter()))
    stats, fault = robot.stats, robot.fault
    robot.close()
    if fault is not None:
        raise BenchmarkError(f"the benchmark faulted: {fault}")
    return {
        "round_trip": summarize_durations(trip),
        "host_cpu_per_tick": summarize_durations(cpu),
        "lost_statuses": int(stats.lost.sum()),
        "status_timeout_s": config.backend.section_as(CanBackend).status_timeout,
    }


def run(args: argparse.Namespace) -> dict:
    config = load_robot_config(args.config)
    require_backend(config, "can", "the can benchmark")
    can = config.backend.section_as(CanBackend)
    folder = Path(tempfile.mkdtemp(prefix="torobo-bench-can-"))
    tag = f"{random.randrange(1 << 30):x}"
    private = [{**b.model_dump(), "channel": f"{b.channel}_{tag}"} for b in can.buses]
    cases: dict[str, dict] = {}

    direct = simulation_config(config)
    cases["mujoco"] = _lockstep(MujocoRobot(direct), direct, args.ticks)

    lockstep = _variant(
        config, folder, "lockstep", interface="virtual", pacing="lockstep", buses=private
    )
    cases["can_lockstep"] = _lockstep(
        CanRobot(lockstep, device=make_virtual_torobo(lockstep)), lockstep, args.ticks
    )

    realtime = _variant(
        config,
        folder,
        "realtime",
        interface="virtual",
        pacing="realtime",
        buses=private,
        status_timeout=0.05,
        max_missed_status=50,
        watchdog_timeout=0.1,
    )
    cases["can_realtime"] = _realtime(
        CanRobot(realtime, device=make_virtual_torobo(realtime)), realtime, args.ticks
    )

    if not args.no_loopback:
        loopback = _variant(
            config,
            folder,
            "loopback",
            interface="udp_loopback",
            pacing="realtime",
            device="external",
            buses=private,
            status_timeout=0.05,
            max_missed_status=50,
            watchdog_timeout=0.1,
            connect_timeout=30.0,
        )
        device = subprocess.Popen(
            [sys.executable, "-m", "torobo.tools", "device", str(loopback.path)],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert device.stdout is not None  # a pipe
        try:
            device.stdout.readline()  # the device is on the bus
            cases["can_loopback"] = _realtime(CanRobot(loopback), loopback, args.ticks)
        finally:
            device.terminate()
            device.wait(30)

    mujoco_tick = cases["mujoco"]["per_tick"]["median_s"]
    return {
        "config": str(args.config),
        "joints": len(config.joints),
        "buses": len(can.buses),
        "ticks_per_case": args.ticks,
        "cases": cases,
        "can_lockstep_tick_vs_mujoco": cases["can_lockstep"]["per_tick"]["median_s"] / mujoco_tick,
    }
