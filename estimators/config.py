"""The estimator section of the robot YAML: which excess-torque estimator runs and its
settings, and the deadband and time filter the control law applies to its output. A new
estimator is a module of this package, its name in `method` here, and its entry in
`torobo.estimators.registry`, which builds it."""

from __future__ import annotations

from collections.abc import Collection
from typing import Annotated, Literal

from pydantic import Field

from torobo.schema import (
    MAX_TORQUE,
    NonNegativeFloat,
    PerJointFinite,
    PositiveFloat,
    Section,
    check_per_joint,
    check_per_joint_bounds,
    per_joint_field,
)


class EstimatorConfig(Section):
    """Excess-torque estimation (paper Eq. ExcessTorque): an estimator, then the deadband and
    time filter. Defaults are tuned on the bundled robot with its sensor noise
    (`torobo bench estimator`)."""

    method: Literal["rnea", "momentum"] = Field(
        "rnea", description="`rnea`: inverse-dynamics residual; `momentum`: momentum observer"
    )
    acceleration_cutoff_hz: PositiveFloat = Field(
        14.0,
        allow_inf_nan=False,
        ge=1.0,
        le=500.0,
        description="rnea: cutoff of the two-pole Butterworth low-pass on position, velocity "
        "and torque, whose derivative of velocity is the acceleration; delay "
        "sqrt(2)/(2 pi f) [Hz]; 1-500 Hz: below, the estimate lags a push by over 0.2 s; "
        "above half the fastest master-controller rate, it filters nothing",
    )
    observer_gain: PositiveFloat = Field(
        300.0,
        allow_inf_nan=False,
        description="momentum: observer gain K_O, its bandwidth; K_O times the control period "
        "must be below 1 (so at most control.rate_hz) [1/s]",
    )
    observer_cutoff_hz: NonNegativeFloat = Field(
        16.0,
        allow_inf_nan=False,
        le=500.0,
        description="momentum: cutoff of the two-pole Butterworth low-pass after the "
        "observer; 0 disables it [Hz]; at most 500 Hz, like acceleration_cutoff_hz",
    )
    threshold: PerJointFinite = per_joint_field(
        0.5,
        0.0,
        100.0,
        description="deadband tau_th: one value, or a mapping joint name: value [N m]; 0-100 "
        "N m: a wider deadband hides every push a person can give",
    )
    alpha: Annotated[float, Field(ge=0, lt=1)] = Field(
        0.0,
        description="decay per control tick of the time filter "
        "e~_t = clip(alpha e~_{t-1} + e_t, -e_max, e_max) [1]",
    )
    e_max: PositiveFloat = Field(
        30.0,
        allow_inf_nan=False,
        le=MAX_TORQUE,
        description="saturation of the filtered excess torque [N m]; at most 1000 N m, like "
        "torque_limit",
    )

    def check(self, joints: Collection[str], period: float) -> None:
        """Against the robot: a deadband for exactly the `joints` within its bounds, and an
        observer gain stable at the control `period` [s].

        Raises:
            ValueError: naming the key and the problem.
        """
        check_per_joint("estimator.threshold", self.threshold, joints)
        check_per_joint_bounds(self, "estimator")
        if self.observer_gain * period >= 1.0:
            raise ValueError(
                f"estimator.observer_gain: {self.observer_gain} 1/s times the control period "
                f"{period} s must be below 1 for a stable observer; lower the gain"
            )
