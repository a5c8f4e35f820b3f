"""The controller and safety sections of the robot YAML: the target law's gains, the joint
controller's command and filter, the limiter's bounds and the stop hold."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Literal

from pydantic import Field

from torobo.hal.config import JointConfig
from torobo.hal.robot import CommandMode
from torobo.schema import (
    NonNegativeFloat,
    PerJointFinite,
    PositiveFloat,
    Section,
    check_non_negative,
    check_per_joint,
)


class ControllerConfig(Section):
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

    @property
    def mode(self) -> CommandMode:
        """What the loop writes: the PID's torques, or the safe targets."""
        return CommandMode.TORQUE if self.command == "torque" else CommandMode.POSITION

    @property
    def feedforward(self) -> bool:
        """Whether the model's gravity torque is added to the PID's (torque command only)."""
        return self.gravity_feedforward and self.command == "torque"

    def check(self, planner_joints: Collection[str]) -> None:
        """Against the robot: gains for exactly the `planner_joints`, no negative k_r.

        Raises:
            ValueError: naming the key and the problem.
        """
        check_per_joint("controller.k_r", self.k_r, planner_joints)
        check_per_joint("controller.k_p", self.k_p, planner_joints)
        check_non_negative("controller.k_r", self.k_r)


class SafetyConfig(Section):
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

    def check(self, joints: Mapping[str, JointConfig]) -> None:
        """Against the robot: the margin leaves room inside every joint's position limits.

        Raises:
            ValueError: naming the first joint without room.
        """
        for name, joint in joints.items():
            lo, hi = joint.position_limits
            if 2 * self.position_margin >= hi - lo:
                raise ValueError(
                    f"safety.position_margin: {self.position_margin} rad leaves no room inside "
                    f"joints.{name}.position_limits [{lo}, {hi}]"
                )
