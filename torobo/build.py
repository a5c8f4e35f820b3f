"""From a robot config to the objects of the loop: the wiring, in one place. It reads the
robot YAML's sections (`torobo.config`) and builds each layer's objects from them; the
layers themselves know no YAML."""

from __future__ import annotations

import datetime
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from torobo.config import RobotConfig
from torobo.controllers.errors import ControllerError
from torobo.controllers.law import LawParams
from torobo.controllers.law.feedforward import ModelFeedforward
from torobo.controllers.planners.planner import Planner
from torobo.controllers.recording.ground_truth import ExternalTorqueTruth
from torobo.controllers.recording.recorder import Recorder
from torobo.controllers.recording.ticks import TickHook
from torobo.controllers.runtime.clock import Clock, DeviceClock, Lockstep, WallClock
from torobo.controllers.runtime.loop import ControlLoop
from torobo.estimators import ExcessTorqueEstimator, RigidBodyDynamics
from torobo.hal.robot import Robot

MODES = ("lockstep", "realtime")


def build_dynamics(config: RobotConfig) -> RigidBodyDynamics:
    """The robot's rigid-body model from its MJCF, checked against the config's joint order."""
    return RigidBodyDynamics(config.model_path, config.joint_names)


def build_estimator(
    config: RobotConfig, dynamics: RigidBodyDynamics | None = None
) -> ExcessTorqueEstimator:
    """The excess-torque estimator of `config.estimator` over all joints."""
    return config.estimator.build(dynamics or build_dynamics(config), 1.0 / config.control.rate_hz)


def build_law(config: RobotConfig) -> LawParams:
    """The control law's parameters from `config.estimator` (deadband and time filter),
    `config.controller` (target law, PID filter), `config.safety` and the joints."""
    est, ctl, safety = config.estimator, config.controller, config.safety
    joints = list(config.joints.values())
    k_r = config.per_joint(ctl.k_r, config.planner_joints)
    if ctl.damping is None:  # a planner joint keeps its kd however k_r scales the PID's part
        kd = np.array([config.joints[j].pid.kd for j in config.planner_joints])
        damping = (1.0 - k_r) * kd
    else:
        damping = config.per_joint(ctl.damping, config.planner_joints)
    return LawParams(
        joint_names=config.joint_names,
        dt=1.0 / config.control.rate_hz,
        threshold=config.per_joint(est.threshold, config.joint_names),
        alpha=est.alpha,
        e_max=est.e_max,
        planner_indices=config.planner_indices,
        k_r=k_r,
        k_p=config.per_joint(ctl.k_p, config.planner_joints),
        home=config.joint_array("home"),
        lower=[j.position_limits[0] for j in joints],
        upper=[j.position_limits[1] for j in joints],
        margin=safety.position_margin,
        max_speed=[min(safety.max_target_speed, j.velocity_limit) for j in joints],
        max_tracking_error=safety.max_tracking_error,
        kp=[j.pid.kp for j in joints],
        ki=[j.pid.ki for j in joints],
        kd=[j.pid.kd for j in joints],
        i_limit=[j.pid.i_limit for j in joints],
        torque_limit=config.joint_array("torque_limit"),
        derivative_cutoff_hz=ctl.derivative_cutoff_hz,
        assist=config.per_joint(ctl.assist, config.planner_joints),
        assist_limit=config.per_joint(ctl.assist_limit, config.planner_joints),
        damping=damping,
        resonance_gain=config.per_joint(ctl.resonance_damping, config.planner_joints),
        resonance_hz=ctl.resonance_hz,
        resonance_q=ctl.resonance_q,
    )


def default_mode(config: RobotConfig) -> str:
    """Lockstep for a simulation that steps once per write (MuJoCo, or the virtual CAN device,
    with lockstep pacing), real time otherwise."""
    return "lockstep" if config.backend.lockstep else "realtime"


def build_clock(config: RobotConfig, mode: str) -> Clock:
    """The loop's clock for `mode`: lockstep; or real time paced by the simulation itself
    (MuJoCo with realtime pacing) or by the loop (any other robot)."""
    if mode not in MODES:
        raise ControllerError(f"unknown loop mode `{mode}`; use one of {', '.join(MODES)}")
    period = 1.0 / config.control.rate_hz
    if mode == "lockstep":
        if not config.backend.lockstep:
            raise ControllerError(
                "lockstep mode needs a simulation that advances once per command: "
                "backend.mujoco.pacing: lockstep, or the virtual CAN device with "
                "backend.can.pacing: lockstep; a real robot (or a simulation paced to the wall "
                "clock) runs in realtime mode"
            )
        return Lockstep()
    return DeviceClock(period) if config.backend.paces_itself else WallClock(period)


def build_loop(
    config: RobotConfig,
    robot: Robot,
    planner: Planner,
    *,
    folder: str | Path | None = None,
    mode: str | None = None,
    hooks: Sequence[TickHook] = (),
    metadata: dict | None = None,
    record_ground_truth: bool = True,
) -> ControlLoop:
    """A control loop for `robot` (connected) as `config` describes it.

    Args:
        config: the robot config the robot was made from.
        robot: the robot (`torobo.hal.factory.make_robot(config)`, connected).
        planner: the planner of `config.planner_joints`.
        folder: run folder to record into (None: no recording).
        mode: `lockstep` or `realtime` (default: `default_mode(config)`).
        hooks: extra per-tick hooks (a simulated experimenter, extra signals).
        metadata: extra facts to store in run.json (planner name, seed, ...).
        record_ground_truth: also record `tau_ext_true` when the robot reports it.
    """
    mode = mode or default_mode(config)
    clock = build_clock(config, mode)
    dynamics = build_dynamics(config)
    hooks = list(hooks)
    if record_ground_truth and ExternalTorqueTruth.available(robot):
        hooks.insert(0, ExternalTorqueTruth(robot))
    recorder = None
    if folder is not None:
        recorder = Recorder(
            folder,
            {
                "robot": config.name,
                "config_path": str(config.path) if config.path else None,
                "config": config.model_dump(mode="json"),
                "seed": config.backend.seed,
                "mode": mode,
                "control_period_s": 1.0 / config.control.rate_hz,
                "planner_every_ticks": config.planner_period_ticks,
                "joint_names": list(config.joint_names),
                "planner_joints": list(config.planner_joints),
                "started": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
                **(metadata or {}),
            },
        )
    ctl = config.controller
    law = build_law(config)
    feedforward = None
    if ctl.feedforward:
        feedforward = ModelFeedforward(
            dynamics, law.planner_indices, law.k_r, ctl.inertia_feedforward
        )
    return ControlLoop(
        robot,
        planner,
        build_estimator(config, dynamics),
        law,
        planner_every=config.planner_period_ticks,
        mode=ctl.mode,
        feedforward=feedforward,
        interpolation=ctl.interpolation,
        clock=clock,
        recorder=recorder,
        hooks=hooks,
        stop_hold_s=config.safety.stop_hold_s,
    )
