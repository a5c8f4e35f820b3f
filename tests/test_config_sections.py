"""The robot YAML's estimator, controller and safety sections: every refused input names the
key and the problem; `override` applies dotted settings with the same validation."""

from __future__ import annotations

import pytest

from torobo.config import load_robot_config, override
from torobo.configs import DEFAULT_ROBOT
from torobo.hal.errors import ConfigError


def _error(path) -> str:
    with pytest.raises(ConfigError) as info:
        load_robot_config(path)
    return str(info.value)


@pytest.mark.parametrize(
    ("section", "key", "value", "message"),
    [
        ("estimator", "threshold", -0.1, "estimator.threshold: must be >= 0 (got -0.1)"),
        ("controller", "k_r", -1.0, "controller.k_r: must be >= 0 (got -1.0)"),
        (
            "estimator",
            "observer_gain",
            1500.0,
            "estimator.observer_gain: 1500.0 1/s times the "
            "control period 0.001 s must be below 1 for a stable observer; lower the gain",
        ),
        ("estimator", "method", "kalman", "estimator.method: Input should be 'rnea' or 'momentum'"),
        ("estimator", "alpha", 1.0, "estimator.alpha: Input should be less than 1"),
        ("estimator", "e_max", float("inf"), "estimator.e_max: Input should be a finite number"),
        (
            "estimator",
            "acceleration_cutoff_hz",
            0.0,
            "estimator.acceleration_cutoff_hz: Input should be greater than 0",
        ),
        (
            "controller",
            "command",
            "velocity",
            "controller.command: Input should be 'torque' or 'position'",
        ),
        (
            "controller",
            "k_p",
            float("nan"),
            "controller.k_p.float: Input should be a finite number",
        ),
        (
            "safety",
            "position_margin",
            1.0,
            "safety.position_margin: 1.0 rad leaves no room "
            "inside joints.torso/joint_1.position_limits",
        ),
        (
            "safety",
            "max_target_speed",
            0.0,
            "safety.max_target_speed: Input should be greater than 0",
        ),
        (
            "safety",
            "max_tracking_error",
            -0.1,
            "safety.max_tracking_error: Input should be greater than 0",
        ),
        (
            "safety",
            "stop_hold_s",
            -1.0,
            "safety.stop_hold_s: Input should be greater than or equal to 0",
        ),
    ],
)
def test_bad_control_settings_are_refused(write_config, robot_yaml, section, key, value, message):
    """Negative deadbands and gains, unstable observer gains, unknown methods, non-finite
    values and margins wider than a joint's range are refused with the key named."""
    robot_yaml[section][key] = value
    assert message in _error(write_config(robot_yaml))


def test_negative_threshold_in_mapping_names_joint(write_config, robot_yaml):
    """A negative per-joint deadband names the joint."""
    robot_yaml["estimator"]["threshold"] = {j: 0.5 for j in robot_yaml["joints"]}
    robot_yaml["estimator"]["threshold"]["head/joint_2"] = -1.0
    msg = _error(write_config(robot_yaml))
    assert "estimator.threshold.head/joint_2: must be >= 0 (got -1.0)" in msg


def test_override_applies_and_validates():
    """Dotted overrides change exactly the named settings, keep joint order, and refuse
    unknown keys and invalid values like the YAML does."""
    config = load_robot_config(DEFAULT_ROBOT)
    changed = override(config, {"controller.k_p": 0.004, "joints.right_arm/joint_4.home": 1.0})
    assert changed.controller.k_p == 0.004
    assert changed.joints["right_arm/joint_4"].home == 1.0
    assert changed.joint_names == config.joint_names
    assert changed.path == config.path
    assert config.controller.k_p == 0.0
    with pytest.raises(ConfigError, match=r"controller\.kp: unknown key"):
        override(config, {"controller.kp": 1.0})
    with pytest.raises(ConfigError, match=r"estimator\.alpha: Input should be less than 1"):
        override(config, {"estimator.alpha": 2.0})


def test_override_cannot_widen_limits_past_the_model():
    """A --set override is checked against the MJCF like the YAML: a position or torque limit
    beyond the model's is refused, naming the key."""
    import pytest

    from torobo.config import load_robot_config, override
    from torobo.configs import DEFAULT_ROBOT
    from torobo.hal.errors import ConfigError

    config = load_robot_config(DEFAULT_ROBOT)
    with pytest.raises(ConfigError, match=r"joints\.left_arm/joint_1\.position_limits"):
        override(config, {"joints.left_arm/joint_1.position_limits": [-10.0, 10.0]})
    with pytest.raises(
        ConfigError, match=r"joints\.left_arm/joint_1\.torque_limit: 5000\.0 N m exceeds"
    ):
        override(config, {"joints.left_arm/joint_1.torque_limit": 5000.0})
