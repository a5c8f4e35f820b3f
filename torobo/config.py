"""The robot YAML: every layer's section composed in one place, loaded and validated.

A robot YAML describes one robot and the stack that drives it: the HAL's sections (model,
backend, rates, joints with limits and PID gains, planner joints, sensor noise;
`torobo.hal.config`), the estimator's (`torobo.estimators.config`) and the controller's and
safety limiter's (`torobo.controllers.law.config`). Each section checks itself; the checks
that need the robot (per-joint mappings, gains against the control period, margins against
the joint ranges, the backend's arrangement: its CAN buses or its master controllers, by its
entry in `torobo.hal.backends`) run here, and the whole is checked against the MJCF model.
`load_robot_config(path)` returns a validated `RobotConfig` or raises a `ConfigError` whose
message names the file, the key path and what is wrong; `docs/robot-yaml.md` is generated
from the schema (`torobo.schema_doc`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from pydantic import Field, ValidationError, model_validator

from torobo.controllers.law.config import ControllerConfig, SafetyConfig
from torobo.estimators.config import EstimatorConfig
from torobo.files import quote, read_yaml
from torobo.hal.backends import backend_entry
from torobo.hal.config import HalConfig
from torobo.hal.errors import ConfigError
from torobo.hal.model_check import check_against_model


class RobotConfig(HalConfig):
    """A validated robot description: the HAL's sections and the estimator, controller and
    safety sections. `path` is the YAML file it came from."""

    estimator: EstimatorConfig = Field(default_factory=EstimatorConfig, description="estimator")
    controller: ControllerConfig = Field(default_factory=ControllerConfig, description="controller")
    safety: SafetyConfig = Field(
        default_factory=SafetyConfig, description="safety limiter and the loop's watchdogs"
    )

    @model_validator(mode="after")
    def _check_sections(self) -> RobotConfig:
        backend_entry(self).check(self)  # its arrangement first: it may bound the rates
        self.estimator.check(self.joints, 1.0 / self.control.rate_hz)
        self.controller.check(self.planner_joints, self.control.rate_hz)
        self.safety.check(self.joints, self.control.rate_hz)
        if self.backend.device_compliance and self.controller.command != "position":
            raise ValueError(
                "backend.master_controller.compliance: device-side compliance needs "
                "controller.command: position (the controllers run the PID)"
            )
        return self


def load_robot_config(path: str | Path, *, check_model: bool = True) -> RobotConfig:
    """Read, validate and (by default) check a robot YAML against its MJCF model.

    Raises:
        ConfigError: naming the file, the key path and the problem.
    """
    path = Path(path)
    raw = _read_mapping(path)
    try:
        config = RobotConfig.model_validate({**raw, "path": path})
    except ValidationError as exc:
        raise ConfigError(_format_validation_error(path, exc)) from None
    if check_model:
        check_against_model(config)
    return config


def override(config: RobotConfig, settings: Mapping[str, object]) -> RobotConfig:
    """A copy of `config` with settings replaced by dotted key path, validated like the YAML:
    `override(config, {"controller.k_p": 0.004, "joints.right_arm/joint_4.home": 1.0})`.

    Raises:
        ConfigError: a key path that does not exist, a value the schema refuses, or a setting
            the robot's model contradicts (e.g. a limit beyond the model's range).
    """
    where = config.path or "robot config"
    data = config.model_dump()
    for key, value in settings.items():
        node, parts = data, key.split(".")
        for i, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f"{where}: {'.'.join(parts[: i + 1])}: unknown key")
            if i == len(parts) - 1:
                node[part] = value
            node = node[part]
    try:
        changed = RobotConfig.model_validate({**data, "path": config.path})
    except ValidationError as exc:
        raise ConfigError(_format_validation_error(where, exc)) from None
    check_against_model(changed)  # an override may not widen a limit past the model's
    return changed


def load_settings(path: str | Path) -> dict[str, object]:
    """An overlay of settings for `override`: a YAML mapping of dotted key paths to values,
    e.g. `configs/robots/interaction.yaml`.

    Raises:
        ConfigError: the file is missing, or not a YAML mapping.
    """
    return _read_mapping(Path(path))


def _read_mapping(path: Path) -> dict:
    """The YAML mapping in `path`, read strictly (`torobo.files.read_yaml`: no duplicate
    keys, bounded size, nesting and aliases); a ConfigError naming the line of a problem."""
    raw = read_yaml(path, ConfigError)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a mapping of settings at the top level")
    return raw


def _format_validation_error(path: Path | str, exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        key = ".".join(str(p) for p in err["loc"]) or "(top level)"
        kind = err["type"]
        if kind == "extra_forbidden":
            msg = "unknown key"
        elif kind == "missing":
            msg = "missing key"
        else:
            msg = err["msg"].removeprefix("Value error, ")
            if "input" in err and kind not in ("value_error", "assertion_error"):
                msg += f" (got {quote(err['input'])})"
        lines.append(f"{path}: {key}: {msg}")
    return "\n".join(lines)
