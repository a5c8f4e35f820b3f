"""From a robot config to the objects of the loop: the wiring, in one place. It reads the
robot YAML's sections (`torobo.config`) and builds each layer's objects from them; the
layers themselves know no YAML."""

from __future__ import annotations

import dataclasses
import datetime
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from torobo.config import RobotConfig, override
from torobo.controllers.errors import ControllerError
from torobo.controllers.law import FastLaw, LawParams
from torobo.controllers.law.feedforward import ModelFeedforward
from torobo.controllers.planners.planner import Planner
from torobo.controllers.recording.ground_truth import ExternalTorqueTruth
from torobo.controllers.recording.levels import FULL, Recording
from torobo.controllers.recording.recorder import Recorder
from torobo.controllers.recording.ticks import TickHook
from torobo.controllers.runtime.clock import Clock, DeviceClock, Lockstep, WallClock
from torobo.controllers.runtime.loop import ControlLoop
from torobo.controllers.runtime.watchdog import WatchdogLimits
from torobo.estimators import ExcessTorqueEstimator, RigidBodyDynamics, make_estimator
from torobo.hal.backends import backend_entry, make_device, make_virtual_master_controllers
from torobo.hal.config import MasterControllerBackend
from torobo.hal.master_controller import (
    UNVERIFIED,
    MasterControllerRobot,
    VirtualMasterControllers,
)
from torobo.hal.robot import Robot
from torobo.hal.simulated_device import SimulatedDevice

MODES = ("lockstep", "realtime")


def build_dynamics(config: RobotConfig) -> RigidBodyDynamics:
    """The robot's rigid-body model from its MJCF, checked against the config's joint order."""
    return RigidBodyDynamics(config.model_path, config.joint_names)


def build_estimator(
    config: RobotConfig, dynamics: RigidBodyDynamics | None = None, *, fast: bool = True
) -> ExcessTorqueEstimator:
    """The excess-torque estimator of `config.estimator` over all joints (`fast`: its fast
    path, the same numbers)."""
    dt = 1.0 / config.control.rate_hz
    return make_estimator(config.estimator, dynamics or build_dynamics(config), dt, fast=fast)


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
        lower=np.array([j.position_limits[0] for j in joints]),
        upper=np.array([j.position_limits[1] for j in joints]),
        margin=safety.position_margin,
        max_speed=np.array([min(safety.max_target_speed, j.velocity_limit) for j in joints]),
        max_tracking_error=safety.max_tracking_error,
        kp=np.array([j.pid.kp for j in joints]),
        ki=np.array([j.pid.ki for j in joints]),
        kd=np.array([j.pid.kd for j in joints]),
        i_limit=np.array([j.pid.i_limit for j in joints]),
        torque_limit=config.joint_array("torque_limit"),
        derivative_cutoff_hz=ctl.derivative_cutoff_hz,
        assist=config.per_joint(ctl.assist, config.planner_joints),
        assist_limit=config.per_joint(ctl.assist_limit, config.planner_joints),
        damping=damping,
        resonance_gain=config.per_joint(ctl.resonance_damping, config.planner_joints),
        resonance_hz=ctl.resonance_hz,
        resonance_q=ctl.resonance_q,
    )


def build_watchdog(config: RobotConfig) -> WatchdogLimits:
    """The bounds of the loop's watchdogs from `config.safety` and the joints' velocity
    limits (the torque limits are the law's)."""
    safety = config.safety
    return WatchdogLimits(
        velocity_limit=config.joint_array("velocity_limit"),
        overspeed_factor=safety.overspeed_factor,
        max_overspeed_ticks=safety.max_overspeed_ticks,
        max_torque_reversals=safety.max_torque_reversals,
        chatter_window_s=safety.chatter_window_s,
        max_overrun_share=safety.max_overrun_share,
        overrun_window_s=safety.overrun_window_s,
    )


def build_host_law(config: RobotConfig) -> LawParams:
    """The law the host's loop runs: `build_law`, or, when the master controllers run the
    compliance (device side), a pass-through that sends the planner's targets (k_r 1, k_p 0,
    no speed or tracking bound) as their references: the controllers run the whole law."""
    params = build_law(config)
    if not config.backend.device_compliance:
        return params
    n = len(config.planner_joints)
    unbounded = np.full(len(config.joints), np.inf)
    return dataclasses.replace(
        params, k_r=np.ones(n), k_p=np.zeros(n), max_speed=unbounded, max_tracking_error=np.inf
    )


class DeviceLaw:
    """The stack's compliance as a master controller's external force following runs it: the
    estimator on the controller's own readings, then the law of `build_law` (Eq.
    ExcessTorque's threshold and time filter, Eq. target joint angle on the host's position
    references as the planner's targets, the limiter, the PID with gravity feed-forward), at
    the controller's rate. Its settings come over the wire (`settings`, set by the host at
    activation).

    Args:
        config: the robot config; the law runs at `backend.master_controller.device_rate_hz`.
    """

    def __init__(self, config: RobotConfig) -> None:
        rate = config.backend.section_as(MasterControllerBackend).device_rate_hz
        device = override(config, {"control.rate_hz": rate})
        self._dynamics = build_dynamics(device)
        self._estimator = build_estimator(device, self._dynamics)
        self._params = build_law(device)
        self._feedforward = config.controller.gravity_feedforward
        self._law: FastLaw | None = None

    def defaults(self) -> dict[int, np.ndarray]:
        return force_following_settings(self._params)

    def reset(self, q: np.ndarray, settings: Mapping[int, np.ndarray]) -> None:
        number, p = UNVERIFIED.parameters, self._params
        i = p.planner_indices
        params = dataclasses.replace(
            p,
            threshold=settings[number["effort_threshold"]],
            k_r=settings[number["k_r"]][i],
            k_p=settings[number["k_p"]][i],
            alpha=float(settings[number["alpha"]][0]),
            e_max=float(settings[number["e_max"]][0]),
            kp=settings[1],
            ki=settings[2],
            kd=settings[3],
            i_limit=settings[4],
        )
        self._law = FastLaw(params)
        self._law.reset(q)
        self._estimator.reset()

    def step(self, q, dq, effort, reference):
        raw = self._estimator.update(q, dq, effort)
        gravity = self._dynamics.gravity(q) if self._feedforward else None
        out = self._law.step(raw, q, dq, reference[self._params.planner_indices], gravity)
        return out.torque, out.target, raw


def force_following_settings(params: LawParams) -> dict[int, np.ndarray]:
    """The force-following settings of a law by parameter number, per joint (config order;
    k_r and k_p 0 on the joints the planner does not drive): what the host sends."""
    number, n = UNVERIFIED.parameters, params.n_joints
    k_r, k_p = np.zeros(n), np.zeros(n)
    k_r[params.planner_indices], k_p[params.planner_indices] = params.k_r, params.k_p
    return {
        number["effort_threshold"]: np.array(params.threshold),
        number["k_r"]: k_r,
        number["k_p"]: k_p,
        number["alpha"]: np.full(n, params.alpha),
        number["e_max"]: np.full(n, params.e_max),
    }


def build_virtual_device(config: RobotConfig, **options) -> SimulatedDevice:
    """The virtual device of `config`'s backend, with the stack's law (`DeviceLaw`) where the
    device runs one (the master controllers' external force following); `options` go to the
    device."""
    virtual = backend_entry(config).device
    if virtual is not None and virtual.runs_law:
        options = {"follower": lambda: DeviceLaw(config), **options}
    return make_device(config, **options)


def build_virtual_master_controllers(config: RobotConfig, **options) -> VirtualMasterControllers:
    """The virtual master controllers of `config`, MuJoCo behind them and the stack's law
    (`DeviceLaw`) as their external force following; `options` go to the device."""
    return make_virtual_master_controllers(config, lambda: DeviceLaw(config), **options)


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
    recording: Recording = FULL,
    fast: bool = True,
) -> ControlLoop:
    """A control loop for `robot` (connected) as `config` describes it.

    Args:
        config: the robot config the robot was made from.
        robot: the robot (`torobo.hal.backends.make_robot(config)`, connected).
        planner: the planner of `config.planner_joints`.
        folder: run folder to record into (None: no recording).
        mode: `lockstep` or `realtime` (default: `default_mode(config)`).
        hooks: extra per-tick hooks (a simulated experimenter, extra signals).
        metadata: extra facts to store in run.json (planner name, seed, ...).
        record_ground_truth: also record `tau_ext_true` when the robot reports it.
        recording: how much to record (`full`, or `compact` with what it keeps at the
            control rate).
        fast: the fast paths of the loop's parts (control law, estimator, planner reference,
            tick recording; `ControlLoop`); False: their reference code. The same numbers.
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
                "recording": recording.level,
                "started": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
                **(metadata or {}),
            },
        )
    ctl = config.controller
    if config.backend.device_compliance:  # the controllers' force following gets the law
        # the one backend whose section may choose device-side compliance
        assert isinstance(robot, MasterControllerRobot)
        robot.force_following = force_following_settings(build_law(config))
    law = build_host_law(config)
    feedforward = None
    if ctl.feedforward:
        feedforward = ModelFeedforward(
            dynamics, law.planner_indices, law.k_r, ctl.inertia_feedforward
        )
    return ControlLoop(
        robot,
        planner,
        build_estimator(config, dynamics, fast=fast),
        law,
        planner_every=config.planner_period_ticks,
        watchdog=build_watchdog(config),
        mode=ctl.mode,
        feedforward=feedforward,
        interpolation=ctl.interpolation,
        clock=clock,
        recorder=recorder,
        recording=recording,
        hooks=hooks,
        stop_hold_s=config.safety.stop_hold_s,
        fast=fast,
    )
