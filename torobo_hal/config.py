"""The robot YAML: schema, loading and validation against the robot's model.

A robot YAML describes one robot: its MJCF model, backend, rates, every joint's home posture,
limits and PID gains, the planner joints, sensor noise, and the estimator, controller and
safety settings. `load_robot_config(path)` returns a validated `RobotConfig` or raises a
`ConfigError` whose message names the file, the key path and what is wrong. Every field
states its type and unit in its description; `docs/robot-yaml.md` is generated from it.

Joint order everywhere in the stack is the order of the `joints` mapping in the YAML.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from torobo.hal.errors import ConfigError

if TYPE_CHECKING:
    from torobo.hal.can.bandwidth import BusLoad

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]


class _Section(BaseModel):
    """Every section refuses unknown keys and coerces nothing silently."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class PidGains(_Section):
    kp: NonNegativeFloat = Field(description="proportional gain [N m/rad]")
    ki: NonNegativeFloat = Field(0.0, description="integral gain [N m/(rad s)]")
    kd: NonNegativeFloat = Field(
        0.0, description="derivative gain on measured velocity [N m s/rad]"
    )
    i_limit: NonNegativeFloat = Field(
        0.0, description="anti-windup bound of the integral term's torque [N m]"
    )


class JointConfig(_Section):
    home: float = Field(description="home posture [rad]")
    position_limits: Annotated[list[float], Field(min_length=2, max_length=2)] = Field(
        description="allowed position range [rad], inside the model's joint range"
    )
    velocity_limit: PositiveFloat = Field(description="maximum joint speed [rad/s]")
    torque_limit: PositiveFloat = Field(
        description="maximum commanded torque [N m], at most the model actuator's force range"
    )
    pid: PidGains = Field(description="PID gains of this joint")

    @model_validator(mode="after")
    def _check(self) -> JointConfig:
        lo, hi = self.position_limits
        if not lo < hi:
            raise ValueError(
                f"position_limits [{lo}, {hi}]: the lower limit must be below the upper"
            )
        if not lo <= self.home <= hi:
            raise ValueError(f"home {self.home} rad is outside position_limits [{lo}, {hi}]")
        return self


class MujocoBackend(_Section):
    pacing: Literal["lockstep", "realtime"] = Field(
        "lockstep",
        description="`lockstep`: physics as fast as possible; `realtime`: paced to the wall clock",
    )
    viewer: bool = Field(False, description="open the interactive viewer (needs a display)")
    seed: int = Field(0, description="seed of the simulated sensor noise")


class CanBus(_Section):
    channel: str = Field(
        description="python-can channel: `can0` (socketcan), a bus name (virtual) or an IPv4 "
        "multicast group such as `239.74.163.1` (udp_multicast)"
    )
    joints: Annotated[list[str], Field(min_length=1)] = Field(
        description="joints whose controllers sit on this bus; slot order of its command frame"
    )


class CanPlausibility(_Section):
    """Bounds past which a status value is taken for a corrupted frame or a broken sensor."""

    position_margin: NonNegativeFloat = Field(
        0.1, description="a position further than this outside position_limits [rad]"
    )
    velocity_factor: PositiveFloat = Field(
        4.0,
        description="a speed above this many times velocity_limit, or a position jump "
        "implying it [1]",
    )
    torque_factor: PositiveFloat = Field(
        1.2, description="a measured torque above this many times torque_limit [1]"
    )


class CanBackend(_Section):
    """The joint controllers on CAN FD buses (torobo_hal/can, protocol in docs/can.md)."""

    interface: Literal["virtual", "socketcan", "udp_multicast"] = Field(
        "virtual",
        description="python-can interface: `virtual` (in this process), `socketcan` (a CAN "
        "adapter on Linux), `udp_multicast` (between processes on this machine)",
    )
    device: Literal["external", "virtual"] = Field(
        "external",
        description="`external`: the joint controllers are the robot or another process "
        "(`torobo device`); `virtual`: start a simulated Torobo on the buses in this process",
    )
    pacing: Literal["lockstep", "realtime"] = Field(
        "realtime",
        description="`realtime`: the device runs on the wall clock (the real robot); "
        "`lockstep`: a simulated device steps its physics once per command tick",
    )
    bitrate: Annotated[int, Field(gt=0)] = Field(
        1_000_000, description="nominal (arbitration) bitrate [bit/s]"
    )
    data_bitrate: Annotated[int, Field(gt=0)] = Field(
        5_000_000, description="CAN FD data-phase bitrate [bit/s], at least `bitrate`"
    )
    max_bus_load: Annotated[float, Field(gt=0, le=1)] = Field(
        0.8, description="refuse an arrangement that needs more of any bus, worst case [1]"
    )
    udp_port: Annotated[int, Field(ge=1024, le=65000)] = Field(
        43113, description="udp_multicast: bus i uses UDP port udp_port + i [1]"
    )
    buses: Annotated[list[CanBus], Field(min_length=1)] = Field(
        description="the CAN buses, each with the joints on it; every joint on exactly one"
    )
    node_ids: dict[str, Annotated[int, Field(ge=1, le=127)]] = Field(
        default_factory=dict, description="CAN node id of every joint controller (joint name: id)"
    )
    status_timeout: PositiveFloat = Field(
        0.005, description="realtime: a status not in this long after its request is late [s]"
    )
    lockstep_timeout: PositiveFloat = Field(
        1.0, description="lockstep: wall-clock wait for a tick's statuses (simulation) [s]"
    )
    max_missed_status: Annotated[int, Field(ge=0)] = Field(
        2, description="ticks in a row a joint's status may be missing before FAULT [1]"
    )
    connect_timeout: PositiveFloat = Field(
        2.0, description="wait for every node's heartbeat at connect [s]"
    )
    heartbeat_hz: PositiveFloat = Field(10.0, description="heartbeat rate of every node [Hz]")
    watchdog_timeout: PositiveFloat = Field(
        0.02,
        description="device: a node without a fresh command this long holds position, "
        "latched until clear_fault [s of device time]",
    )
    plausibility: CanPlausibility = Field(
        default_factory=CanPlausibility, description="bounds of believable status values"
    )

    @model_validator(mode="after")
    def _check(self) -> CanBackend:
        if self.data_bitrate < self.bitrate:
            raise ValueError(
                f"data_bitrate {self.data_bitrate} bit/s is below bitrate {self.bitrate} bit/s"
            )
        channels = [b.channel for b in self.buses]
        for c in channels:
            if channels.count(c) > 1:
                raise ValueError(f"buses: channel `{c}` is used by two buses")
        if self.pacing == "lockstep" and self.interface == "socketcan":
            raise ValueError(
                "pacing lockstep is for a simulated device (virtual or udp_multicast); "
                "a robot on socketcan runs in realtime"
            )
        return self


class BackendConfig(_Section):
    type: Literal["mujoco", "can"] = Field(description="which backend drives the robot")
    mujoco: MujocoBackend = Field(default_factory=MujocoBackend, description="MuJoCo options")
    can: CanBackend | None = Field(None, description="CAN options (needed when type is `can`)")

    @property
    def lockstep(self) -> bool:
        """True when the robot is a simulation that advances exactly one control period per
        `write()`: MuJoCo with pacing lockstep, or CAN with pacing lockstep (a simulated device
        that steps once per command tick). A control loop may then run in lockstep."""
        if self.type == "mujoco":
            return self.mujoco.pacing == "lockstep"
        return self.can.pacing == "lockstep"

    @model_validator(mode="after")
    def _check(self) -> BackendConfig:
        if self.type == "can" and self.can is None:
            raise ValueError("backend type `can` needs a `can` section")
        return self


class ControlConfig(_Section):
    rate_hz: PositiveFloat = Field(
        description="control loop rate [Hz]; the model's timestep must divide its period"
    )
    planner_rate_hz: PositiveFloat = Field(
        description="planner steps per second [Hz]; must divide the control rate"
    )


class SensorConfig(_Section):
    """Simulated sensor imperfections (MuJoCo backend; the CAN device reports real readings)."""

    torque_noise_std: NonNegativeFloat = Field(
        0.0, description="white noise on measured torque [N m]"
    )
    torque_resolution: NonNegativeFloat = Field(
        0.0, description="quantization step of measured torque [N m]; 0 disables"
    )
    position_noise_std: NonNegativeFloat = Field(0.0, description="white noise on position [rad]")
    position_resolution: NonNegativeFloat = Field(
        0.0, description="quantization step of position (encoder) [rad]; 0 disables"
    )
    velocity_noise_std: NonNegativeFloat = Field(0.0, description="white noise on velocity [rad/s]")


PerJoint = float | dict[str, float]


FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PerJointFinite = FiniteFloat | dict[str, FiniteFloat]


class EstimatorConfig(_Section):
    """Excess-torque estimation (paper Eq. ExcessTorque): an estimator, then the deadband and
    time filter. Defaults are tuned on the bundled robot with its sensor noise
    (`torobo bench estimator`)."""

    method: Literal["rnea", "momentum"] = Field(
        "rnea", description="`rnea`: inverse-dynamics residual; `momentum`: momentum observer"
    )
    acceleration_cutoff_hz: PositiveFloat = Field(
        14.0,
        allow_inf_nan=False,
        description="rnea: cutoff of the two-pole Butterworth low-pass on position, velocity "
        "and torque, whose derivative of velocity is the acceleration; delay "
        "sqrt(2)/(2 pi f) [Hz]",
    )
    observer_gain: PositiveFloat = Field(
        300.0,
        allow_inf_nan=False,
        description="momentum: observer gain K_O, its bandwidth; K_O times the control period "
        "must be below 1 [1/s]",
    )
    observer_cutoff_hz: NonNegativeFloat = Field(
        16.0,
        allow_inf_nan=False,
        description="momentum: cutoff of the two-pole Butterworth low-pass after the "
        "observer; 0 disables it [Hz]",
    )
    threshold: PerJointFinite = Field(
        0.5, description="deadband tau_th, >= 0: one value, or a mapping joint name: value [N m]"
    )
    alpha: Annotated[float, Field(ge=0, lt=1)] = Field(
        0.0,
        description="decay per control tick of the time filter "
        "e~_t = clip(alpha e~_{t-1} + e_t, -e_max, e_max) [1]",
    )
    e_max: PositiveFloat = Field(
        30.0, allow_inf_nan=False, description="saturation of the filtered excess torque [N m]"
    )


class ControllerConfig(_Section):
    """Gain-fusion target law (paper Eq. target joint angle) and the joint controller."""

    k_r: PerJointFinite = Field(
        1.0,
        description="gain on the planner's intended move, >= 0: one value or planner joint: "
        "value [1]",
    )
    k_p: PerJointFinite = Field(
        0.0,
        description="gain on the filtered excess torque (> 0 yields to a push): one value or "
        "planner joint: value [rad/(N m)]",
    )
    command: Literal["torque", "position"] = Field(
        "torque",
        description="`torque`: the stack's PID sends joint torques; `position`: the safe "
        "targets go to the device's own position controller",
    )
    gravity_feedforward: bool = Field(
        True, description="torque command: add the model's gravity torque to the PID"
    )
    derivative_cutoff_hz: PositiveFloat = Field(
        100.0,
        allow_inf_nan=False,
        description="corner frequency of the low-pass on the velocity in the PID's "
        "derivative term [Hz]",
    )


class SafetyConfig(_Section):
    """The limiter between the target law and the joint controller, and the safe stop."""

    position_margin: NonNegativeFloat = Field(
        0.05,
        allow_inf_nan=False,
        description="targets stay this far inside position_limits; less than half of every "
        "joint's range [rad]",
    )
    max_target_speed: PositiveFloat = Field(
        2.0,
        allow_inf_nan=False,
        description="largest speed of a target, also bounded by each joint's velocity_limit "
        "[rad/s]",
    )
    max_tracking_error: PositiveFloat = Field(
        0.3,
        allow_inf_nan=False,
        description="largest distance of a target from the measured position [rad]",
    )
    stop_hold_s: NonNegativeFloat = Field(
        0.5,
        allow_inf_nan=False,
        description="on a stop request (Ctrl-C), hold the posture this long before the "
        "motors are deactivated [s]",
    )


class RobotConfig(_Section):
    """A validated robot description. `path` is the YAML file it came from."""

    name: str = Field(description="robot name, for messages and run folders")
    model: str = Field(description="MJCF model file, relative to the YAML file")
    backend: BackendConfig = Field(description="backend and its options")
    control: ControlConfig = Field(description="loop rates")
    joints: dict[str, JointConfig] = Field(
        description="every actuated joint of the model by MJCF name; this order is the config order"
    )
    planner_joints: list[str] = Field(description="joints the planner drives, in planner order")
    sensors: SensorConfig = Field(default_factory=SensorConfig, description="sensor noise")
    estimator: EstimatorConfig = Field(default_factory=EstimatorConfig, description="estimator")
    controller: ControllerConfig = Field(default_factory=ControllerConfig, description="controller")
    safety: SafetyConfig = Field(default_factory=SafetyConfig, description="safety limiter")

    path: Path | None = Field(None, exclude=True, description="set by the loader")

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.joints)

    @property
    def model_path(self) -> Path:
        base = self.path.parent if self.path is not None else Path.cwd()
        return (base / self.model).resolve()

    @property
    def planner_indices(self) -> np.ndarray:
        """Indices of the planner joints in config order."""
        names = self.joint_names
        return np.array([names.index(j) for j in self.planner_joints], dtype=np.int64)

    def joint_array(self, attribute: str) -> np.ndarray:
        """One per-joint attribute (`home`, `velocity_limit`, `torque_limit`) in config order."""
        return np.array([getattr(j, attribute) for j in self.joints.values()], dtype=float)

    def per_joint(self, value: PerJoint, names: list[str] | tuple[str, ...]) -> np.ndarray:
        """Expand a one-value-or-mapping setting to an array over `names`."""
        if isinstance(value, dict):
            return np.array([value[n] for n in names], dtype=float)
        return np.full(len(names), float(value))

    @model_validator(mode="after")
    def _check(self) -> RobotConfig:
        names = set(self.joints)
        if not self.joints:
            raise ValueError("joints: at least one joint is needed")
        for i, j in enumerate(self.planner_joints):
            if j not in names:
                raise ValueError(f"planner_joints[{i}]: `{j}` is not in joints")
        if len(set(self.planner_joints)) != len(self.planner_joints):
            raise ValueError("planner_joints: a joint is listed twice")
        _check_per_joint("estimator.threshold", self.estimator.threshold, names)
        _check_per_joint("controller.k_r", self.controller.k_r, set(self.planner_joints))
        _check_per_joint("controller.k_p", self.controller.k_p, set(self.planner_joints))
        _check_control_sections(self)
        ratio = self.control.rate_hz / self.control.planner_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"control.planner_rate_hz ({self.control.planner_rate_hz}) must divide "
                f"control.rate_hz ({self.control.rate_hz})"
            )
        if self.backend.type == "can":
            _check_can(self)
        return self

    @property
    def planner_period_ticks(self) -> int:
        return round(self.control.rate_hz / self.control.planner_rate_hz)


def _check_can(config: RobotConfig) -> None:
    """The CAN arrangement: every joint on one bus with a node id, and no bus over its load."""
    can = config.backend.can
    names = set(config.joints)
    where: dict[str, int] = {}
    for i, bus in enumerate(can.buses):
        for j in bus.joints:
            if j not in names:
                raise ValueError(f"backend.can.buses[{i}].joints: `{j}` is not in joints")
            if j in where:
                raise ValueError(
                    f"backend.can.buses[{i}].joints: `{j}` is already on buses[{where[j]}]"
                )
            where[j] = i
    unplaced = [j for j in config.joints if j not in where]
    if unplaced:
        raise ValueError(f"backend.can.buses: no bus for {', '.join(unplaced)}")
    missing = [j for j in config.joints if j not in can.node_ids]
    if missing:
        raise ValueError(f"backend.can.node_ids: no node id for {', '.join(missing)}")
    unknown = sorted(set(can.node_ids) - names)
    if unknown:
        raise ValueError(f"backend.can.node_ids: unknown joint(s) {', '.join(unknown)}")
    owner: dict[int, str] = {}
    for j, node in can.node_ids.items():
        if node in owner:
            raise ValueError(f"backend.can.node_ids: id {node} is given to {owner[node]} and {j}")
        owner[node] = j
    period = 1.0 / config.control.rate_hz
    if can.watchdog_timeout < 2 * period:
        raise ValueError(
            f"backend.can.watchdog_timeout {can.watchdog_timeout} s is shorter than two control "
            f"periods ({2 * period:g} s): the device would hold between two commands"
        )
    for i, (bus, load) in enumerate(zip(can.buses, can_bus_loads(config), strict=True)):
        if load.load > can.max_bus_load:
            raise ValueError(
                f"backend.can.buses[{i}] ({bus.channel}): {len(bus.joints)} joints at "
                f"{config.control.rate_hz:g} Hz need {100 * load.load:.1f}% of the bus (worst "
                f"case at {can.bitrate}/{can.data_bitrate} bit/s), above max_bus_load "
                f"{100 * can.max_bus_load:g}%: put fewer joints on it, add a bus, or raise "
                "data_bitrate"
            )


def can_bus_loads(config: RobotConfig) -> list[BusLoad]:
    """The worst-case load of every bus of a CAN config, in the order of `backend.can.buses`;
    refuses a bus with more joints than a frame carries."""
    from torobo.hal.can.bandwidth import bus_load  # deferred: cantools only for CAN configs
    from torobo.hal.can.codec import Codec

    can, codec = config.backend.can, Codec()
    loads = []
    for i, bus in enumerate(can.buses):
        if len(bus.joints) > codec.max_slots:
            raise ValueError(
                f"backend.can.buses[{i}]: {len(bus.joints)} joints, but a command frame "
                f"carries at most {codec.max_slots}: split them over more buses"
            )
        loads.append(
            bus_load(
                len(bus.joints),
                config.control.rate_hz,
                can.heartbeat_hz,
                can.bitrate,
                can.data_bitrate,
                codec,
            )
        )
    return loads


def _check_per_joint(key: str, value: PerJoint, allowed: set[str]) -> None:
    if isinstance(value, dict):
        unknown = sorted(set(value) - allowed)
        missing = sorted(allowed - set(value))
        if unknown:
            raise ValueError(f"{key}: unknown joint(s) {', '.join(unknown)}")
        if missing:
            raise ValueError(f"{key}: no value for {', '.join(missing)}")


def _check_control_sections(config: RobotConfig) -> None:
    """Cross-field checks of the estimator, controller and safety sections."""
    est, ctl, safety = config.estimator, config.controller, config.safety
    for key, value in (("estimator.threshold", est.threshold), ("controller.k_r", ctl.k_r)):
        values = value.items() if isinstance(value, dict) else [(None, value)]
        for joint, v in values:
            if v < 0:
                where = f"{key}.{joint}" if joint else key
                raise ValueError(f"{where}: must be >= 0 (got {v})")
    period = 1.0 / config.control.rate_hz
    if est.observer_gain * period >= 1.0:
        raise ValueError(
            f"estimator.observer_gain: {est.observer_gain} 1/s times the control period "
            f"{period} s must be below 1 for a stable observer; lower the gain"
        )
    for name, joint in config.joints.items():
        lo, hi = joint.position_limits
        if 2 * safety.position_margin >= hi - lo:
            raise ValueError(
                f"safety.position_margin: {safety.position_margin} rad leaves no room inside "
                f"joints.{name}.position_limits [{lo}, {hi}]"
            )


def load_robot_config(path: str | Path, *, check_model: bool = True) -> RobotConfig:
    """Read, validate and (by default) check a robot YAML against its MJCF model.

    Raises:
        ConfigError: naming the file, the key path and the problem.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{path}:{where}: YAML syntax error: {exc.problem}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: YAML error: {exc}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a mapping of settings at the top level")
    try:
        config = RobotConfig.model_validate({**raw, "path": path})
    except ValidationError as exc:
        raise ConfigError(_format_validation_error(path, exc)) from None
    if check_model:
        check_against_model(config)
    return config


def override(config: RobotConfig, settings: Mapping[str, object]) -> RobotConfig:
    """A copy of `config` with settings replaced by dotted key path, validated like the YAML:
    `override(config, {"controller.k_p": 0.004, "joints.right_arm/joint_4.home": 1.0})`.

    Raises:
        ConfigError: a key path that does not exist, a value the schema refuses, or a setting
            the robot's model contradicts (e.g. a limit beyond the model's range).
    """
    where = config.path or "robot config"
    data = config.model_dump()
    for key, value in settings.items():
        node, parts = data, key.split(".")
        for i, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f"{where}: {'.'.join(parts[: i + 1])}: unknown key")
            if i == len(parts) - 1:
                node[part] = value
            node = node[part]
    try:
        changed = RobotConfig.model_validate({**data, "path": config.path})
    except ValidationError as exc:
        raise ConfigError(_format_validation_error(where, exc)) from None
    check_against_model(changed)  # an override may not widen a limit past the model's
    return changed


def _format_validation_error(path: Path, exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        key = ".".join(str(p) for p in err["loc"]) or "(top level)"
        kind = err["type"]
        if kind == "extra_forbidden":
            msg = "unknown key"
        elif kind == "missing":
            msg = "missing key"
        else:
            msg = err["msg"].removeprefix("Value error, ")
            if "input" in err and kind not in ("value_error", "assertion_error"):
                msg += f" (got {err['input']!r})"
        lines.append(f"{path}: {key}: {msg}")
    return "\n".join(lines)


def check_against_model(config: RobotConfig) -> None:
    """Check that the config and its MJCF agree: the model loads, every actuated joint is
    configured, limits lie inside the model's, and the timestep divides the control period."""
    import mujoco  # deferred: validation of the YAML alone needs no simulator

    where = config.path or "robot config"
    model_path = config.model_path
    if not model_path.is_file():
        raise ConfigError(f"{where}: model: model file {model_path} does not exist")
    try:
        model = mujoco.MjModel.from_xml_path(str(model_path))
    except ValueError as exc:
        raise ConfigError(f"{where}: model: {model_path} does not load: {exc}") from None

    joint_ids = {}
    for name in config.joints:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ConfigError(f"{where}: joints.{name}: no joint of that name in {model_path.name}")
        joint_ids[name] = jid
    actuated = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.actuator_trnid[a, 0]))
        for a in range(model.nu)
    }
    unconfigured = sorted(actuated - set(config.joints))
    if unconfigured:
        raise ConfigError(
            f"{where}: joints: the model actuates {', '.join(unconfigured)}, which the config "
            "does not list (every actuated joint must be configured)"
        )
    for name, joint in config.joints.items():
        jid = joint_ids[name]
        lo, hi = model.jnt_range[jid]
        plo, phi = joint.position_limits
        if model.jnt_limited[jid] and (plo < lo - 1e-9 or phi > hi + 1e-9):
            raise ConfigError(
                f"{where}: joints.{name}.position_limits: [{plo}, {phi}] rad is outside the "
                f"model's range [{lo:.6g}, {hi:.6g}] rad"
            )
        act = [a for a in range(model.nu) if model.actuator_trnid[a, 0] == jid]
        if not act:
            raise ConfigError(f"{where}: joints.{name}: the model has no actuator on this joint")
        a = act[0]
        if model.actuator_forcelimited[a]:
            flo, fhi = model.actuator_forcerange[a]
            if joint.torque_limit > min(-flo, fhi) + 1e-9:
                raise ConfigError(
                    f"{where}: joints.{name}.torque_limit: {joint.torque_limit} N m exceeds the "
                    f"model actuator's force range [{flo:.6g}, {fhi:.6g}] N m"
                )
    period = 1.0 / config.control.rate_hz
    steps = period / model.opt.timestep
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        raise ConfigError(
            f"{where}: control.rate_hz: the control period {period} s is not a whole number of "
            f"model timesteps ({model.opt.timestep} s)"
        )
