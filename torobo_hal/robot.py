"""The one robot interface every backend implements (MuJoCo simulation, CAN to the real Torobo).

Lifecycle (after ros2_control's hardware components)::

    UNCONFIGURED --connect--> INACTIVE --activate--> ACTIVE --deactivate--> INACTIVE
    any state --close--> CLOSED;   INACTIVE/ACTIVE --(fault)--> FAULT --clear_fault--> INACTIVE

INACTIVE means talking to the device with motors unpowered (reads work, writes are refused);
ACTIVE means commands are applied. A fault is a state, not an exception: the backend puts the
device into its safe behaviour (hold with damping, or zero torque within limits), records a
`Fault` with a plain-words reason, refuses further commands and keeps answering `read()` where
it can. Callers poll `robot.fault` after every `write()`.

All arrays are in the joint order of the robot config (`Robot.joint_names`), SI units, radians.
"""

from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from torobo.hal.errors import CommandError, LifecycleError


class LifecycleState(enum.Enum):
    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    FAULT = "fault"
    CLOSED = "closed"


class CommandMode(enum.Enum):
    TORQUE = "torque"  # value: joint torque in N m
    POSITION = "position"  # value: joint position target in rad (device-side position control)


@dataclass(frozen=True)
class JointState:
    """One reading of all joints.

    Args:
        time: device clock in s (simulation time for MuJoCo; device timestamp for CAN).
        position: joint angles in rad, config order.
        velocity: joint velocities in rad/s, config order.
        torque: measured joint torque in N m, as a joint torque sensor reports it
            (the torque the motor applies to the joint, positive along the joint axis).
    """

    time: float
    position: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class Command:
    """A command for all joints at once: plain data, so it can be logged, batched and encoded.

    Args:
        mode: what `value` means (torque in N m, or position target in rad).
        value: one value per joint, config order.
    """

    mode: CommandMode
    value: np.ndarray

    @classmethod
    def torque(cls, value: np.ndarray) -> Command:
        return cls(CommandMode.TORQUE, np.asarray(value, dtype=float))

    @classmethod
    def position(cls, value: np.ndarray) -> Command:
        return cls(CommandMode.POSITION, np.asarray(value, dtype=float))


@dataclass(frozen=True)
class Fault:
    """Why a backend stopped applying commands.

    Args:
        reason: plain-words description for the user ("command for right_arm/joint_4 is NaN").
        time: device time in s when the fault was raised.
        joint: the joint concerned, when there is one.
    """

    reason: str
    time: float
    joint: str | None = None

    def __str__(self) -> str:
        where = f" (joint {self.joint})" if self.joint else ""
        return f"fault at t={self.time:.3f} s{where}: {self.reason}"


@dataclass
class RobotStats:
    """Counters a backend keeps so that nothing is hidden: commands clamped to torque limits
    (per joint, config order) and commands written in total."""

    commands: int = 0
    clamped: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


class Robot(ABC):
    """Base class of all backends. Subclasses implement the `_do_*` hooks; this class owns the
    lifecycle state machine so every backend has the same semantics."""

    def __init__(self, joint_names: tuple[str, ...]) -> None:
        self.joint_names = tuple(joint_names)
        self.state = LifecycleState.UNCONFIGURED
        self.fault: Fault | None = None
        self.stats = RobotStats(clamped=np.zeros(len(self.joint_names), dtype=np.int64))
        self._shape = (len(self.joint_names),)  # of a command's value

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    # -- lifecycle -------------------------------------------------------------------------
    def connect(self) -> None:
        """Open the device (load the model, open the bus) and start reading; motors stay off."""
        self._require(LifecycleState.UNCONFIGURED, "connect")
        self._do_connect()
        self.state = LifecycleState.INACTIVE

    def activate(self) -> None:
        """Power the motors: from now on `write()` is applied."""
        self._require(LifecycleState.INACTIVE, "activate")
        self._do_activate()
        self.state = LifecycleState.ACTIVE

    def deactivate(self) -> None:
        """Stop applying commands (safe behaviour of the device), keep reading."""
        if self.state in (LifecycleState.ACTIVE, LifecycleState.FAULT):
            self._do_deactivate()
            if self.state is LifecycleState.ACTIVE:
                self.state = LifecycleState.INACTIVE

    def close(self) -> None:
        """Release the device. Safe to call in any state, and more than once. The device is
        released even when deactivating fails (a link that dropped); that error is raised
        after."""
        if self.state is LifecycleState.CLOSED:
            return
        try:
            if self.state in (LifecycleState.ACTIVE, LifecycleState.FAULT):
                self._do_deactivate()
        finally:
            if self.state is not LifecycleState.UNCONFIGURED:
                self._do_close()
            self.state = LifecycleState.CLOSED

    def clear_fault(self) -> None:
        """Acknowledge a fault: back to INACTIVE (motors off); `activate()` to resume."""
        self._require(LifecycleState.FAULT, "clear_fault")
        self._do_clear_fault()
        self.fault = None
        self.state = LifecycleState.INACTIVE

    # -- I/O -------------------------------------------------------------------------------
    def read(self) -> JointState:
        """The latest joint state. Works while INACTIVE, ACTIVE and (where the device still
        answers) FAULT."""
        if self.state in (LifecycleState.UNCONFIGURED, LifecycleState.CLOSED):
            raise LifecycleError(f"read() needs a connected robot; it is {self.state.value}")
        return self._do_read()

    def write(self, command: Command) -> None:
        """Send one command for all joints. A non-finite value faults the backend; a value past
        a limit is clamped and counted in `stats.clamped`. In FAULT the command is dropped
        (the device keeps its safe behaviour); check `robot.fault`."""
        state = self.state
        if state is LifecycleState.FAULT:
            return
        if state is not LifecycleState.ACTIVE:
            self._require(LifecycleState.ACTIVE, "write")
        value = np.asarray(command.value, dtype=float)
        if value.shape != self._shape:
            raise CommandError(
                f"command has shape {value.shape}, expected ({self.n_joints},) in config order"
            )
        # a finite sum of squares (one BLAS call) clears every value; anything else, an
        # overflow too, is settled value by value
        if not math.isfinite(value.dot(value)):
            bad = np.flatnonzero(~np.isfinite(value))
            if bad.size:
                j = self.joint_names[bad[0]]
                self.raise_fault(f"non-finite {command.mode.value} command ({value[bad[0]]})", j)
                return
        self.stats.commands += 1
        self._do_write(command if value is command.value else Command(command.mode, value))

    def raise_fault(self, reason: str, joint: str | None = None) -> None:
        """Enter FAULT: the device goes to its safe behaviour and `fault` says why. Keeps the
        first fault if one is already latched."""
        if self.state is LifecycleState.FAULT:
            return
        self.fault = Fault(reason=reason, time=self._now(), joint=joint)
        self.state = LifecycleState.FAULT
        self._do_safe_stop()

    def _require(self, expected: LifecycleState, action: str) -> None:
        if self.state is not expected:
            raise LifecycleError(
                f"{action}() needs state {expected.value}, the robot is {self.state.value}"
            )

    # -- backend hooks ---------------------------------------------------------------------
    @abstractmethod
    def _do_connect(self) -> None: ...

    @abstractmethod
    def _do_activate(self) -> None: ...

    @abstractmethod
    def _do_read(self) -> JointState: ...

    @abstractmethod
    def _do_write(self, command: Command) -> None:
        """Apply a finite, shape-checked command (clamp to limits and count here)."""

    @abstractmethod
    def _do_deactivate(self) -> None: ...

    @abstractmethod
    def _do_close(self) -> None: ...

    @abstractmethod
    def _do_safe_stop(self) -> None:
        """Put the device into its safe behaviour (hold with damping / zero torque)."""

    @abstractmethod
    def _do_clear_fault(self) -> None:
        """Acknowledge the fault on the device (e.g. a clear-fault frame on the bus)."""

    @abstractmethod
    def _now(self) -> float:
        """Device time in s, for fault timestamps."""

    # -- context manager -------------------------------------------------------------------
    def __enter__(self) -> Robot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
