"""Excess-torque estimator accuracy against simulated ground truth (RMS error, delay).

The robot holds a posture in MuJoCo through the control loop (hold planner, k_r = 1, k_p = 0,
the configured sensor noise) while a known external torque acts: steps, ramps and multi-sines
of 2-20 N m up to 2 Hz, on each planner joint, and forces on the hands, at several postures.
Every estimator then runs on the same recorded readings (with k_p = 0 the estimate does not
act back on the motion, so this equals running it in the loop) and is compared with the
torque that really acted (`tau_ext_true`).

Metrics per case and joint: `delay_s`, the lag in [0, 100] ms that minimizes the RMS error
between the delayed truth and the estimate; `rms_aligned` (N m and % of the amplitude), the
RMS error at that lag (noise and shape error, delay taken out); `rms_raw`, the RMS error with
no lag. Amplitude is the largest |true torque| of the case on that joint. Goal (issue 3):
rms_aligned at most 5% of the amplitude and delay at most 20 ms. The noise at rest (std of the
estimate with no push) is reported per joint.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from torobo.build import build_estimator, build_loop
from torobo.config import RobotConfig, load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.recording.recorder import Signal, load_run
from torobo.controllers.recording.ticks import Tick
from torobo.hal.backends import make_robot
from torobo.tools.bench.errors import BenchmarkError

REST_S = 1.0  # s at rest before the push (filters settle; noise measured here)
PUSH_S = 2.0  # s of push profile
TAIL_S = 0.5  # s after the push
MAX_LAG_S = 0.1
GOAL_RMS = 0.05  # of the amplitude
GOAL_DELAY_S = 0.02

POSTURES: dict[str, dict[str, float]] = {
    "home": {},
    "raised": {
        "left_arm/joint_1": 1.3,
        "right_arm/joint_1": 1.3,
        "left_arm/joint_4": 0.5,
        "right_arm/joint_4": 0.5,
    },
    "low_open": {
        "left_arm/joint_1": -0.3,
        "right_arm/joint_1": -0.3,
        "left_arm/joint_2": -0.9,
        "right_arm/joint_2": -0.9,
        "left_arm/joint_4": 1.9,
        "right_arm/joint_4": 1.9,
    },
}


def profile(kind: str, amplitude: float, t: np.ndarray) -> np.ndarray:
    """A push profile over time since the push started [s] (zero outside [0, PUSH_S))."""
    on = (t >= 0) & (t < PUSH_S)
    if kind == "step":
        x = np.where(t < 1.5, 1.0, 0.0)
    elif kind == "ramp":  # up over 1 s, down over 1 s
        x = np.where(t < 1.0, t, 2.0 - t)
    elif kind == "multisine":  # 0.5 Hz and 2 Hz, peak close to 1
        x = 0.6 * np.sin(2 * np.pi * 0.5 * t) + 0.4 * np.sin(2 * np.pi * 2.0 * t + 1.0)
    else:
        raise BenchmarkError(f"unknown push profile `{kind}`: use step, ramp or multisine")
    return np.where(on, amplitude * x, 0.0)


class ProfilePush:
    """Tick hook: holds `profile` on a joint (torque, N m) or at a hand site (force along
    `direction`, N) for each control period, through the simulation's perturbation API."""

    signals: Sequence[Signal] = ()

    def __init__(self, robot, target: str, values: np.ndarray, direction=None) -> None:
        self.robot, self.target, self.values = robot, target, values
        self.direction = None if direction is None else np.asarray(direction, float)

    def __call__(self, tick: Tick) -> None:
        k = tick.index
        value = float(self.values[k]) if k < len(self.values) else 0.0
        if value == 0.0:
            return None
        period = self.robot.period
        if self.direction is None:
            self.robot.apply_joint_torque(self.target, value, duration=period)
        else:
            self.robot.apply_wrench(value * self.direction, site=self.target, duration=period)
        return None


@dataclass
class Case:
    posture: str
    target: str
    kind: str
    amplitude: float
    direction: tuple[float, float, float] | None = None


def simulate(config: RobotConfig, case: Case, seed: int, folder) -> dict:
    """Run one case through the loop; return the recorded readings and truth."""
    home = {**{n: j.home for n, j in config.joints.items()}, **POSTURES[case.posture]}
    joints = {n: j.model_copy(update={"home": home[n]}) for n, j in config.joints.items()}
    backend = config.backend.model_copy(
        update={"mujoco": config.backend.mujoco.model_copy(update={"seed": seed})}
    )
    cfg = config.model_copy(
        update={
            "joints": joints,
            "backend": backend,
            "controller": config.controller.model_copy(update={"k_r": 1.0, "k_p": 0.0}),
        }
    )
    dt = 1.0 / cfg.control.rate_hz
    n = round((REST_S + PUSH_S + TAIL_S) / dt)
    t = np.arange(n) * dt - REST_S
    values = profile(case.kind, case.amplitude, t)
    robot = make_robot(cfg)
    robot.connect()
    push = ProfilePush(robot, case.target, values, case.direction)
    loop = build_loop(cfg, robot, HoldPlanner(), folder=folder, hooks=[push])
    result = loop.run(n * dt)
    robot.close()
    if result.status != "completed":
        raise BenchmarkError(f"case {case} did not complete: {result.reason}")
    run = load_run(folder)
    return {k: run.signal(k) for k in ("q", "dq", "tau", "tau_ext_true")} | {"config": cfg}


def evaluate(estimate: np.ndarray, truth: np.ndarray, dt: float, start: int) -> dict:
    """Delay, aligned and raw RMS error of one joint's estimate against the truth."""
    max_lag = round(MAX_LAG_S / dt)
    errors = []
    for lag in range(max_lag + 1):
        e = estimate[start + lag :] - truth[start : len(truth) - lag]
        errors.append(float(np.sqrt(np.mean(e**2))))
    lag = int(np.argmin(errors))
    amplitude = float(np.abs(truth[start:]).max())
    return {
        "amplitude": amplitude,
        "delay_s": lag * dt,
        "rms_aligned": errors[lag],
        "rms_aligned_pct": 100 * errors[lag] / amplitude,
        "rms_raw": errors[0],
        "rms_raw_pct": 100 * errors[0] / amplitude,
        "pass": bool(errors[lag] <= GOAL_RMS * amplitude and lag * dt <= GOAL_DELAY_S + 1e-12),
    }


def run_estimator(config: RobotConfig, method: str, data: dict) -> np.ndarray:
    """The raw estimate of `method` on recorded readings, (ticks, joints)."""
    cfg = data["config"].model_copy(
        update={"estimator": config.estimator.model_copy(update={"method": method})}
    )
    estimator = build_estimator(cfg)
    q, dq, tau = data["q"], data["dq"], data["tau"]
    return np.array([estimator.update(q[k], dq[k], tau[k]) for k in range(len(q))])


def cases(quick: bool) -> list[Case]:
    joints = (
        ["right_arm/joint_4"]
        if quick
        else [
            "left_arm/joint_1",
            "left_arm/joint_4",
            "right_arm/joint_1",
            "right_arm/joint_4",
        ]
    )
    postures = ["home"] if quick else list(POSTURES)
    amplitudes = [2.0, 20.0]
    out = [
        Case(p, j, kind, a)
        for p in postures
        for j in joints
        for kind in ("step", "ramp", "multisine")
        for a in amplitudes
    ]
    for p in postures:  # hand forces: down and forward, 5 and 40 N peak
        for a in (5.0, 40.0):
            out.append(Case(p, "right_arm/hand", "multisine", a, (0.0, 0.0, -1.0)))
            out.append(Case(p, "left_arm/hand", "step", a, (1.0, 0.0, 0.0)))
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default=str(DEFAULT_ROBOT), help="robot YAML")
    parser.add_argument("--quick", action="store_true", help="one joint, one posture")
    parser.add_argument("--seeds", type=int, default=1, help="noise seeds per case (median)")
    parser.add_argument(
        "--methods", nargs="+", default=["rnea", "momentum"], help="estimators to compare"
    )


def run(args: argparse.Namespace) -> dict:
    config = load_robot_config(args.config)
    dt = 1.0 / config.control.rate_hz
    start = round(REST_S / dt) - round(0.5 / dt)  # evaluate from 0.5 s before the push
    results: dict[str, list] = {m: [] for m in args.methods}
    noise: dict[str, list] = {m: [] for m in args.methods}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i, case in enumerate(cases(args.quick)):
            per_seed: dict[str, list] = {m: [] for m in args.methods}
            for seed in range(args.seeds):
                data = simulate(config, case, seed, f"{tmp}/{i}-{seed}")
                truth = data["tau_ext_true"]
                pushed = np.flatnonzero(np.abs(truth).max(axis=0) >= 0.25 * np.abs(truth).max())
                for m in args.methods:
                    est = run_estimator(config, m, data)
                    rest = slice(round(0.3 / dt), round(REST_S / dt))
                    noise[m].append(est[rest].std(axis=0))
                    per_seed[m].append(
                        {
                            config.joint_names[j]: evaluate(est[:, j], truth[:, j], dt, start)
                            for j in pushed
                        }
                    )
            for m in args.methods:
                for joint in per_seed[m][0]:
                    runs = [s[joint] for s in per_seed[m]]
                    merged = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
                    merged["pass"] = all(r["pass"] for r in runs)
                    results[m].append({**case.__dict__, "joint": joint, **merged})
    out: dict = {"goal": {"rms_aligned_pct_max": 100 * GOAL_RMS, "delay_s_max": GOAL_DELAY_S}}
    out["settings"] = config.estimator.model_dump()
    out["sensors"] = config.sensors.model_dump()
    out["wall_s"] = time.perf_counter() - t0
    for m in args.methods:
        rows = results[m]
        out[m] = {
            "passed": sum(r["pass"] for r in rows),
            "cases": len(rows),
            "worst_rms_aligned_pct": max(r["rms_aligned_pct"] for r in rows),
            "median_rms_aligned_pct": float(np.median([r["rms_aligned_pct"] for r in rows])),
            "worst_delay_s": max(r["delay_s"] for r in rows),
            "median_delay_s": float(np.median([r["delay_s"] for r in rows])),
            "median_rms_raw_pct": float(np.median([r["rms_raw_pct"] for r in rows])),
            "noise_at_rest_std": dict(
                zip(config.joint_names, np.median(noise[m], axis=0).round(4).tolist(), strict=True)
            ),
            "failures": [r for r in rows if not r["pass"]],
            "cases_detail": rows,
        }
    return out
