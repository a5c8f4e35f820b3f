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
            "estimator.acceleration_cutoff_hz: Input should be greater than or equal to 1",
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


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("safety.stop_hold_s", 1e9, "safety.stop_hold_s: Input should be less than or equal to 10"),
        (
            "safety.max_target_speed",
            20.0,
            "safety.max_target_speed: Input should be less than or equal to 3.14159",
        ),
        (
            "safety.max_tracking_error",
            10.0,
            "safety.max_tracking_error: Input should be less than or equal to 1.5",
        ),
        ("safety.position_margin", 0.8, "safety.position_margin: Input should be less than or"),
        ("estimator.e_max", 5000.0, "estimator.e_max: Input should be less than or equal to 1000"),
        ("estimator.threshold", 500.0, "estimator.threshold: must be <= 100 (got 500.0)"),
        ("estimator.observer_cutoff_hz", 900.0, "estimator.observer_cutoff_hz: Input should be"),
        ("controller.k_r", 1.5, "controller.k_r: must be <= 1 (got 1.5)"),
        ("controller.k_p", -0.5, "controller.k_p: must be >= -0.1 (got -0.5)"),
        ("controller.assist", 100.0, "controller.assist: must be <= 20 (got 100.0)"),
        ("controller.assist_limit", 1e6, "controller.assist_limit: must be <= 1000"),
        ("controller.damping", 1e5, "controller.damping: must be <= 10000 (got 100000.0)"),
        ("controller.resonance_damping", -1.0, "controller.resonance_damping: must be >= 0"),
        ("controller.resonance_q", 0.01, "controller.resonance_q: Input should be greater than"),
        ("controller.derivative_cutoff_hz", 1e5, "controller.derivative_cutoff_hz: Input should"),
    ],
)
def test_settings_that_switch_a_guard_off_are_refused(write_config, robot_yaml, key, value,
                                                      message):  # fmt: skip
    """Each section's bounds: a stop hold of 1e9 s (one Ctrl-C held the robot for ever), a
    20 rad/s target speed, a tracking bound wider than the joints move, a deadband or gain
    beyond any robot's; the key is named, and the bound."""
    section, name = key.split(".")
    robot_yaml[section][name] = value
    assert message in _error(write_config(robot_yaml))


def test_margin_wider_than_a_joint_is_refused(write_config, robot_yaml):
    """A margin within its bound that leaves no room inside one joint's limits names it."""
    robot_yaml["joints"]["head/joint_3"]["position_limits"] = [-0.3, 0.3]
    robot_yaml["safety"]["position_margin"] = 0.4
    assert (
        "safety.position_margin: 0.4 rad leaves no room inside "
        "joints.head/joint_3.position_limits [-0.3, 0.3]"
    ) in _error(write_config(robot_yaml))


def test_per_joint_bound_names_the_joint(write_config, robot_yaml):
    """A per-joint mapping out of its bounds names the joint."""
    planner = robot_yaml["planner_joints"]
    robot_yaml["controller"]["assist"] = {j: 6.0 for j in planner}
    robot_yaml["controller"]["assist"]["right_arm/joint_4"] = 21.0
    msg = _error(write_config(robot_yaml))
    assert "controller.assist.right_arm/joint_4: must be <= 20 (got 21.0)" in msg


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
        override(config, {"joints.left_arm/joint_1.position_limits": [-5.0, 5.0]})
    with pytest.raises(
        ConfigError, match=r"joints\.left_arm/joint_1\.torque_limit: 500\.0 N m exceeds"
    ):
        override(config, {"joints.left_arm/joint_1.torque_limit": 500.0})
