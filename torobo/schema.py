"""The building blocks of the robot YAML's sections, shared by every layer that owns one
(`torobo.hal.config`, `torobo.estimators.config`, `torobo.controllers.law.config`); the
sections are composed into the one robot YAML in `torobo.config`. This module imports nothing
of ours.

Checks that span sections (a per-joint mapping against the joints, a gain against the control
period) raise ValueError: they run inside pydantic's validation, which reports them with the
key path as a `ConfigError`.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

# Every number of the robot YAML is finite: `.inf` passes `gt=0`, and an infinite gain or
# rate reaches the loop as a NaN torque flipping between the limits.
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PerJoint = float | dict[str, float]
PerJointFinite = FiniteFloat | dict[str, FiniteFloat]

MAX_JOINT_SPEED = math.pi
"""Fastest joint speed any setting allows [rad/s]: 180 deg/s, a fast collaborative arm's
joint (the bundled Torobo's velocity limits are 1-3 rad/s)."""
MAX_TORQUE = 1000.0
"""Largest torque any setting allows [N m]: above every joint of a humanoid upper body (the
Torobo's strongest, torso/joint_1, has 400 N m)."""
MAX_MISSED_STATUS_S = 0.05
"""Longest a backend may go without a joint's status before it faults [s]: at a joint speed of
MAX_JOINT_SPEED the joint moves 0.16 rad unseen."""


def per_joint_field(default: Any, lo: float, hi: float, description: str) -> Any:
    """A one-value-or-mapping field whose every value must lie in [lo, hi]: the bounds are
    checked by `check_per_joint_bounds` and shown by the generated reference."""
    return Field(default, description=description, json_schema_extra={"bounds": [lo, hi]})


class Section(BaseModel):
    """Every section refuses unknown keys and coerces nothing silently."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def check_per_joint(key: str, value: PerJoint, allowed: Collection[str]) -> None:
    """A one-value-or-mapping setting `key`: a mapping must name exactly the joints `allowed`.

    Raises:
        ValueError: naming the unknown or missing joints.
    """
    if isinstance(value, dict):
        unknown = sorted(set(value) - set(allowed))
        missing = sorted(set(allowed) - set(value))
        if unknown:
            raise ValueError(f"{key}: unknown joint(s) {', '.join(unknown)}")
        if missing:
            raise ValueError(f"{key}: no value for {', '.join(missing)}")


def check_per_joint_bounds(section: Section, prefix: str) -> None:
    """Every `per_joint_field` of `section` (the YAML key `prefix`) within its bounds.

    Raises:
        ValueError: naming the key (and joint) of the first value out of bounds.
    """
    for name, field in type(section).model_fields.items():
        extra = field.json_schema_extra  # a dict: set by per_joint_field
        bounds = extra.get("bounds") if isinstance(extra, dict) else None
        value = getattr(section, name)
        if not isinstance(bounds, list) or value is None:
            continue
        lo, hi = bounds
        values = value.items() if isinstance(value, dict) else [(None, value)]
        for joint, v in values:
            where = f"{prefix}.{name}.{joint}" if joint else f"{prefix}.{name}"
            if v < lo:
                raise ValueError(f"{where}: must be >= {lo:g} (got {v})")
            if v > hi:
                raise ValueError(f"{where}: must be <= {hi:g} (got {v})")


def check_missed_status(key: str, count: int, rate_hz: float) -> None:
    """`count` missed statuses in a row at the control rate `rate_hz` fit in
    MAX_MISSED_STATUS_S.

    Raises:
        ValueError: naming `key`, the time the count stands for and the largest count allowed.
    """
    if count > MAX_MISSED_STATUS_S * rate_hz + 1e-9:
        raise ValueError(
            f"{key}: {count} ticks at control.rate_hz {rate_hz:g} Hz is {1e3 * count / rate_hz:g} "
            f"ms without a status, more than {1e3 * MAX_MISSED_STATUS_S:g} ms; at most "
            f"{math.floor(MAX_MISSED_STATUS_S * rate_hz + 1e-9)} at this rate"
        )
