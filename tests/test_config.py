"""Robot YAML: the bundled config validates; every kind of bad input is refused with a message
that names the file, the key path and the problem."""

from __future__ import annotations

import re

import pytest

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal.errors import ConfigError
from torobo.schema_doc import schema_markdown
from torobo.tools.cli import main

PLANNER = ["left_arm/joint_1", "left_arm/joint_4", "right_arm/joint_1", "right_arm/joint_4"]


def test_bundled_config_is_valid():
    """The default config loads, lists all 20 joints and the paper's planner joints."""
    config = load_robot_config(DEFAULT_ROBOT)
    assert len(config.joint_names) == 20
    assert config.planner_joints == PLANNER
    assert config.planner_period_ticks == 100
    assert list(config.planner_indices) == [config.joint_names.index(j) for j in PLANNER]


def _error(path) -> str:
    with pytest.raises(ConfigError) as info:
        load_robot_config(path)
    return str(info.value)


def test_yaml_syntax_error_names_line(write_config):
    """A YAML syntax error reports the file and the line."""
    path = write_config("name: torobo\nmodel: torobo.xml\njoints: [a, b\nbackend: {}\n")
    msg = _error(path)
    assert str(path) in msg
    assert "YAML syntax error" in msg
    assert re.search(r"line \d+", msg)


def test_unknown_key(write_config, robot_yaml):
    """An unknown key is refused with its full key path."""
    robot_yaml["joints"]["left_arm/joint_1"]["stiffness"] = 3.0
    msg = _error(write_config(robot_yaml))
    assert "joints.left_arm/joint_1.stiffness: unknown key" in msg


def test_missing_key(write_config, robot_yaml):
    """A missing required key is named."""
    del robot_yaml["control"]["rate_hz"]
    assert "control.rate_hz: missing key" in _error(write_config(robot_yaml))


def test_wrong_type(write_config, robot_yaml):
    """A string where a number belongs is refused, showing what was given."""
    robot_yaml["joints"]["right_arm/joint_4"]["pid"]["kp"] = "stiff"
    msg = _error(write_config(robot_yaml))
    assert "joints.right_arm/joint_4.pid.kp: Input should be a valid number" in msg
    assert "'stiff'" in msg


def test_negative_gain_rejected(write_config, robot_yaml):
    """Gains must be non-negative."""
    robot_yaml["joints"]["right_arm/joint_4"]["pid"]["kd"] = -1.0
    assert "joints.right_arm/joint_4.pid.kd: Input should be greater than or equal to 0" in _error(
        write_config(robot_yaml)
    )


ELBOW = "joints.left_arm/joint_4"


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        (f"{ELBOW}.velocity_limit", 50.0, f"{ELBOW}.velocity_limit: Input should be less than or"),
        (f"{ELBOW}.pid.kp", 1e7, f"{ELBOW}.pid.kp: Input should be less than or equal to 100000"),
        (f"{ELBOW}.pid.kd", 1e6, f"{ELBOW}.pid.kd: Input should be less than or equal to 10000"),
        (f"{ELBOW}.pid.ki", 1e6, f"{ELBOW}.pid.ki: Input should be less than or equal to 100000"),
        (
            f"{ELBOW}.pid.i_limit",
            80.0,
            f"{ELBOW}: pid.i_limit 80.0 N m is above torque_limit 75.0 N m",
        ),
        (f"{ELBOW}.torque_limit", 5000.0, f"{ELBOW}.torque_limit: Input should be less than or"),
        (f"{ELBOW}.position_limits", [-0.05, 40.0], f"{ELBOW}.position_limits.1: Input should be"),
        ("control.rate_hz", 1e6, "control.rate_hz: Input should be less than or equal to 10000"),
        ("control.rate_hz", 1.0, "control.rate_hz: Input should be greater than or equal to 10"),
        ("sensors.torque_noise_std", 50.0, "sensors.torque_noise_std: Input should be less than"),
        ("sensors.position_resolution", 1.0, "sensors.position_resolution: Input should be less"),
        ("backend.mujoco.seed", 2**40, "backend.mujoco.seed: Input should be less than or equal"),
    ],
)
def test_values_past_their_bounds_are_refused(write_config, robot_yaml, key, value, message):
    """The HAL's sections: a joint speed, gain, torque, range, rate, noise or seed past what a
    robot (or a simulated sensor) can be is refused, naming the key and the bound."""
    *path, last = key.split(".")  # joint names hold `/`, never `.`
    node = robot_yaml
    for part in path:
        node = node[part]
    node[last] = value
    assert message in _error(write_config(robot_yaml))


def test_joint_not_in_model(write_config, robot_yaml):
    """A joint name that the MJCF does not have is refused."""
    robot_yaml["joints"]["left_arm/joint_8"] = robot_yaml["joints"]["left_arm/joint_7"]
    assert "joints.left_arm/joint_8: no joint of that name in torobo.xml" in _error(
        write_config(robot_yaml)
    )


def test_unconfigured_model_joint(write_config, robot_yaml):
    """Every actuated joint of the model must be configured (none left uncontrolled)."""
    del robot_yaml["joints"]["head/joint_2"]
    assert "the model actuates head/joint_2" in _error(write_config(robot_yaml))


def test_position_limit_outside_model_range(write_config, robot_yaml):
    """A position limit beyond the model's joint range is refused with both ranges."""
    robot_yaml["joints"]["left_arm/joint_4"]["position_limits"] = [-0.5, 2.0]
    msg = _error(write_config(robot_yaml))
    assert "joints.left_arm/joint_4.position_limits" in msg
    assert "outside the model's range [-0.0872665, 2.35619]" in msg


def test_torque_limit_above_actuator(write_config, robot_yaml):
    """A torque limit above the actuator's force range is refused."""
    robot_yaml["joints"]["left_arm/joint_5"]["torque_limit"] = 31
    assert "joints.left_arm/joint_5.torque_limit: 31.0 N m exceeds" in _error(
        write_config(robot_yaml)
    )


def test_home_outside_limits(write_config, robot_yaml):
    """The home posture must lie inside the joint's limits."""
    robot_yaml["joints"]["left_arm/joint_2"]["home"] = 0.2
    assert "home 0.2 rad is outside position_limits" in _error(write_config(robot_yaml))


def test_missing_model_file(write_config, robot_yaml):
    """A model file that does not exist is named."""
    robot_yaml["model"] = "nowhere.xml"
    msg = _error(write_config(robot_yaml))
    assert "model: model file" in msg
    assert "nowhere.xml does not exist" in msg


def test_missing_config_file(tmp_path):
    """A config path that does not exist is refused."""
    assert "no such file" in _error(tmp_path / "absent.yaml")


def test_planner_joint_unknown(write_config, robot_yaml):
    """Planner joints must be configured joints."""
    robot_yaml["planner_joints"][2] = "right_arm/elbow"
    assert "planner_joints[2]: `right_arm/elbow` is not in joints" in _error(
        write_config(robot_yaml)
    )


def test_planner_rate_must_divide_control_rate(write_config, robot_yaml):
    """The planner period must be a whole number of control ticks."""
    robot_yaml["control"]["planner_rate_hz"] = 30.0
    assert "must divide control.rate_hz" in _error(write_config(robot_yaml))


def test_control_period_must_match_timestep(write_config, robot_yaml):
    """The control period must be a whole number of physics steps."""
    robot_yaml["control"]["rate_hz"] = 1500.0
    robot_yaml["control"]["planner_rate_hz"] = 10.0
    assert "not a whole number of model timesteps" in _error(write_config(robot_yaml))


def test_per_joint_mapping_must_cover_joints(write_config, robot_yaml):
    """A per-joint gain mapping must name exactly the planner joints."""
    robot_yaml["controller"]["k_p"] = {"left_arm/joint_1": 0.01}
    assert "controller.k_p: no value for" in _error(write_config(robot_yaml))


def test_check_command_summary(capsys):
    """`torobo check` prints a summary of the bundled config and exits 0."""
    assert main(["check"]) == 0
    out = capsys.readouterr().out
    assert "ok" in out
    assert "control 1000 Hz, planner 10 Hz" in out
    assert "right_arm/joint_4" in out


def test_check_command_error_exit(write_config, robot_yaml, capsys):
    """`torobo check` on a broken config prints the error and exits non-zero."""
    del robot_yaml["name"]
    assert main(["check", str(write_config(robot_yaml))]) == 2
    assert "name: missing key" in capsys.readouterr().err


def test_schema_doc_is_current():
    """docs/robot-yaml.md is what `torobo check --schema` generates (docs match the code)."""
    doc = (DEFAULT_ROBOT.resolve().parents[2] / "docs" / "robot-yaml.md").read_text()
    assert doc == schema_markdown(), "regenerate: torobo check --schema > docs/robot-yaml.md"
