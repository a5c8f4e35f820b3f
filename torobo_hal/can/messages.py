"""The frames of the joint-controller protocol as plain data (what the host and the device
think in); `codec.py` turns them into CAN frames and back, driven by the protocol description.

Every frame carries a rolling counter (8 bits in the bundled description): the host's tick
counter in SYNC and COMMAND_* frames, echoed by the STATUS that answers them; its own counter in
NODE_CONTROL and HEARTBEAT frames. Values are SI units and radians; a command set's values are
in slot order (the joints of its bus in the robot YAML's `backend.can.buses[].joints` order).
Frames are named tuples: immutable, cheap to build (some forty per control tick), loggable.
"""

from __future__ import annotations

import enum
from typing import NamedTuple

from torobo.hal.robot import CommandMode


class NodeState(enum.Enum):
    """State of one joint controller. The values are the names used in the description."""

    BOOT = "boot"  # sent once in the heartbeat after power-up
    DISABLED = "disabled"  # motors off: brakes hold the joint
    ENABLED = "enabled"  # applying the host's commands
    HOLD = "hold"  # latched safe state: holds position with damping until clear_fault


class Request(enum.Enum):
    """What a NODE_CONTROL frame asks of a joint controller."""

    ENABLE = "enable"
    DISABLE = "disable"
    CLEAR_FAULT = "clear_fault"
    HOLD = "hold"


class ErrorCode(enum.Enum):
    """Why a joint controller holds, as it reports in STATUS and HEARTBEAT."""

    NONE = "none"
    WATCHDOG = "watchdog"
    HOST_HOLD = "host_hold"
    COMMAND_RANGE = "command_range"
    ARRANGEMENT = "arrangement"
    SIMULATION = "simulation"
    SECOND_STREAM = "second_stream"

    @property
    def text(self) -> str:
        """The reason in plain words, for fault messages."""
        return _ERROR_TEXT[self]


_ERROR_TEXT = {
    ErrorCode.NONE: "no error",
    ErrorCode.WATCHDOG: "its watchdog fired: no fresh command within the watchdog timeout",
    ErrorCode.HOST_HOLD: "the host asked it to hold (a host-side fault)",
    ErrorCode.COMMAND_RANGE: "it received a command outside the joint's limits",
    ErrorCode.ARRANGEMENT: "a command frame's slot count differs from the joints on its bus",
    ErrorCode.SIMULATION: "the simulation behind the virtual device failed",
    ErrorCode.SECOND_STREAM: "two senders command its bus (one request counter carried two "
    "different frames)",
}


class NodeControl(NamedTuple):
    """Host to the controllers of one bus. `node` 0 addresses every node on the bus."""

    request: Request
    node: int
    counter: int


class Sync(NamedTuple):
    """Host to one bus: every node answers with its STATUS, no new command. `tick`: a control
    period passes (the host's `write()` in FAULT; a lockstep simulated device steps once)."""

    counter: int
    tick: bool = False


class CommandSet(NamedTuple):
    """One tick's commands for every joint of one bus, in slot order: torques in N m or
    position targets in rad (`mode`)."""

    mode: CommandMode
    values: tuple[float, ...]
    counter: int


class Status(NamedTuple):
    """One joint controller's reading: angle [rad], velocity [rad/s], measured torque [N m] at
    device time `time` [s] (wrapping, see the description), answering request `counter`."""

    node: int
    counter: int
    state: NodeState
    error: ErrorCode
    position: float
    velocity: float
    torque: float
    time: float


class Heartbeat(NamedTuple):
    """One joint controller is alive; its state and error."""

    node: int
    counter: int
    state: NodeState
    error: ErrorCode


Frame = NodeControl | Sync | CommandSet | Status | Heartbeat
