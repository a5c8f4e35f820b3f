"""The master controllers' packets as one table: every field, its wire type and unit, every
command code, and the details the vendor has not published, marked unverified.

This file is the protocol's one description (as `torobo.dbc` is for the CAN backend): the
codec compiles its byte layouts from these tables, and `tests/hal/test_mcc_codec.py` holds the
codec equal to them field by field. The facts come from the public headers of the vendor's
ROS driver (`MasterControllerClient/Communication/Packet/*.h`, reference:
shared facts `torobo_master_controller.md`); joint ids counting from 0 in controller order, the
register type numbers and `system mode 2 = servo on` come from the driver's sources.

Everything in `UNVERIFIED` is our best reading and must be checked against the vendor's
manual before a robot is powered (`torobo probe`, docs/hardware.md). To drive a robot whose
details differ, change that table (and only that table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple


class Field(NamedTuple):
    """One packed field: its name, wire type (`u8`, `u16`, `u32`, `u64`, `f32`) and unit."""

    name: str
    type: str
    unit: str = ""


HEADER = (0xAB, 0xCD)

# Host to controller: preamble, one entry per joint of the controller (all of them, in
# controller order), CRC.
COMMAND_PREAMBLE = (
    Field("header1", "u8"),
    Field("header2", "u8"),
    Field("timestamp", "u64", "host clock"),
    Field("arm_order", "u8"),
)
COMMAND_JOINT = (
    Field("id", "u8"),
    Field("order", "u8"),
    Field("value1", "f32"),
    Field("value2", "f32"),
    Field("value3", "f32"),
    Field("value4", "f32"),
)

# Controller to host.
STATUS_PREAMBLE = (
    Field("header1", "u8"),
    Field("header2", "u8"),
    Field("timestamp", "u64", "controller clock"),
    Field("host_timestamp", "u64", "echo"),
    Field("duration", "f32", "s"),
)
STATUS_JOINT = (
    Field("slave_type", "u8"),
    Field("com_status", "u8"),
    Field("system_mode", "u8"),
    Field("control_mode", "u8"),
    Field("error_bits", "u32"),
    Field("trajectory_status", "u8"),
    Field("via_points_remaining", "u16"),
    Field("ref_current", "f32", "A"),
    Field("ref_position", "f32", "deg"),
    Field("ref_velocity", "f32", "deg/s"),
    Field("ref_acceleration", "f32", "deg/s^2"),
    Field("ref_effort", "f32", "N m"),
    Field("current", "f32", "A"),
    Field("position", "f32", "deg"),
    Field("velocity", "f32", "deg/s"),
    Field("out_velocity", "f32", "deg/s"),
    Field("acceleration", "f32", "deg/s^2"),
    Field("out_acceleration", "f32", "deg/s^2"),
    Field("effort", "f32", "N m"),
    Field("temperature", "f32", "degC"),
    Field("general_0", "f32"),
    Field("general_1", "f32"),
    Field("general_2", "f32"),
    Field("general_3", "f32"),
)
CRC_FIELD = Field("crc", "u16")

# One wire unit in SI (rad for degrees): values convert at the codec, SI inside.
UNIT_SI = {
    "": 1.0,
    "deg": math.pi / 180,
    "deg/s": math.pi / 180,
    "deg/s^2": math.pi / 180,
    "deg/s^3": math.pi / 180,
    "N m/deg": 180 / math.pi,
    "N m/(deg s)": 180 / math.pi,
    "N m s/deg": 180 / math.pi,
    "A": 1.0,
    "N m": 1.0,
    "s": 1.0,
    "kg": 1.0,
    "m": 1.0,
    "kg m^2": 1.0,
    "degC": 1.0,
}


class Order(NamedTuple):
    """A joint command code: its name, code, and the units of the values it uses (the others
    are sent as 0). Gains are per degree on the wire (unverified)."""

    name: str
    code: int
    units: tuple[str, ...] = ()


# Joint orders (`order` of a joint entry). Values are in wire units; the codec converts them
# from SI (rad, rad/s, N m, A, s). PID gains travel per degree (see UNVERIFIED.gain_units).
JOINT_ORDERS = (
    Order("none", 0x00),
    Order("reset", 0xA0),
    Order("servo_off", 0xA1),
    Order("servo_on", 0xA2),
    Order("control_mode", 0xA3, ("",)),
    Order("get_effort_offset", 0xAB),
    Order("kp", 0xB0, ("N m/deg",)),
    Order("ki", 0xB1, ("N m/(deg s)",)),
    Order("kd", 0xB2, ("N m s/deg",)),
    Order("windup_limit", 0xB3, ("N m",)),
    Order("velocity_override", 0xBA, ("",)),
    Order("max_velocity", 0xBB, ("deg/s",)),
    Order("max_acceleration", 0xBC, ("deg/s^2",)),
    Order("max_jerk", 0xBD, ("deg/s^3",)),
    Order("arbitrary_parameter", 0xBF, ("", "")),
    Order("brake_off", 0xC0),
    Order("brake_on", 0xC1),
    Order("move_home", 0xD0),
    Order("current", 0x10, ("A",)),
    Order("position", 0x11, ("deg",)),
    Order("velocity", 0x12, ("deg/s",)),
    Order("position_velocity", 0x1A, ("deg", "deg/s")),
    Order("position_velocity_acceleration", 0x1B, ("deg", "deg/s", "deg/s^2")),
    Order("dynamics", 0x20, ("N m", "N m", "N m", "kg m^2")),
    Order("via_clear", 0x30),
    Order("trajectory_start", 0x35),
    Order("trajectory_cancel", 0x36),
    Order("via_abs_linear", 0x3A, ("deg", "s")),
    Order("via_abs_trapezoidal", 0x3B, ("deg", "s")),
    Order("via_abs_double_s", 0x3C, ("deg", "s")),
    Order("via_abs_pvt", 0x3D, ("deg", "deg/s", "s")),
    Order("via_abs_pvat", 0x3E, ("deg", "deg/s", "deg/s^2", "s")),
    Order("via_rel_linear", 0x4A, ("deg", "s")),
    Order("via_rel_trapezoidal", 0x4B, ("deg", "s")),
    Order("via_rel_double_s", 0x4C, ("deg", "s")),
    Order("via_rel_pvt", 0x4D, ("deg", "deg/s", "s")),
    Order("via_rel_pvat", 0x4E, ("deg", "deg/s", "deg/s^2", "s")),
    Order("via_double_s_position", 0x50, ("deg",)),
    Order("general_register_type", 0xE0, ("", "")),
    Order("parameter_read", 0xF0, ("",)),
    Order("parameter_write", 0xF1, ("", "")),
    Order("parameter_restore_all", 0xFA),
    Order("parameter_restore", 0xFB, ("",)),
    Order("special_task", 0xFC, ("", "")),
    Order("parameter_write_temporary", 0xFE, ("", "")),
    Order("parameter_restore_temporary", 0xFF, ("",)),
)

# Arm orders (one per packet): their values ride in the first joint entry (UNVERIFIED).
ARM_ORDERS = (
    Order("none", 0x00),
    Order("payload", 0xA0, ("kg", "m", "m", "m")),
    Order("payload_inertia_diagonal", 0xA1, ("kg m^2", "kg m^2", "kg m^2")),
    Order("payload_inertia_off_diagonal", 0xA2, ("kg m^2", "kg m^2", "kg m^2")),
    Order("gripper_max_effort", 0xB0, ("N m",)),
)

# Published parameter and register type numbers (the driver's parameter table): the
# arbitrary parameter's first value, and what a general register reports.
PARAMETERS = {
    "kp": 1,
    "ki": 2,
    "kd": 3,
    "windup_limit": 4,
    "effort_threshold": 21,
    "velocity_override": 70,
    "max_velocity": 71,
    "max_acceleration": 72,
    "max_jerk": 73,
    "gravity_effort": 200,
    "dynamics_effort": 201,
    "reference_dynamics_effort": 202,
    "external_effort": 203,
    "reference_external_effort": 204,
}


@dataclass(frozen=True)
class CrcSpec:
    """A CRC-16 in the usual parametric model: polynomial, initial value, reflection of input
    bytes and output, final xor. `check` is its value over b"123456789"."""

    name: str
    poly: int
    init: int
    reflect_in: bool
    reflect_out: bool
    xor_out: int
    check: int


@dataclass(frozen=True)
class Unverified:
    """The wire details the public headers do not give. Each is our best reading, listed by
    `torobo check` and tested on a robot with `torobo probe` before anything moves.

    Args:
        byte_order: `<` little-endian or `>` big-endian, for every multi-byte field.
        crc: the CRC algorithm, computed over every byte before the CRC field.
        control_modes: numeric code of each control mode (`control_mode` order's value, and
            the status's control mode).
        system_modes: numeric code of the status's system mode (servo state).
        timestamp_s: one count of a timestamp, in s.
        gain_units: PID gains travel per degree (N m/deg, N m s/deg, N m/(deg s)).
        arm_order_values: an arm order's values ride in the first joint entry's four values.
        error_bits: meaning of each bit of the per-joint error status (ours, for the virtual
            controller; the vendor's assignment is not public). Every bit latches until reset.
        com_status: the per-joint communication status counts packets that failed the CRC
            or length check since the previous status (ours).
        parameters: numbers of the virtual controller's force-following settings in the
            arbitrary parameter order (ours; the vendor's mode has its own, e.g. the
            published effort threshold 21).
    """

    byte_order: str = "<"
    crc: CrcSpec = CrcSpec("CRC-16/CCITT-FALSE", 0x1021, 0xFFFF, False, False, 0x0000, 0x29B1)
    control_modes: dict[str, int] = field(
        default_factory=lambda: {
            "position": 0,
            "velocity": 1,
            "current": 2,
            "external_force_following": 3,
            "trajectory": 6,  # the driver tests 6 and 7 before streaming via-points
            "online_trajectory": 7,
            "rotation_fixed": 8,
        }
    )
    system_modes: dict[str, int] = field(
        default_factory=lambda: {"servo_off": 1, "servo_on": 2}  # 2: the driver's test
    )
    timestamp_s: float = 1e-6
    gain_units: str = "per degree"
    arm_order_values: str = "first joint entry"
    error_bits: dict[int, tuple[str, str]] = field(
        default_factory=lambda: {
            0: ("watchdog", "its watchdog fired: no fresh command within the watchdog timeout"),
            1: ("reference_range", "it received a reference outside the joint's limits"),
            2: ("unknown_order", "it received a command code it does not know"),
            3: ("overheat", "its motor is over temperature"),
            4: ("encoder", "its encoder reading failed"),
            5: ("over_current", "its motor current exceeded the limit"),
            6: ("simulation", "the simulation behind the virtual controller failed"),
        }
    )
    com_status: str = "packets failing the check since the previous status"
    parameters: dict[str, int] = field(
        default_factory=lambda: {
            "effort_threshold": 21,
            "k_r": 1001,
            "k_p": 1002,
            "alpha": 1003,
            "e_max": 1004,
        }
    )

    def items(self) -> list[tuple[str, str]]:
        """Every unverified detail in words, for `torobo check` and `torobo probe`."""
        crc = self.crc
        return [
            ("byte order", "little-endian" if self.byte_order == "<" else "big-endian"),
            (
                "CRC",
                f"{crc.name} (poly 0x{crc.poly:04X}, init 0x{crc.init:04X}, reflect "
                f"{crc.reflect_in}/{crc.reflect_out}, xor 0x{crc.xor_out:04X}) over every "
                "byte before it",
            ),
            ("control mode codes", ", ".join(f"{k} {v}" for k, v in self.control_modes.items())),
            ("system mode codes", ", ".join(f"{k} {v}" for k, v in self.system_modes.items())),
            ("timestamp unit", f"{self.timestamp_s:g} s"),
            ("PID gain units", self.gain_units),
            ("arm order values", self.arm_order_values),
            ("error bits", ", ".join(f"{b} {n}" for b, (n, _) in self.error_bits.items())),
            ("communication status", self.com_status),
            (
                "force-following parameters",
                ", ".join(f"{k} {v}" for k, v in self.parameters.items()),
            ),
        ]


UNVERIFIED = Unverified()
