"""Back-drivability of the interaction control: the force it takes to drag the arm, and its
stability against partners from soft to stiff.

Drag: in compliant mode (k_r = 0, the interaction settings of configs/robots/interaction.yaml)
a stiff position source (3000 N/m, 60 N s/m, no force limit to speak of) drags both hands
along every pattern's hand path at the pattern's speed (two cycles, 20 planner steps each).
The source holds the hands' orientation too, as a gripping hand does (`HandImpedance`'s
rotational grip, ten times stiffer and more damped, as its translational grip is). Reported
per pattern: the mean and peak hand force [N] and torque [N m], the hands' RMS distance from
the source [m], the limiter's speed and tracking clamps, and the oscillation.

Sweep: partners of stiffness 100-3000 N/m and damping 5-60 N s/m (with a person's grip on the
hands' orientation, `HandImpedance`'s default), (1) dragging the compliant
arm along pattern A, and (2) with k_r = 1 on the running PV-RNN (the bundled default model,
w^i = 0.01, the experiments' error regression), inducing a trained transition as the
experiments do (phase-aligned, two guided cycles). Per setting the same numbers.
`oscillating`: more than `OSCILLATION_SHARE` of the hands' velocity power lies
above `OSCILLATION_HZ` over the guided time; the patterns' own motion puts 0-4 % there
(measured), a sustained oscillation 20-98 %.

Goals (the guidance issue): mean hand force <= 5 N and peak <= 12 N in every drag; no speed
clamps and no oscillation anywhere in the sweep; every run completed (none stopped by the
loop's watchdogs).
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from torobo.build import build_loop
from torobo.config import RobotConfig, load_robot_config, load_settings, override
from torobo.configs import DEFAULT_MODEL, DEFAULT_ROBOT, INTERACTION
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.planners.planner import Planner
from torobo.controllers.recording.recorder import load_run
from torobo.hal.mujoco import Experimenter, HandImpedance, MujocoRobot
from torobo.pvrnn.planner import PvrnnPlanner
from torobo.pvrnn.regression import RegressionSettings
from torobo.pvrnn.spec import TeachingSpec, paper_spec
from torobo.tools.bench.errors import BenchmarkError
from torobo.tools.interaction.induction import ExperimenterSignals, Inducer
from torobo.tools.interaction.schedule import Schedule
from torobo.tools.interaction.session import SessionSettings, load_session_model

GOAL_MEAN_N = 5.0
GOAL_PEAK_N = 12.0
SOURCE = (3000.0, 60.0)  # N/m, N s/m: the stiff position source of the drag
SOURCE_FORCE_LIMIT = 500.0  # N: high enough never to clip the source
SOURCE_TORQUE_LIMIT = 50.0  # N m
STIFFNESSES = (100.0, 300.0, 1000.0, 3000.0)  # N/m
DAMPINGS = (5.0, 15.0, 30.0, 60.0)  # N s/m
OSCILLATION_HZ = 2.0
OSCILLATION_SHARE = 0.1
GRIP_S = 0.2  # the grip's ramp (the experimenter's default blend), left out of the measures
GUIDE_START_S = 0.5  # drag: when the source starts
INDUCE_AT = 40  # k_r = 1: the planner step of the induction (the PV-RNN plays two cycles first)
INDUCED_CYCLES = 2
CYCLES = 2


@dataclass(frozen=True)
class Partner:
    """A hand impedance of the sweep [N/m, N s/m], with the grip on the hand's orientation of
    a person's hand (`HandImpedance`'s defaults) or, for the stiff source, as many times
    stiffer as its translational grip; and limits no drag reaches."""

    stiffness: float
    damping: float
    rotational_scale: float = 1.0

    def impedance(self) -> HandImpedance:
        base = HandImpedance()
        return HandImpedance(
            self.stiffness,
            self.damping,
            SOURCE_FORCE_LIMIT,
            base.rotational_stiffness * self.rotational_scale,
            base.rotational_damping * self.rotational_scale,
            SOURCE_TORQUE_LIMIT,
        )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default=str(DEFAULT_ROBOT), help="robot YAML (MuJoCo)")
    parser.add_argument("--model", default=str(DEFAULT_MODEL), help="PV-RNN of the k_r = 1 sweep")
    parser.add_argument("--w", type=float, default=0.01, help="w^i of the k_r = 1 sweep")
    parser.add_argument(
        "--quick", action="store_true", help="the drag and the sweep's four corners only"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        type=_setting,
        metavar="KEY=VALUE",
        help="override a setting over the interaction's (repeatable; the value as YAML)",
    )


def interaction_config(robot: str | Path, overrides: dict | None = None) -> RobotConfig:
    """The robot with the interaction's settings (and `overrides`) on top, lockstep."""
    settings = {**load_settings(INTERACTION), **(overrides or {})}
    return override(load_robot_config(robot), {"backend.mujoco.pacing": "lockstep", **settings})


def measure(
    config: RobotConfig,
    planner: Planner,
    trajectory: np.ndarray,
    partner: Partner,
    start_s: float,
    folder: Path,
) -> dict:
    """Guide both hands along the planner-joint `trajectory` (one row per planner period,
    [rad]) from sim time `start_s` with `partner`'s impedance, through the control loop with
    `planner`; the hand forces, tracking, clamps and oscillation of the guided time."""
    robot = MujocoRobot(config)
    robot.connect()
    try:
        experimenter = Experimenter(robot, partner.impedance())
        hands, orientations = experimenter.kinematics.frames(trajectory)
        period = 1.0 / config.control.planner_rate_hz
        experimenter.guide(
            hands,
            start_time=start_s,
            step_period=period,
            release_at_end=True,
            orientations=orientations,
        )
        loop = build_loop(
            config, robot, planner, folder=folder, hooks=[ExperimenterSignals(experimenter)]
        )
        end_s = start_s + (len(trajectory) - 1) * period
        result = loop.run(end_s + 0.5)
    finally:
        robot.close()
    return _measures(load_run(folder), result, start_s + GRIP_S, end_s)


def induce(
    config: RobotConfig, planner: Planner, spec: TeachingSpec, partner: Partner, folder: Path
) -> dict:
    """One trained transition induced on the running `planner` with `partner`'s impedance,
    as in an experiment (`Inducer`: phase-aligned from the robot's next cycle boundary, for
    `INDUCED_CYCLES` cycles, not let go early); the measures of the guided time."""
    every = config.planner_period_ticks
    cycle = spec.cycle_length
    schedule = Schedule(
        first=INDUCE_AT,
        every=INDUCE_AT + 2 * INDUCED_CYCLES * cycle,
        duration=INDUCED_CYCLES * cycle + cycle,
        steps=INDUCE_AT + (INDUCED_CYCLES + 2) * cycle,
    )
    robot = MujocoRobot(config)
    robot.connect()
    try:
        experimenter = Experimenter(robot, partner.impedance())
        inducer = Inducer(
            experimenter,
            spec,
            "trained",
            schedule,
            planner_every=every,
            control_period=1.0 / config.control.rate_hz,
            release_force=0.0,  # guides for the whole attempt: it never lets go early
            release_cycles=1,
        )
        loop = build_loop(config, robot, planner, folder=folder, hooks=[inducer])
        result = loop.run(schedule.steps / config.control.planner_rate_hz)
    finally:
        robot.close()
    attempt = inducer.attempts[0]
    period = 1.0 / config.control.planner_rate_hz
    if attempt.guide_start is None:
        raise BenchmarkError(f"backdrive: no transition could be induced ({attempt.note})")
    assert attempt.release is not None  # the session runs past the attempt's end, its release
    start = attempt.guide_start * period + GRIP_S
    return {
        "transition": attempt.transition,
        **_measures(load_run(folder), result, start, attempt.release * period),
    }


def _measures(run, result, start_s: float, end_s: float) -> dict:
    """The hand forces and torques, the hands' distance from the partner's, the limiter's
    clamps and the oscillation between sim times `start_s` and `end_s` [s]."""
    dt = float(run.meta["control_period_s"])
    guided = slice(round(start_s / dt), round(end_s / dt))
    force = np.linalg.norm(run.signal("experimenter.force").reshape(-1, 2, 3)[guided], axis=2)
    torque = np.linalg.norm(run.signal("experimenter.torque").reshape(-1, 2, 3)[guided], axis=2)
    hand = run.signal("experimenter.hand").reshape(-1, 2, 3)[guided]
    anchor = run.signal("experimenter.anchor").reshape(-1, 2, 3)[guided]
    limiter = result.stats.limiter
    share = high_frequency_share(hand, dt)
    return {
        "status": result.status,
        "mean_hand_force": float(force.mean()),
        "peak_hand_force": float(force.max()),
        "mean_hand_torque": float(torque.mean()),
        "peak_hand_torque": float(torque.max()),
        "tracking_error_rms": float(np.sqrt(np.mean(np.sum((hand - anchor) ** 2, axis=2)))),
        "speed_clamps": int(limiter["speed"]),
        "tracking_clamps": int(limiter["tracking"]),
        "high_frequency_share": share,
        "oscillating": bool(share > OSCILLATION_SHARE),
    }


def high_frequency_share(positions: np.ndarray, dt: float) -> float:
    """The share of the hands' velocity power above `OSCILLATION_HZ` (positions (T, 2, 3)
    [m] sampled every `dt` [s])."""
    velocity = np.gradient(positions, dt, axis=0).reshape(len(positions), -1)
    power = np.abs(np.fft.rfft(velocity - velocity.mean(axis=0), axis=0)) ** 2
    frequency = np.fft.rfftfreq(len(velocity), dt)
    total = power.sum()
    return float(power[frequency > OSCILLATION_HZ].sum() / total) if total > 0 else 0.0


def run(args: argparse.Namespace) -> dict:
    overrides = dict(args.set)
    compliant = interaction_config(args.config, {**overrides, "controller.k_r": 0.0})
    following = interaction_config(args.config, overrides)
    spec = paper_spec()
    source = Partner(*SOURCE, rotational_scale=SOURCE[0] / HandImpedance().stiffness)
    stiffnesses: tuple[float, ...] = STIFFNESSES
    dampings: tuple[float, ...] = DAMPINGS
    if args.quick:
        stiffnesses, dampings = (STIFFNESSES[0], STIFFNESSES[-1]), (DAMPINGS[0], DAMPINGS[-1])
    with tempfile.TemporaryDirectory(prefix="torobo-backdrive-") as tmp:
        folders = (Path(tmp) / f"run{k}" for k in range(10_000))
        drag = [
            {
                "pattern": name,
                **measure(
                    compliant,
                    HoldPlanner(),
                    pattern_cycles(spec, name),
                    source,
                    GUIDE_START_S,
                    next(folders),
                ),
            }
            for name in spec.patterns
        ]
        sweep = []
        for k in stiffnesses:
            for d in dampings:
                partner = Partner(k, d)
                sweep.append(
                    {
                        "k_r": 0.0,
                        "stiffness": k,
                        "damping": d,
                        **measure(
                            compliant,
                            HoldPlanner(),
                            pattern_cycles(spec, "A"),
                            partner,
                            GUIDE_START_S,
                            next(folders),
                        ),
                    }
                )
                planner, model_spec = _pvrnn(args.model, args.w, following)
                sweep.append(
                    {
                        "k_r": 1.0,
                        "stiffness": k,
                        "damping": d,
                        **induce(following, planner, model_spec, partner, next(folders)),
                    }
                )
    goals = {
        "drag_mean_hand_force_max": GOAL_MEAN_N,
        "drag_peak_hand_force_max": GOAL_PEAK_N,
        "sweep_speed_clamps": 0,
        "sweep_oscillating": False,
    }
    met = {
        # a run the loop's watchdogs stopped (an oscillation, a chatter) meets no goal
        "drag": all(
            r["status"] == "completed"
            and r["mean_hand_force"] <= GOAL_MEAN_N
            and r["peak_hand_force"] <= GOAL_PEAK_N
            for r in drag
        ),
        "sweep": all(
            r["status"] == "completed" and r["speed_clamps"] == 0 and not r["oscillating"]
            for r in sweep
        ),
    }
    return {
        "settings": {
            "config": str(args.config),
            "interaction": str(INTERACTION),
            "overrides": overrides,
            "source": {"stiffness": source.stiffness, "damping": source.damping},
            "model": str(args.model),
            "w": args.w,
            "oscillation": {"above_hz": OSCILLATION_HZ, "share": OSCILLATION_SHARE},
        },
        "goals": goals,
        "met": met,
        "drag": drag,
        "sweep": sweep,
    }


def pattern_cycles(spec: TeachingSpec, pattern: str) -> np.ndarray:
    """`CYCLES` cycles of `pattern`, ending at the rest posture."""
    return np.vstack([*[spec.patterns[pattern]] * CYCLES, spec.rest[None]])


def _pvrnn(path: str, w: float, config: RobotConfig) -> tuple[Planner, TeachingSpec]:
    """The PV-RNN planner of the experiments' sessions (their error-regression settings, the
    proposal included) and the teaching spec of its model."""
    settings = SessionSettings(model=path, w=w)
    model, spec = load_session_model(path, config)
    regression = RegressionSettings(
        window=settings.window,
        iterations=settings.iterations,
        lr=settings.lr,
        w=tuple(w for _ in model.cfg.layers),
        proposal=settings.proposal,
    )
    return PvrnnPlanner(model, regression, joint_names=config.planner_joints), spec


def _setting(text: str) -> tuple[str, object]:
    """KEY=VALUE of `--set` (the value read as YAML)."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"{text}: write KEY=VALUE, e.g. controller.assist=4")
    return key.strip(), yaml.safe_load(value)
