"""Kinaesthetic teaching in simulation: the compliant robot (planner off, k_r = 0: the target
law only yields to the excess torque) is moved through movement patterns by the simulated
experimenter, scripted along the teaching spec's patterns, and records its planner joints at
the planner rate; the recording becomes teaching data for `torobo train`. On the real robot a
person moves the arms (docs/pvrnn.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torobo.build import build_loop
from torobo.config import load_robot_config, load_settings, override
from torobo.configs import INTERACTION
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.recording.recorder import load_run
from torobo.hal.backends import backend_entry
from torobo.hal.mujoco import Experimenter, HandImpedance, MujocoRobot
from torobo.pvrnn.dataset import TeachingData
from torobo.pvrnn.errors import DataError
from torobo.pvrnn.spec import TeachingSpec
from torobo.tools.interaction.induction import ExperimenterSignals

LEAD_IN_S = 1.0  # robot time [s] before the first taught cycle (the grip is taken up)


def teaching_seconds(cycles: int, step_s: float, spec: TeachingSpec) -> float:
    """Robot time [s] of teaching `cycles` cycles: the lead-in, the cycles and the return to
    rest, and a second to let go."""
    return LEAD_IN_S + (cycles * spec.cycle_length + 1) * step_s + 1.0


@dataclass(frozen=True)
class Taught:
    """What a teaching session gave.

    Args:
        data: the teaching data, one sequence of the taught cycles.
        rms: how closely the compliant robot followed the scripted hands, RMS over the
            planner joints [rad].
        recording: the run folder of the session.
    """

    data: TeachingData
    rms: float
    recording: Path


def teach(
    spec: TeachingSpec,
    patterns: str,
    hands: HandImpedance,
    recording: Path,
    *,
    robot: str | Path,
    seed: int = 0,
    overrides: dict | None = None,
    progress=None,
) -> Taught:
    """Teach `patterns` (one pattern name of `spec` per cycle) to the robot of the YAML
    `robot` (MuJoCo) with the interaction's settings, k_r = 0 and `overrides` on top, its
    sensor noise seeded with `seed`, the experimenter's `hands` scripted; record into
    `recording`; `progress(stats)` is the loop's progress callback.

    Raises:
        DataError: unknown patterns, a robot that is not simulated, or a spec taught at another
            planner period or for other joints; teaching that did not complete.
    """
    unknown = sorted(set(patterns) - set(spec.pattern_names))
    if not patterns or unknown:
        raise DataError(
            f"--patterns {patterns!r}: use the spec's patterns "
            f"{', '.join(spec.pattern_names)}, one letter per cycle"
        )
    settings = {**load_settings(INTERACTION), "controller.k_r": 0.0, "backend.mujoco.seed": seed}
    config = override(load_robot_config(robot), {**settings, **(overrides or {})})
    if not backend_entry(config).simulates_person:
        raise DataError(
            f"{robot}: teaching by the simulated experimenter needs the MuJoCo backend; "
            "on the real robot, run it compliant (`torobo run CONFIG --planner hold --set "
            "controller.k_r=0 --set controller.k_p=...`) while a person moves the arms, and "
            "turn the recorded planner joints into teaching data (docs/pvrnn.md, CSV format)"
        )
    L, step_s = spec.cycle_length, 1.0 / config.control.planner_rate_hz
    if abs(spec.step_s - step_s) > 1e-9:
        raise DataError(
            f"the spec's patterns take {spec.step_s:g} s per step, the robot's planner runs "
            f"every {step_s:g} s (control.planner_rate_hz)"
        )
    if tuple(config.planner_joints) != spec.joint_names:
        raise DataError(
            f"the spec's joints {list(spec.joint_names)} are not the robot's planner "
            f"joints {config.planner_joints}"
        )
    script = np.vstack([*(spec.patterns[p] for p in patterns), spec.rest[None]])
    sim = MujocoRobot(config)
    sim.connect()
    try:
        experimenter = Experimenter(sim, hands)
        positions, orientations = experimenter.kinematics.frames(script)
        experimenter.guide(
            positions,
            start_time=LEAD_IN_S,
            step_period=step_s,
            release_at_end=True,
            orientations=orientations,
        )
        loop = build_loop(
            config,
            sim,
            HoldPlanner(),
            folder=recording,
            mode="lockstep",
            hooks=[ExperimenterSignals(experimenter)],
            metadata={"planner": "none (kinaesthetic teaching)", "taught": patterns},
        )
        result = loop.run(teaching_seconds(len(patterns), step_s, spec), progress=progress)
    finally:
        sim.close()
    if result.status != "completed":
        raise DataError(f"teaching stopped early ({result.status}: {result.reason})")
    assert result.folder is not None  # the loop recorded into `recording`
    theta = load_run(result.folder).signal("theta", "planner")
    first = round(LEAD_IN_S / step_s)
    taught = theta[first : first + len(patterns) * L]
    rms = float(np.sqrt(np.mean((taught - script[:-1]) ** 2)))
    names = list(spec.pattern_names)
    state_of = {pattern: state for state, pattern in spec.pfsm.states.items()}
    labels = np.array([[names.index(p) for p in patterns]])
    states = np.array([[spec.pfsm.state_names.index(state_of[p]) for p in patterns]])
    data = TeachingData(
        taught[None],
        np.array([len(taught)]),
        spec.joint_names,
        spec.joint_ranges,
        spec,
        labels,
        states,
    )
    return Taught(data, rms, result.folder)
