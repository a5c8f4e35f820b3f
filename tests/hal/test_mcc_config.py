"""The master-controller section of the robot YAML: the bundled robot, the registry, and
every input it refuses, with the message."""

from __future__ import annotations

import pytest
import yaml

from tests.mcc_tools import MCC_ROBOT
from torobo.config import load_robot_config, override
from torobo.configs import DEFAULT_ROBOT, ROBOTS_DIR
from torobo.hal.backends import make_robot
from torobo.hal.errors import ConfigError
from torobo.hal.master_controller import MasterControllerRobot


def test_bundled_mcc_robot_is_the_default_robot_on_master_controllers():
    """torobo_mcc.yaml validates and differs from torobo.yaml only in `backend`; the vendor's
    ports on loopback, three controllers of 7, 7 and 6 joints; the registry makes the host."""
    config = load_robot_config(MCC_ROBOT)
    mcc = yaml.safe_load(MCC_ROBOT.read_text())
    default = yaml.safe_load(DEFAULT_ROBOT.read_text())
    del mcc["backend"], default["backend"]
    assert mcc == default
    section = config.backend.master_controller
    assert [len(c.joints) for c in section.controllers] == [7, 7, 6]
    assert [(c.address, c.port) for c in section.controllers] == [
        ("127.0.0.1", 50000),
        ("127.0.0.1", 50010),
        ("127.0.0.1", 50020),
    ]
    assert config.backend.lockstep
    assert isinstance(make_robot(config), MasterControllerRobot)


def _with(tmp_path, change) -> str:
    raw = yaml.safe_load(MCC_ROBOT.read_text())
    raw["model"] = str(ROBOTS_DIR / "torobo.xml")
    change(raw, raw["backend"]["master_controller"])
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    with pytest.raises(ConfigError) as err:
        load_robot_config(path)
    return str(err.value)


def _drop_elbow(raw, mc):
    mc["controllers"][0]["joints"].remove("left_arm/joint_4")


def _twice(raw, mc):
    mc["controllers"][1]["joints"].append("left_arm/joint_4")


def _unknown(raw, mc):
    mc["controllers"][2]["joints"].append("tail/joint_1")


def _same_port(raw, mc):
    mc["controllers"][1]["port"] = 50000


def _same_name(raw, mc):
    mc["controllers"][1]["name"] = "left_arm"


def _serial_without_device(raw, mc):
    mc["transport"] = "serial"
    mc["controllers"][0]["device"] = ""


def _slow(raw, mc):
    raw["control"]["rate_hz"] = 50.0
    raw["control"]["planner_rate_hz"] = 10.0


def _rates(raw, mc):
    mc["device_rate_hz"] = 1500.0


def _watchdog(raw, mc):
    mc["watchdog_timeout"] = 0.001


def _virtual_elsewhere(raw, mc):
    mc["device"] = "virtual"
    mc["controllers"][0]["address"] = "192.0.2.7"


def _device_needs_position(raw, mc):
    mc["compliance"] = "device"


def _no_section(raw, mc):
    del raw["backend"]["master_controller"]


def _set(control: dict | None = None, **section):
    """A change: these `backend.master_controller` keys (and `control` keys) set."""

    def change(raw, mc):
        raw["control"].update(control or {})
        mc.update(section)

    return change


def _torque_constant_per_joint(raw, mc):
    mc["torque_constant"] = {j: 2.0 for j in raw["joints"]}
    mc["torque_constant"]["right_arm/joint_4"] = 500.0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_drop_elbow, "joint `left_arm/joint_4` is on no controller"),
        (_twice, "joint `left_arm/joint_4` is on two controllers"),
        (_unknown, "controllers[2].joints: `tail/joint_1` is not in joints"),
        (_same_port, "two controllers share a link"),
        (_same_name, "two controllers share a name"),
        (_serial_without_device, "transport serial needs a `device` per controller"),
        (_slow, "control.rate_hz: 50 Hz; the master controllers take 100 Hz-1 kHz"),
        (_rates, "device_rate_hz: 1500 Hz must be a whole multiple of control.rate_hz (1000 Hz)"),
        (_watchdog, "watchdog_timeout: 0.001 s is shorter than two control periods (0.002 s)"),
        (_virtual_elsewhere, "a virtual controller serves on loopback only (127.0.0.1 or ::1)"),
        (_device_needs_position, "device-side compliance needs controller.command: position"),
        (_no_section, "backend type `master_controller` needs a `master_controller` section"),
        (
            _set(control={"rate_hz": 100.0}, max_missed_status=10),
            "master_controller.max_missed_status: 10 ticks at control.rate_hz 100 Hz is 100 ms",
        ),
        (
            _set(max_missed_status=1000),
            "master_controller.max_missed_status: Input should be less than or equal to 50",
        ),
        (
            _set(torque_constant=-1.0),
            "master_controller.torque_constant: must be >= 0.01 (got -1.0)",
        ),
        (_set(torque_constant=0.0), "master_controller.torque_constant: must be >= 0.01"),
        (
            _set(torque_constant={"left_arm/joint_1": 1e4}),
            "master_controller.torque_constant: no value for",
        ),
        (_set(confirm_timeout=30.0), "confirm_timeout: Input should be less than or equal to 1"),
        (_set(max_resends=1000), "max_resends: Input should be less than or equal to 10"),
        (_set(watchdog_timeout=10.0), "watchdog_timeout: Input should be less than or equal to"),
        (_set(status_timeout=1.0), "status_timeout: Input should be less than or equal to 0.05"),
        (_set(device_rate_hz=1e6), "device_rate_hz: Input should be less than or equal to 10000"),
    ],
)
def test_bad_master_controller_settings_are_refused(tmp_path, change, message):
    """Each bad setting is refused naming the file, the key and the problem."""
    assert message in _with(tmp_path, change)


def test_torque_constant_mapping_is_bounded_per_joint(tmp_path):
    """A per-joint torque constant past a motor's names the joint."""
    assert (
        "master_controller.torque_constant.right_arm/joint_4: must be <= 200 (got 500.0)"
        in _with(tmp_path, _torque_constant_per_joint)
    )


def test_device_side_compliance_by_override():
    """`--set` of the compliance and the command gives device-side compliance."""
    config = override(
        load_robot_config(MCC_ROBOT),
        {"backend.master_controller.compliance": "device", "controller.command": "position"},
    )
    assert config.backend.device_compliance


def test_factory_refuses_in_process_controllers_without_their_law(tmp_path):
    """`device: virtual` with device-side compliance: make_robot cannot give the controllers
    the stack's law (the HAL does not know it) and says what to do instead."""
    from tests.mcc_tools import mcc_config
    from torobo.hal.errors import HalError

    config = mcc_config(tmp_path, compliance="device", controller={"command": "position"})
    with pytest.raises(HalError, match="run them in another process \\(`torobo device`"):
        make_robot(config)
