"""The building blocks of the robot YAML's sections, shared by every layer that owns one
(`torobo.hal.config`, `torobo.estimators.config`, `torobo.controllers.law.config`); the
sections are composed into the one robot YAML in `torobo.config`. This module imports nothing
of ours.

Checks that span sections (a per-joint mapping against the joints, a gain against the control
period) raise ValueError: they run inside pydantic's validation, which reports them with the
key path as a `ConfigError`.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

# Every number of the robot YAML is finite: `.inf` passes `gt=0`, and an infinite gain or
# rate reaches the loop as a NaN torque flipping between the limits.
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PerJoint = float | dict[str, float]
PerJointFinite = FiniteFloat | dict[str, FiniteFloat]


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


def check_non_negative(key: str, value: PerJoint) -> None:
    """A one-value-or-mapping setting `key` must be >= 0 everywhere.

    Raises:
        ValueError: naming the key (and joint) of the first negative value.
    """
    values = value.items() if isinstance(value, dict) else [(None, value)]
    for joint, v in values:
        if v < 0:
            where = f"{key}.{joint}" if joint else key
            raise ValueError(f"{where}: must be >= 0 (got {v})")
