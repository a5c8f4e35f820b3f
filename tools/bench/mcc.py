"""Master controllers: the command-status round trip over UDP, TCP and serial (a
pseudo-terminal pair), on loopback, host and virtual controllers in one process.

Cases, per transport, measured side by side (the transports alternate round by round):

- `round_trip`: the virtual controllers paced to the wall clock; the host's `write()` of a
  position hold and `read()`: a command packet to each of the three controllers (139, 139
  and 121 bytes) and their statuses back (577, 577 and 498 bytes), no physics in the path
  (the controllers answer at once).
- `lockstep_tick`: lockstep, `write()` of a torque PD as current references and `read()`:
  the same round trip with one physics step inside; the highest loop rate is 1 / median.

`host_cpu` is the CPU time of the host's thread per round trip (encode, CRC, decode): what a
host spends where the controllers are hardware.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from torobo.build import build_virtual_master_controllers
from torobo.config import RobotConfig, load_robot_config
from torobo.configs import ROBOTS_DIR
from torobo.controllers.runtime.statistics import summarize_durations
from torobo.hal import Command
from torobo.hal.backends import require_backend
from torobo.hal.master_controller import MasterControllerRobot
from torobo.tools.bench.errors import BenchmarkError

MCC_ROBOT = ROBOTS_DIR / "torobo_mcc.yaml"
TRANSPORTS = ("udp", "tcp", "serial")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default=str(MCC_ROBOT), help="robot YAML (master_controller)")
    parser.add_argument("--ticks", type=int, default=1000, help="round trips per case and round")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of every case")


def _variant(config: RobotConfig, folder: Path, transport: str, pacing: str) -> RobotConfig:
    """`config` on loopback with its virtual controllers in this process: free ports (0), or
    pseudo-terminals in `folder`."""
    assert config.path is not None  # set by the loader
    raw = yaml.safe_load(Path(config.path).read_text())
    raw["model"] = str(config.model_path)
    section = raw["backend"]["master_controller"]
    # in one process the controllers' physics thread and the host share the interpreter:
    # allow a status 50 ms (the lost ones are counted and reported)
    section.update(transport=transport, pacing=pacing, device="virtual", status_timeout=0.05)
    raw["controller"]["command"] = "torque" if pacing == "lockstep" else "position"
    for c in section["controllers"]:
        c.update(address="127.0.0.1", port=0, device=str(folder / f"pty-{c['name']}"))
    path = folder / f"{transport}-{pacing}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_robot_config(path)


def _measure(config: RobotConfig, ticks: int, lockstep: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """Per round trip: wall time and host CPU time [s]; and the statuses lost."""
    robot = MasterControllerRobot(config, device=build_virtual_master_controllers(config))
    home = config.joint_array("home")
    kp = np.array([j.pid.kp for j in config.joints.values()])
    kd = np.array([j.pid.kd for j in config.joints.values()])
    trip, cpu = np.empty(ticks), np.empty(ticks)
    try:
        robot.connect()
        robot.activate()
        s = robot.read()
        for k in range(ticks + 100):  # the first 100: warm-up
            t0, c0 = time.perf_counter(), time.thread_time()
            if lockstep:
                robot.write(Command.torque(kp * (home - s.position) - kd * s.velocity))
            else:
                robot.write(Command.position(home))
            s = robot.read()
            if k >= 100:
                trip[k - 100], cpu[k - 100] = time.perf_counter() - t0, time.thread_time() - c0
        fault, lost = robot.fault, int(robot.stats.lost.sum())
    finally:
        robot.close()
    if fault is not None:
        raise BenchmarkError(f"the benchmark faulted: {fault}")
    return trip, cpu, lost


def run(args: argparse.Namespace) -> dict:
    config = load_robot_config(args.config)
    require_backend(config, "master_controller", "the mcc benchmark")
    folder = Path(tempfile.mkdtemp(prefix="torobo-bench-mcc-"))
    cases = {
        (t, case): _variant(
            config, folder, t, "lockstep" if case == "lockstep_tick" else "realtime"
        )
        for t in TRANSPORTS
        for case in ("round_trip", "lockstep_tick")
    }
    medians: dict = {key: [] for key in cases}
    lost: dict = dict.fromkeys(cases, 0)
    samples: dict = {key: ([], []) for key in cases}
    for _ in range(args.rounds):
        for (t, case), variant in cases.items():
            trip, cpu, n_lost = _measure(variant, args.ticks, case == "lockstep_tick")
            lost[t, case] += n_lost
            medians[t, case].append(float(np.median(trip)))
            samples[t, case][0].append(trip)
            samples[t, case][1].append(cpu)
    result: dict = {"ticks": args.ticks, "rounds": args.rounds, "transports": {}}
    for (t, case), per_round in medians.items():
        trip, cpu = (np.concatenate(x) for x in samples[t, case])
        entry = {
            "median_of_round_medians_s": float(np.median(per_round)),
            "round_medians_s": per_round,
            "all": summarize_durations(trip),
            "host_cpu": summarize_durations(cpu),
            "lost_statuses": lost[t, case],
        }
        if case == "lockstep_tick":
            entry["max_rate_hz"] = 1.0 / float(np.median(per_round))
        result["transports"].setdefault(t, {})[case] = entry
    base = result["transports"]["udp"]["round_trip"]["median_of_round_medians_s"]
    result["round_trip_vs_udp"] = {
        t: result["transports"][t]["round_trip"]["median_of_round_medians_s"] / base
        for t in TRANSPORTS
    }
    return result
