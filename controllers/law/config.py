"""The controller and safety sections of the robot YAML: the target law's gains, the joint
controller's command and filter, the limiter's bounds and the stop hold."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Annotated, Literal

from pydantic import Field

from torobo.hal.config import JointConfig
from torobo.hal.robot import CommandMode
from torobo.schema import (
    MAX_JOINT_SPEED,
    MAX_TORQUE,
    NonNegativeFloat,
    PerJointFinite,
    PositiveFloat,
    Section,
    check_per_joint,
    check_per_joint_bounds,
    per_joint_field,
)


class ControllerConfig(Section):
    """Gain-fusion target law (paper Eq. target joint angle) and the joint controller."""

    k_r: PerJointFinite = per_joint_field(
        1.0,
        0.0,
        1.0,
        description="gain on the planner's intended move: one value or planner joint: value "
        "[1]; 0-1: 1 follows the planner fully, above 1 the target overshoots the planner's",
    )
    k_p: PerJointFinite = per_joint_field(
        0.0,
        -0.1,
        0.1,
        description="gain on the filtered excess torque (> 0 yields to a push): one value or "
        "planner joint: value [rad/(N m)]; within +-0.1: at e_max 30 N m that is 3 rad, past "
        "any joint's range",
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
        le=5000.0,
        description="corner frequency of the low-pass on the velocity in the PID's "
        "derivative term [Hz]; at most 5 kHz, half the fastest control rate: above it filters "
        "nothing",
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
    assist: PerJointFinite = per_joint_field(
        0.0,
        0.0,
        20.0,
        description="torque feed-forward of the filtered excess torque, c e~ (the arm feels "
        "its inertia, damping and stiffness divided by 1 + c): one value or planner joint: "
        "value [1]; 0-20 (the interaction's 6): more lightens the arm past what its "
        "estimate's delay lets stay stable",
    )
    assist_limit: PerJointFinite = per_joint_field(
        20.0,
        0.0,
        MAX_TORQUE,
        description="bound of the assist torque: one value or planner joint: value [N m]; "
        "0-1000 N m, like torque_limit",
    )
    damping: PerJointFinite | None = per_joint_field(
        None,
        0.0,
        1e4,
        description="velocity damping of the planner joints that k_r does not scale (the "
        "PID's kd is scaled by k_r on them): one value or planner joint: value "
        "[N m s/rad]; unset: (1 - k_r) kd, so that a planner joint is damped by its kd "
        "whatever k_r; 0-1e4, like kd",
    )
    resonance_damping: PerJointFinite = per_joint_field(
        0.0,
        0.0,
        1e4,
        description="velocity damping of the planner joints through a band-pass around "
        "resonance_hz (damps the oscillation with a stiff partner, not the guided motion): "
        "one value or planner joint: value [N m s/rad]; 0-1e4, like kd",
    )
    resonance_hz: PositiveFloat = Field(
        10.0,
        allow_inf_nan=False,
        description="centre frequency of the resonance damping's band-pass, below half the "
        "control rate [Hz]",
    )
    resonance_q: PositiveFloat = Field(
        1.0,
        allow_inf_nan=False,
        ge=0.1,
        le=100.0,
        description="quality factor of that band-pass [1]; 0.1-100: wider, it damps the "
        "guided motion; narrower, it misses the resonance",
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
        """Against the robot: gains for exactly the `planner_joints`, each within its bounds,
        and a resonance band below half the control rate `rate_hz` [Hz].

        Raises:
            ValueError: naming the key and the problem.
        """
        for key in ("k_r", "k_p", "assist", "assist_limit", "damping", "resonance_damping"):
            if getattr(self, key) is None:
                continue
            check_per_joint(f"controller.{key}", getattr(self, key), planner_joints)
        check_per_joint_bounds(self, "controller")
        if self.resonance_hz >= rate_hz / 2:
            raise ValueError(
                f"controller.resonance_hz: {self.resonance_hz} Hz must be below half the "
                f"control rate ({rate_hz / 2:g} Hz)"
            )


class SafetyConfig(Section):
    """The limiter between the target law and the joint controller, the loop's watchdogs and
    the safe stop."""

    position_margin: NonNegativeFloat = Field(
        0.05,
        allow_inf_nan=False,
        le=0.5,
        description="targets stay this far inside position_limits; less than half of every "
        "joint's range [rad]; at most 0.5 rad",
    )
    max_target_speed: PositiveFloat = Field(
        2.0,
        allow_inf_nan=False,
        le=MAX_JOINT_SPEED,
        description="largest speed of a target, also bounded by each joint's velocity_limit "
        "[rad/s]; at most pi rad/s, like velocity_limit",
    )
    max_tracking_error: PositiveFloat = Field(
        0.3,
        allow_inf_nan=False,
        le=1.5,
        description="largest distance of a target from the measured position [rad]; at most "
        "1.5 rad (the interaction's 1 rad): further, the bound no longer holds a target that "
        "runs away from the arm",
    )
    stop_hold_s: NonNegativeFloat = Field(
        0.5,
        allow_inf_nan=False,
        le=10.0,
        description="on a stop request (Ctrl-C), hold the posture this long before the "
        "motors are deactivated [s]; at most 10 s: a stop must stop",
    )
    # The loop's watchdogs (controllers/runtime/watchdog.py). Each bound is bounded itself, so
    # that no value switches its guard off; the defaults and their margin over the bundled
    # sessions are in docs/safety.md.
    max_torque_reversals: Annotated[int, Field(ge=1, le=100)] = Field(
        10,
        description="fault when a joint's torque command reverses between +torque_limit and "
        "-torque_limit more than this many times within chatter_window_s (the controller "
        "chatters), 1-100 [1]",
    )
    chatter_window_s: Annotated[float, Field(ge=0.01, le=2.0, allow_inf_nan=False)] = Field(
        0.5,
        description="the window of max_torque_reversals, 0.01-2; it must hold more ticks "
        "than max_torque_reversals [s]",
    )
    overspeed_factor: Annotated[float, Field(ge=1.0, le=3.0, allow_inf_nan=False)] = Field(
        1.5,
        description="the overspeed bound in multiples of each joint's velocity_limit, 1-3: a "
        "person may move the arm a little faster than the robot itself may (a guided session "
        "reached 1.05 x), an unstable loop swings far past it (2.3 x) [1]",
    )
    max_overspeed_ticks: Annotated[int, Field(ge=0, le=50)] = Field(
        5,
        description="fault when a joint's measured speed stays beyond overspeed_factor x its "
        "velocity_limit for more than this many ticks in a row, 0-50 [1]",
    )
    max_overrun_share: Annotated[float, Field(ge=0.0, le=0.5, allow_inf_nan=False)] = Field(
        0.2,
        description="real time: fault when more than this share of the ticks of the last "
        "overrun_window_s overran their control period, 0-0.5 [1]",
    )
    overrun_window_s: Annotated[float, Field(ge=0.1, le=10.0, allow_inf_nan=False)] = Field(
        1.0,
        description="the window of max_overrun_share, judged from a tenth of the run's first "
        "window on (over the ticks so far until it is full), 0.1-10 [s]",
    )

    def check(self, joints: Mapping[str, JointConfig], rate_hz: float) -> None:
        """Against the robot: the margin leaves room inside every joint's position limits,
        and the chatter window at the control rate `rate_hz` [Hz] holds more ticks than the
        reversals it allows (else the guard could never trip).

        Raises:
            ValueError: naming the first joint without room, or the chatter bound.
        """
        ticks = round(self.chatter_window_s * rate_hz)
        if self.max_torque_reversals >= ticks:
            raise ValueError(
                f"safety.max_torque_reversals: {self.max_torque_reversals} reversals cannot "
                f"happen within chatter_window_s {self.chatter_window_s} s ({ticks} ticks at "
                f"{rate_hz:g} Hz); allow fewer or widen the window"
            )
        for name, joint in joints.items():
            lo, hi = joint.position_limits
            if 2 * self.position_margin >= hi - lo:
                raise ValueError(
                    f"safety.position_margin: {self.position_margin} rad leaves no room inside "
                    f"joints.{name}.position_limits [{lo}, {hi}]"
                )
