"""The HAL's sections of the robot YAML: the robot's model, backend (MuJoCo, CAN or the master
controllers, each with a section of its own), rates, every joint's home posture, limits and
PID gains, the planner joints and the simulated sensor noise. The sections of the layers
above (estimator, controller, safety) live with their owners; `torobo.config` composes them
all into the robot YAML and loads it. Every field states its type and unit in its
description; `docs/robot-yaml.md` is generated from them.

Joint order everywhere in the stack is the order of the `joints` mapping in the YAML.
"""

from __future__ import annotations

import builtins
import math
from pathlib import Path
from typing import Annotated, Literal, TypeVar

import numpy as np
from pydantic import Field, model_validator

from torobo.schema import (
    MAX_JOINT_SPEED,
    MAX_MISSED_STATUS_S,
    MAX_TORQUE,
    FiniteFloat,
    NonNegativeFloat,
    PerJoint,
    PerJointFinite,
    PositiveFloat,
    Section,
    check_missed_status,
    check_per_joint,
    check_per_joint_bounds,
    per_joint_field,
)

MAX_WATCHDOG_S = 0.5
"""Longest device watchdog [s]: a joint runs on its last command this long after the host
falls silent."""
MAX_LOCKSTEP_WAIT_S = 30.0
"""Longest wall-clock wait for a simulated tick [s]: a simulation that takes longer has hung."""


class PidGains(Section):
    kp: NonNegativeFloat = Field(
        le=1e5,
        description="proportional gain [N m/rad]; at most 1e5, 30 times the bundled stiffest "
        "(3000): beyond, an encoder step alone commands N m",
    )
    ki: NonNegativeFloat = Field(
        0.0, le=1e5, description="integral gain [N m/(rad s)]; at most 1e5, like kp"
    )
    kd: NonNegativeFloat = Field(
        0.0,
        le=1e4,
        description="derivative gain on measured velocity [N m s/rad]; at most 1e4, 25 times "
        "the bundled largest (400)",
    )
    i_limit: NonNegativeFloat = Field(
        0.0,
        description="anti-windup bound of the integral term's torque [N m]; at most the "
        "joint's torque_limit",
    )


class JointConfig(Section):
    home: FiniteFloat = Field(description="home posture [rad]")
    position_limits: Annotated[
        list[Annotated[float, Field(ge=-2 * math.pi, le=2 * math.pi, allow_inf_nan=False)]],
        Field(min_length=2, max_length=2),
    ] = Field(
        description="allowed position range [rad], inside the model's joint range; within "
        "one turn either way of zero"
    )
    velocity_limit: PositiveFloat = Field(
        le=MAX_JOINT_SPEED,
        description="maximum joint speed [rad/s]; at most pi rad/s (180 deg/s, a fast "
        "collaborative arm's joint)",
    )
    torque_limit: PositiveFloat = Field(
        le=MAX_TORQUE,
        description="maximum commanded torque [N m], at most the model actuator's force range "
        "(and 1000 N m: the Torobo's strongest joint has 400)",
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
        if self.pid.i_limit > self.torque_limit:
            raise ValueError(
                f"pid.i_limit {self.pid.i_limit} N m is above torque_limit {self.torque_limit} "
                "N m: the integral term could ask for more than the joint may give"
            )
        return self


class BackendSection(Section):
    """A backend's own section of the robot YAML (`backend.<type>`): its settings, and the
    answers to what the stack asks of every backend before it builds one (how the loop is
    paced, where the sensor noise's seed is, which side runs the compliance). A backend is
    registered with its section in `torobo.hal.backends`."""

    @property
    def lockstep(self) -> bool:
        """True when the robot is a simulation that advances exactly one control period per
        `write()`: a control loop may then run in lockstep."""
        raise NotImplementedError

    @property
    def paces_itself(self) -> bool:
        """True when the robot keeps the wall clock itself: its `write()` returns once the
        control period is over, so a real-time loop takes its periods from the robot's clock
        instead of sleeping."""
        return False

    @property
    def noise_seed(self) -> int | None:
        """The seed of the simulated sensor noise, None when the readings are a device's."""
        return None

    @property
    def device_compliance(self) -> bool:
        """True when the device runs the compliance: the host then sends the planner's
        targets as the references."""
        return False


class MujocoBackend(BackendSection):
    pacing: Literal["lockstep", "realtime"] = Field(
        "lockstep",
        description="`lockstep`: physics as fast as possible; `realtime`: paced to the wall clock",
    )
    viewer: bool = Field(False, description="open the interactive viewer (needs a display)")
    seed: Annotated[int, Field(ge=0, le=2**32 - 1)] = Field(
        0, description="seed of the simulated sensor noise; 32 bits"
    )

    @property
    def lockstep(self) -> bool:
        return self.pacing == "lockstep"

    @property
    def paces_itself(self) -> bool:
        return self.pacing == "realtime"

    @property
    def noise_seed(self) -> int | None:
        return self.seed


class CanBus(Section):
    channel: str = Field(
        description="python-can channel: `can0` (socketcan), a bus name (virtual, "
        "udp_loopback) or an IPv4 multicast group such as `239.74.163.1` (udp_multicast)"
    )
    joints: Annotated[list[str], Field(min_length=1)] = Field(
        description="joints whose controllers sit on this bus; slot order of its command frame"
    )


class Plausibility(Section):
    """Bounds past which a status value is taken for a corrupted frame or a broken sensor
    (the same for every wire backend, torobo_hal/plausibility.py)."""

    position_margin: NonNegativeFloat = Field(
        0.1,
        le=0.5,
        description="a position further than this outside position_limits [rad]; at most 0.5 "
        "rad: further out a broken encoder passes",
    )
    velocity_factor: PositiveFloat = Field(
        4.0,
        le=10.0,
        description="a speed above this many times velocity_limit, or a position jump "
        "implying it [1]; at most 10: beyond, a corrupted speed passes",
    )
    torque_factor: PositiveFloat = Field(
        1.2,
        le=3.0,
        description="a measured torque above this many times torque_limit [1]; at most 3: "
        "beyond, a broken torque sensor passes",
    )
    clock_margin: NonNegativeFloat = Field(
        0.05,
        le=0.5,
        description="a device clock that moves more than this beyond the host's clock "
        "(plus one control period) between two statuses of a joint [s]; at most 0.5 s",
    )


class CanBackend(BackendSection):
    """The joint controllers on CAN FD buses (torobo_hal/can, protocol in docs/can.md)."""

    interface: Literal["virtual", "socketcan", "udp_loopback", "udp_multicast"] = Field(
        "virtual",
        description="python-can interface: `virtual` (in this process), `socketcan` (a CAN "
        "adapter on Linux), `udp_loopback` (between processes of this machine, 127.0.0.1 "
        "only), `udp_multicast` (opt-in: multicast on your own LAN, leaves this machine)",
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
    bitrate: Annotated[int, Field(ge=10_000, le=1_000_000)] = Field(
        1_000_000,
        description="nominal (arbitration) bitrate [bit/s]; 10 kbit/s to 1 Mbit/s, the range "
        "of CAN (ISO 11898): a faster one only hides the bus load",
    )
    data_bitrate: Annotated[int, Field(ge=10_000, le=8_000_000)] = Field(
        5_000_000,
        description="CAN FD data-phase bitrate [bit/s], at least `bitrate`; at most 8 Mbit/s, "
        "what CAN FD transceivers are specified for",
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
        0.005,
        le=MAX_MISSED_STATUS_S,
        description="realtime: a status not in this long after its request is late [s]; at "
        "most 0.05 s, the longest a joint may go unseen",
    )
    lockstep_timeout: PositiveFloat = Field(
        1.0,
        le=MAX_LOCKSTEP_WAIT_S,
        description="lockstep: wall-clock wait for a tick's statuses (simulation) [s]; at "
        "most 30 s: a simulation that takes longer has hung",
    )
    max_missed_status: Annotated[int, Field(ge=0, le=50)] = Field(
        2,
        description="ticks in a row a joint's status may be missing before FAULT [1]; at most "
        "50 ms of ticks at control.rate_hz (50 at 1 kHz): the joint moves unseen meanwhile",
    )
    connect_timeout: PositiveFloat = Field(
        2.0, le=60.0, description="wait for every node's heartbeat at connect [s]; at most 60 s"
    )
    heartbeat_hz: PositiveFloat = Field(
        10.0,
        ge=1.0,
        le=100.0,
        description="heartbeat rate of every node [Hz]; 1-100 Hz: slower, a lost node is heard "
        "of late; faster, heartbeats crowd the bus",
    )
    watchdog_timeout: PositiveFloat = Field(
        0.02,
        le=MAX_WATCHDOG_S,
        description="device: a node without a fresh command this long holds position, "
        "latched until clear_fault [s of device time]; at least two control periods, at most "
        "0.5 s: the joint runs on its last command meanwhile",
    )
    plausibility: Plausibility = Field(
        default_factory=Plausibility, description="bounds of believable status values"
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
                "pacing lockstep is for a simulated device (virtual, udp_loopback or "
                "udp_multicast); "
                "a robot on socketcan runs in realtime"
            )
        return self

    @property
    def lockstep(self) -> bool:
        """A simulated device that steps once per command tick."""
        return self.pacing == "lockstep"


LOOPBACK = ("127.0.0.1", "::1", "localhost")


class MasterControllerLink(Section):
    """One master controller (a limb group) and how the host reaches it."""

    name: str = Field(description="the controller's name, for messages (`left_arm`, ...)")
    joints: Annotated[list[str], Field(min_length=1)] = Field(
        description="joints the controller owns, in its order (joint ids 0, 1, ...)"
    )
    address: str = Field("127.0.0.1", description="udp, tcp: the controller's IP address")
    port: Annotated[int, Field(ge=0, le=65535)] = Field(
        0, description="udp, tcp: the controller's port (the vendor's: 50000, 50010, 50020)"
    )
    device: str = Field(
        "",
        description="serial: the device path (`/dev/ttyUSB0`; the virtual controller "
        "links its pseudo-terminal here)",
    )
    baud_rate: Annotated[int, Field(ge=9600, le=12_000_000)] = Field(
        3_000_000,
        description="serial [baud]; 9600 baud to 12 Mbaud, what USB serial adapters run "
        "(the vendor's: 3 Mbaud)",
    )


class MasterControllerBackend(BackendSection):
    """The vendor's master controllers, one per limb group, over Ethernet or USB serial
    (torobo_hal/master_controller, docs/master-controller.md)."""

    transport: Literal["udp", "tcp", "serial"] = Field(
        "udp", description="how every controller is reached"
    )
    compliance: Literal["host", "device"] = Field(
        "host",
        description="`host`: the stack's estimator, target law and PID send a current (torque "
        "command) or position reference each tick; `device`: the controllers' external force "
        "following runs the law, the host sends the planner's targets (needs "
        "controller.command: position)",
    )
    device: Literal["external", "virtual"] = Field(
        "external",
        description="`external`: the controllers are the robot or another process (`torobo "
        "device`); `virtual`: start the virtual controllers in this process (loopback only)",
    )
    pacing: Literal["lockstep", "realtime"] = Field(
        "realtime",
        description="`realtime`: the controllers run on the wall clock (the robot); "
        "`lockstep`: a virtual controller runs its physics up to each packet's timestamp",
    )
    device_rate_hz: PositiveFloat = Field(
        1000.0,
        le=10_000.0,
        description="the virtual controllers' own control rate [Hz]; a whole multiple of "
        "control.rate_hz, at most 10 kHz",
    )
    torque_constant: PerJointFinite = per_joint_field(
        1.0,
        0.01,
        200.0,
        description="joint torque per motor current at the output [N m/A], for current "
        "references and the reported current: one value or joint: value (the vendor's "
        "manual has the real robot's); 0.01-200 N m/A, a motor's torque constant (0.01-0.5) "
        "times a harmonic drive's ratio (50-160): zero or negative reverses or blows up "
        "every current reference",
    )
    controllers: Annotated[list[MasterControllerLink], Field(min_length=1)] = Field(
        description="the master controllers; every joint on exactly one"
    )
    status_timeout: PositiveFloat = Field(
        0.005,
        le=MAX_MISSED_STATUS_S,
        description="realtime: a status not in this long after its command is late [s]; at "
        "most 0.05 s, the longest a joint may go unseen",
    )
    lockstep_timeout: PositiveFloat = Field(
        1.0,
        le=MAX_LOCKSTEP_WAIT_S,
        description="lockstep: wall-clock wait for a tick's statuses [s]; at most 30 s: a "
        "simulation that takes longer has hung",
    )
    max_missed_status: Annotated[int, Field(ge=0, le=50)] = Field(
        2,
        description="ticks in a row a controller's status may be missing before FAULT [1]; at "
        "most 50 ms of ticks at control.rate_hz (5 at 100 Hz): its joints move unseen meanwhile",
    )
    confirm_timeout: PositiveFloat = Field(
        0.1,
        le=1.0,
        description="a command that needs confirmation is resent when no status echoes it "
        "within this time [s] (the vendor's client: 100 counts); at most 1 s: a servo-off "
        "unconfirmed for longer is not a servo-off",
    )
    max_resends: Annotated[int, Field(ge=0, le=10)] = Field(
        5,
        description="resends of an unconfirmed command before giving up (the vendor's: 5); at "
        "most 10",
    )
    watchdog_timeout: PositiveFloat = Field(
        0.05,
        le=MAX_WATCHDOG_S,
        description="virtual controller: a servo-on joint without a fresh reference this "
        "long holds, latched until reset [s of device time]; at least two control periods, "
        "at most 0.5 s: the joint runs on its last reference meanwhile",
    )
    plausibility: Plausibility = Field(
        default_factory=Plausibility, description="bounds of believable status values"
    )

    @property
    def lockstep(self) -> bool:
        """A virtual controller that runs its physics up to each packet's timestamp."""
        return self.pacing == "lockstep"

    @property
    def device_compliance(self) -> bool:
        """The controllers' external force following runs the compliance."""
        return self.compliance == "device"

    def check(self, joints: tuple[str, ...], rate_hz: float) -> None:
        """Against the robot: every joint on exactly one controller, names and links unique,
        the host rate within 100 Hz-1 kHz and a whole fraction of the device rate, the
        watchdog at least two host periods, at most 50 ms of missed statuses, a torque constant
        per joint, a virtual controller on loopback only.

        Raises:
            ValueError: naming the key and the problem.
        """
        owned = [j for c in self.controllers for j in c.joints]
        for j in joints:
            if owned.count(j) != 1:
                where = "no controller" if j not in owned else "two controllers"
                raise ValueError(f"master_controller.controllers: joint `{j}` is on {where}")
        for i, c in enumerate(self.controllers):
            unknown = [j for j in c.joints if j not in joints]
            if unknown:
                raise ValueError(
                    f"master_controller.controllers[{i}].joints: `{unknown[0]}` is not in joints"
                )
        names = [c.name for c in self.controllers]
        links = [
            c.device if self.transport == "serial" else (c.address, c.port)
            for c in self.controllers
        ]
        if len(set(names)) != len(names):
            raise ValueError("master_controller.controllers: two controllers share a name")
        if self.transport == "serial" and not all(links):
            raise ValueError("master_controller: transport serial needs a `device` per controller")
        chosen = [link for link in links if link and link[-1] != 0]  # port 0: a free one
        if len(set(chosen)) != len(chosen):
            raise ValueError("master_controller.controllers: two controllers share a link")
        if not 100.0 <= rate_hz <= 1000.0:
            raise ValueError(
                f"control.rate_hz: {rate_hz:g} Hz; the master controllers take 100 Hz-1 kHz"
            )
        ratio = self.device_rate_hz / rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"master_controller.device_rate_hz: {self.device_rate_hz:g} Hz must be a whole "
                f"multiple of control.rate_hz ({rate_hz:g} Hz)"
            )
        if self.watchdog_timeout < 2.0 / rate_hz:
            raise ValueError(
                f"master_controller.watchdog_timeout: {self.watchdog_timeout:g} s is shorter "
                f"than two control periods ({2.0 / rate_hz:g} s)"
            )
        check_missed_status("master_controller.max_missed_status", self.max_missed_status, rate_hz)
        check_per_joint("master_controller.torque_constant", self.torque_constant, joints)
        check_per_joint_bounds(self, "master_controller")
        if self.device == "virtual" and self.transport != "serial":
            for i, c in enumerate(self.controllers):
                if c.address not in LOOPBACK:
                    raise ValueError(
                        f"master_controller.controllers[{i}].address: a virtual controller "
                        f"serves on loopback only (127.0.0.1 or ::1), not {c.address}"
                    )


_Section = TypeVar("_Section", bound=BackendSection)


class BackendConfig(Section):
    """Which backend drives the robot, and each backend's section. A backend's section is a
    field named as the backend, and the name is one of `type`'s; its entry in
    `torobo.hal.backends` registers the rest (a test holds the two lists equal)."""

    type: Literal["mujoco", "can", "master_controller"] = Field(
        description="which backend drives the robot"
    )
    mujoco: MujocoBackend = Field(default_factory=MujocoBackend, description="MuJoCo options")
    can: CanBackend | None = Field(None, description="CAN options (needed when type is `can`)")
    master_controller: MasterControllerBackend | None = Field(
        None, description="master-controller options (needed when type is `master_controller`)"
    )

    @property
    def section(self) -> BackendSection:
        """The chosen backend's section (`backend.<type>`)."""
        return getattr(self, self.type)

    def section_as(self, kind: builtins.type[_Section]) -> _Section:  # `type` is a field
        """The chosen backend's section as its class `kind`, for a backend's own code: it runs
        only for configs of its type, which the type checker cannot know from the optional
        fields.

        Raises:
            TypeError: the config is of another backend (a caller's mistake).
        """
        section = self.section
        if not isinstance(section, kind):
            raise TypeError(f"backend.type `{self.type}`: its section is not a {kind.__name__}")
        return section

    @property
    def lockstep(self) -> bool:
        """True when the robot is a simulation that advances exactly one control period per
        `write()` (its section says: MuJoCo, or a virtual CAN device or virtual master
        controllers, with pacing lockstep). A control loop may then run in lockstep."""
        return self.section.lockstep

    @property
    def paces_itself(self) -> bool:
        """True when the robot keeps the wall clock itself (MuJoCo with pacing realtime)."""
        return self.section.paces_itself

    @property
    def seed(self) -> int | None:
        """The seed of the simulated sensor noise, None when the readings are a device's."""
        return self.section.noise_seed

    @property
    def device_compliance(self) -> bool:
        """True when the device runs the compliance (the master controllers' external force
        following): the host then sends the planner's targets as the references."""
        return self.section.device_compliance

    @model_validator(mode="after")
    def _check(self) -> BackendConfig:
        if getattr(self, self.type) is None:
            raise ValueError(f"backend type `{self.type}` needs a `{self.type}` section")
        return self


class ControlConfig(Section):
    rate_hz: PositiveFloat = Field(
        ge=10.0,
        le=10_000.0,
        description="control loop rate [Hz]; the model's timestep must divide its period; "
        "10 Hz-10 kHz: slower, the PID and the limiter act too late; faster, no backend keeps up",
    )
    planner_rate_hz: PositiveFloat = Field(
        description="planner steps per second [Hz]; must divide the control rate (so at most it)"
    )


class SensorConfig(Section):
    """Simulated sensor imperfections (MuJoCo backend; the CAN device reports real readings)."""

    torque_noise_std: NonNegativeFloat = Field(
        0.0,
        le=10.0,
        description="white noise on measured torque [N m]; at most 10 N m (200 times the "
        "bundled): a noisier sensor is no torque sensor",
    )
    torque_resolution: NonNegativeFloat = Field(
        0.0,
        le=10.0,
        description="quantization step of measured torque [N m]; 0 disables; at most 10 N m",
    )
    position_noise_std: NonNegativeFloat = Field(
        0.0,
        le=0.1,
        description="white noise on position [rad]; at most 0.1 rad, an encoder's worst",
    )
    position_resolution: NonNegativeFloat = Field(
        0.0,
        le=0.1,
        description="quantization step of position (encoder) [rad]; 0 disables; at most 0.1 "
        "rad (a 6-bit encoder)",
    )
    velocity_noise_std: NonNegativeFloat = Field(
        0.0, le=1.0, description="white noise on velocity [rad/s]; at most 1 rad/s"
    )


class HalConfig(Section):
    """The HAL's sections of a validated robot description (what the backends read). `path`
    is the YAML file it came from."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")] = Field(
        description="robot name, for messages and run folders: letters, digits, `_`, `.`, "
        "`-`, starting with a letter or digit, at most 64 characters"
    )
    model: str = Field(description="MJCF model file, relative to the YAML file")
    backend: BackendConfig = Field(description="backend and its options")
    control: ControlConfig = Field(description="loop rates")
    joints: dict[str, JointConfig] = Field(
        description="every actuated joint of the model by MJCF name; this order is the config order"
    )
    planner_joints: Annotated[list[str], Field(min_length=1)] = Field(
        description="joints the planner drives, in planner order; at least one"
    )
    sensors: SensorConfig = Field(default_factory=SensorConfig, description="sensor noise")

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
    def _check_robot(self) -> HalConfig:
        names = set(self.joints)
        if not self.joints:
            raise ValueError("joints: at least one joint is needed")
        for i, j in enumerate(self.planner_joints):
            if j not in names:
                raise ValueError(f"planner_joints[{i}]: `{j}` is not in joints")
        if len(set(self.planner_joints)) != len(self.planner_joints):
            raise ValueError("planner_joints: a joint is listed twice")
        ratio = self.control.rate_hz / self.control.planner_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"control.planner_rate_hz ({self.control.planner_rate_hz}) must divide "
                f"control.rate_hz ({self.control.rate_hz})"
            )
        return self

    @property
    def planner_period_ticks(self) -> int:
        return round(self.control.rate_hz / self.control.planner_rate_hz)
