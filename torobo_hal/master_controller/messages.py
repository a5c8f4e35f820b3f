"""The master controllers' packets as plain data (what host and virtual controller think in);
`codec.py` packs them as `protocol.py` describes. Values are SI (rad, rad/s, N m, A, s); the
codec converts to the wire's degrees. Enumerations are built from the protocol's tables."""

from __future__ import annotations

import enum
from typing import TYPE_CHECKING, Any, NamedTuple

from torobo.hal.master_controller.protocol import ARM_ORDERS, JOINT_ORDERS

if TYPE_CHECKING:  # the members come from the protocol's tables, which a checker cannot read

    class _TableMembers(enum.EnumMeta):
        def __getattr__(cls, name: str) -> Any: ...

    class JointOrder(enum.IntEnum, metaclass=_TableMembers): ...

    class ArmOrder(enum.IntEnum, metaclass=_TableMembers): ...

else:
    JointOrder = enum.IntEnum("JointOrder", {o.name.upper(): o.code for o in JOINT_ORDERS})
    """A joint entry's command code (`protocol.JOINT_ORDERS`)."""

    ArmOrder = enum.IntEnum("ArmOrder", {o.name.upper(): o.code for o in ARM_ORDERS})
    """A packet's arm order (`protocol.ARM_ORDERS`)."""


class ControlMode(enum.Enum):
    """A joint's control mode, by name; the numeric codes are unverified
    (`protocol.UNVERIFIED.control_modes`)."""

    POSITION = "position"
    VELOCITY = "velocity"
    CURRENT = "current"
    EXTERNAL_FORCE_FOLLOWING = "external_force_following"
    TRAJECTORY = "trajectory"
    ONLINE_TRAJECTORY = "online_trajectory"
    ROTATION_FIXED = "rotation_fixed"


NO_VALUES = (0.0, 0.0, 0.0, 0.0)


class JointCommand(NamedTuple):
    """One joint entry: a command code and up to four values in SI units (the code's
    `protocol.Order.units`, converted to wire units by the codec)."""

    order: JointOrder = JointOrder.NONE
    values: tuple[float, ...] = NO_VALUES


class CommandPacket(NamedTuple):
    """Host to one controller: an entry for every joint it owns, in controller order.

    Args:
        timestamp: the host's stamp, echoed by the status that answers (counts of
            `UNVERIFIED.timestamp_s`). Lockstep: also the device time to run until.
        joints: one entry per joint.
        arm_order: a command for the whole controller, its values in `arm_values` (SI).
    """

    timestamp: int
    joints: tuple[JointCommand, ...]
    arm_order: ArmOrder = ArmOrder.NONE
    arm_values: tuple[float, ...] = NO_VALUES


class JointStatus(NamedTuple):
    """One joint of a status packet, SI units (angles in rad). Codes are raw integers."""

    slave_type: int
    com_status: int
    system_mode: int
    control_mode: int
    error_bits: int
    trajectory_status: int
    via_points_remaining: int
    ref_current: float
    ref_position: float
    ref_velocity: float
    ref_acceleration: float
    ref_effort: float
    current: float
    position: float
    velocity: float
    out_velocity: float
    acceleration: float
    out_acceleration: float
    effort: float
    temperature: float
    general_0: float
    general_1: float
    general_2: float
    general_3: float


class StatusPacket(NamedTuple):
    """One controller to the host.

    Args:
        timestamp: the controller's clock (counts of `UNVERIFIED.timestamp_s`).
        host_timestamp: the stamp of the last command packet it took.
        duration: the controller's cycle time [s].
        joints: one status per joint, controller order.
    """

    timestamp: int
    host_timestamp: int
    duration: float
    joints: tuple[JointStatus, ...]
