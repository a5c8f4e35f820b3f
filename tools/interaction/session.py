"""One interaction session: the trained PV-RNN drives Torobo's planner joints in MuJoCo through
the control loop while the simulated experimenter holds both hands and, on schedule, tries to
induce pattern transitions. Lockstep: the result depends on the seed only."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from torobo.build import build_loop
from torobo.config import RobotConfig, load_robot_config, load_settings, override
from torobo.configs import DEFAULT_ROBOT, INTERACTION
from torobo.controllers.runtime.loop import ControlLoop
from torobo.controllers.runtime.statistics import RunResult
from torobo.hal.backends import backend_entry
from torobo.hal.mujoco import Effort, Experimenter, HandImpedance, MujocoRobot
from torobo.pvrnn.checkpoint import PvrnnModel, load_model
from torobo.pvrnn.planner import PvrnnPlanner
from torobo.pvrnn.regression import RegressionSettings
from torobo.pvrnn.spec import TeachingSpec
from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.induction import Attempt, Inducer
from torobo.tools.interaction.recording import recording
from torobo.tools.interaction.schedule import Schedule

EXPERIMENTERS = ("person", "constant")
"""The simulated experimenters: person-like effort, or today's constant impedance."""


@dataclass
class SessionSettings:
    """Everything that defines a session.

    Args:
        model: PV-RNN checkpoint (file or run directory).
        w: meta-prior w^i of every layer during the interaction.
        condition: `trained` or `untrained` transitions.
        seed: of the error regression's noise and the simulated sensors.
        schedule: when attempts happen (planner steps).
        window, iterations, lr: error regression (past window [steps], Adam updates per
            step, learning rate).
        proposal: the error regression's proposal factor r (`RegressionSettings.proposal`:
            each step is also regressed at r w^i, the window with the lower F^int at w^i is
            kept); None: plain error regression. Default 0.1 (our choice; see
            docs/interaction.md).
        stiffness, damping, force_limit: the experimenter's relaxed hands [N/m, N s/m, N].
        experimenter: `person`, whose grip firms up while the robot lags and loosens when it
            shakes (`torobo.hal.mujoco.Effort`, its defaults), or `constant`, a fixed
            impedance.
        release_force: the experimenter lets go when the mean hand force of a guided cycle is
            below this [N]. Default 4 (our choice): above the 2-3 N it takes to drag the
            compliant arm through a pattern (`torobo bench backdrive`), so below it the robot
            is making the movement itself; at 8 N the experimenter let go of arms that then
            went back to their pattern.
        release_cycles: guided cycles in a row, each below `release_force`, before the
            experimenter lets go. Default 2 (our choice): the paper's experimenter guided
            until the robot carried on by itself, and one light cycle does not show that
            (with 1, 14 of the 27 failures at w^i 0.01 of the replicated Experiment 1 were
            arms let go after one light cycle that then went back; with 2, 1 of 19).
        robot: robot YAML; overrides: dotted settings applied on top (the interaction's
            settings, configs/robots/interaction.yaml, first).
        record: `compact` (default: what the measures and figures need at the control rate,
            every signal at 100 Hz in float32) or `full` (`torobo.tools.interaction.metrics.
            recording`).
        fast: the per-tick work (robot, experimenter, estimator, reference, law, recording)
            on its compiled fast path; False: on the straightforward implementation kept as
            its reference (the same numbers; `torobo bench session` times the two).
    """

    model: str
    w: float = 0.01
    condition: str = "trained"
    seed: int = 0
    schedule: Schedule = field(default_factory=Schedule)
    window: int = RegressionSettings.window  # the error regression's own defaults
    iterations: int = RegressionSettings.iterations
    lr: float = RegressionSettings.lr
    proposal: float | None = 0.1
    stiffness: float = 300.0
    damping: float = 15.0
    force_limit: float = 40.0
    release_force: float = 4.0
    release_cycles: int = 2
    experimenter: str = "person"
    robot: str = str(DEFAULT_ROBOT)
    overrides: dict = field(default_factory=dict)
    record: str = "compact"
    fast: bool = True

    def robot_config(self) -> RobotConfig:
        config = load_robot_config(self.robot)
        interaction = load_settings(INTERACTION)
        return override(config, {**interaction, "backend.mujoco.seed": self.seed, **self.overrides})

    def effort(self) -> Effort | None:
        """The experimenter's `Effort`, or None for a constant impedance.

        Raises:
            InteractionError: an unknown experimenter.
        """
        if self.experimenter not in EXPERIMENTERS:
            raise InteractionError(
                f"experimenter `{self.experimenter}`: use one of {', '.join(EXPERIMENTERS)}"
            )
        return Effort() if self.experimenter == "person" else None

    def as_dict(self) -> dict:
        out = asdict(self)
        out["schedule"] = asdict(self.schedule)
        return out


@dataclass
class SessionResult:
    """How a session went: the loop's result, the attempts, and where it is recorded."""

    settings: SessionSettings
    run: RunResult
    attempts: list[Attempt]
    folder: Path
    spec: TeachingSpec


def run_session(
    settings: SessionSettings,
    folder: str | Path,
    progress=None,
    extra_hooks: Callable[[MujocoRobot, Experimenter], list] | None = None,
    instrument: Callable[[ControlLoop, MujocoRobot, Experimenter], None] | None = None,
) -> SessionResult:
    """Run one session and record it in `folder` (ticks.npy, planner.npy, run.json, and
    session.json with the settings and the attempts). `extra_hooks(robot, experimenter)`
    may add loop hooks that watch the simulation (e.g. a video recorder);
    `instrument(loop, robot, experimenter)` is called before the run (a benchmark's
    timers)."""
    folder = Path(folder)
    config = settings.robot_config()
    model, spec = load_session_model(settings.model, config)
    planner = session_planner(settings, model, config)
    robot = MujocoRobot(config, fast=settings.fast)
    robot.connect()
    try:
        hands = HandImpedance(settings.stiffness, settings.damping, settings.force_limit)
        experimenter = Experimenter(robot, hands, effort=settings.effort(), fast=settings.fast)
        inducer = Inducer(
            experimenter,
            spec,
            settings.condition,
            settings.schedule,
            planner_every=config.planner_period_ticks,
            control_period=1.0 / config.control.rate_hz,
            release_force=settings.release_force,
            release_cycles=settings.release_cycles,
        )
        hooks = [inducer, *(extra_hooks(robot, experimenter) if extra_hooks else [])]
        loop = build_loop(
            config,
            robot,
            planner,
            folder=folder,
            mode="lockstep",
            hooks=hooks,
            recording=recording(settings.record, tuple(config.planner_joints)),
            metadata={"planner": "pvrnn", "session": settings.as_dict()},
            fast=settings.fast,
        )
        if instrument is not None:
            instrument(loop, robot, experimenter)
        duration = settings.schedule.steps / config.control.planner_rate_hz
        result = loop.run(duration, progress=progress)
    finally:
        robot.close()
    (folder / "session.json").write_text(
        json.dumps(
            {
                "settings": settings.as_dict(),
                "status": result.status,
                "reason": result.reason,
                "attempts": [a.as_dict() for a in inducer.attempts],
            },
            indent=2,
        )
    )
    return SessionResult(settings, result, inducer.attempts, folder, spec)


def session_planner(
    settings: SessionSettings, model: PvrnnModel, config: RobotConfig
) -> PvrnnPlanner:
    """The PV-RNN planner of a session: its error regression's settings, w^i on every
    layer."""
    w = tuple(settings.w for _ in model.cfg.layers)
    regression = RegressionSettings(
        window=settings.window,
        iterations=settings.iterations,
        lr=settings.lr,
        seed=settings.seed,
        w=w,
        proposal=settings.proposal,
    )
    return PvrnnPlanner(model, regression, joint_names=config.planner_joints)


def load_session_model(path: str, config: RobotConfig) -> tuple[PvrnnModel, TeachingSpec]:
    """The PV-RNN of a session and its teaching spec, checked against the robot: a simulated
    robot (the experimenter is part of the MuJoCo simulation), the same planner joints, and
    the planner period the patterns were taught at.

    Raises:
        InteractionError: saying which of these does not hold.
    """
    if not backend_entry(config).simulates_person:
        raise InteractionError(
            f"{config.path}: the simulated experimenter needs the MuJoCo backend (backend.type "
            f"is {config.backend.type}); on the real robot a person does the guiding"
        )
    model = load_model(path)
    if model.spec is None:
        raise InteractionError(
            f"{path}: the checkpoint carries no teaching spec; the experimenter needs its "
            "patterns (train on data made by `torobo dataset` or `torobo teach`)"
        )
    spec = TeachingSpec.from_dict(model.spec)
    period = 1.0 / config.control.planner_rate_hz
    if abs(spec.step_s - period) > 1e-9:
        raise InteractionError(
            f"{path}: its patterns were taught at {spec.step_s:g} s per step, the robot's "
            f"planner runs every {period:g} s (control.planner_rate_hz); use a matching model"
        )
    return model, spec


def session_key(model_name: str, w: float, condition: str) -> str:
    """The folder name of a session in an experiment's `sessions/`."""
    return f"{model_name}_w{w:g}_{condition}"
