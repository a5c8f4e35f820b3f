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
    interpolation: Literal["hold", "smooth"] = Field(
        "hold",
        description="the planner reference between planner steps: `hold` the last output "
        "(the target jumps once per planner period), `smooth` move to it over one planner "
        "period with continuous position, velocity and acceleration, within the speed bound",
    )
    inertia_feedforward: bool = Field(
        False,
        description="torque command: add M(q) k_r a, the inertia torque of the planner "
        "reference's acceleration a (with `smooth`), to the PID",
    )
    assist: PerJointFinite = Field(
        0.0,
        description="torque feed-forward of the filtered excess torque, c e~ (the arm feels "
        "its inertia, damping and stiffness divided by 1 + c), >= 0: one value or planner "
        "joint: value [1]",
    )
    assist_limit: PerJointFinite = Field(
        20.0,
        description="bound of the assist torque, >= 0: one value or planner joint: value [N m]",
    )
    damping: PerJointFinite | None = Field(
        None,
        description="velocity damping of the planner joints that k_r does not scale (the "
        "PID's kd is scaled by k_r on them), >= 0: one value or planner joint: value "
        "[N m s/rad]; unset: (1 - k_r) kd, so that a planner joint is damped by its kd "
        "whatever k_r",
    )
    resonance_damping: PerJointFinite = Field(
        0.0,
        description="velocity damping of the planner joints through a band-pass around "
        "resonance_hz (damps the oscillation with a stiff partner, not the guided motion), "
        ">= 0: one value or planner joint: value [N m s/rad]",
    )
    resonance_hz: PositiveFloat = Field(
        10.0,
        allow_inf_nan=False,
        description="centre frequency of the resonance damping's band-pass, below half the "
        "control rate [Hz]",
    )
    resonance_q: PositiveFloat = Field(
        1.0, allow_inf_nan=False, description="quality factor of that band-pass [1]"
    )

    @property
    def mode(self) -> CommandMode:
        """What the loop writes: the PID's torques, or the safe targets."""
        return CommandMode.TORQUE if self.command == "torque" else CommandMode.POSITION

    @property
    def feedforward(self) -> bool:
        """Whether the model's gravity torque is added to the PID's (torque command only)."""
        return self.gravity_feedforward and self.command == "torque"

    def check(self, planner_joints: Collection[str], rate_hz: float) -> None:
        """Against the robot: gains for exactly the `planner_joints`, none negative but k_p,
        and a resonance band below half the control rate `rate_hz` [Hz].

        Raises:
            ValueError: naming the key and the problem.
        """
        for key in ("k_r", "k_p", "assist", "assist_limit", "damping", "resonance_damping"):
            if getattr(self, key) is None:
                continue
            check_per_joint(f"controller.{key}", getattr(self, key), planner_joints)
            if key != "k_p":
                check_non_negative(f"controller.{key}", getattr(self, key))
        if self.resonance_hz >= rate_hz / 2:
            raise ValueError(
                f"controller.resonance_hz: {self.resonance_hz} Hz must be below half the "
                f"control rate ({rate_hz / 2:g} Hz)"
            )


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
