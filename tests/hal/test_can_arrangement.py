"""The `backend.can` section and the bus-load design: the bundled CAN robot validates, its load
is what docs/can.md states, and every bad arrangement is refused with a message that says what
to change."""

from __future__ import annotations

import pytest
import yaml

from tests.can_bench_tools import CAN_ROBOT, can_robot_yaml
from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal.can.bandwidth import bus_load, fd_frame_bits, fd_length, frame_time
from torobo.hal.can.codec import Codec
from torobo.hal.errors import ConfigError
from torobo.tools.cli import main


def test_bundled_can_robot_is_the_default_robot_on_can():
    """torobo_can.yaml validates and differs from torobo.yaml only in `backend`."""
    config = load_robot_config(CAN_ROBOT)
    assert config.backend.type == "can"
    can = yaml.safe_load(CAN_ROBOT.read_text())
    default = yaml.safe_load(DEFAULT_ROBOT.read_text())
    del can["backend"], default["backend"]
    assert can == default
    assert [len(b.joints) for b in config.backend.can.buses] == [6, 7, 7]


def test_check_command_on_can_robot(capsys):
    """`torobo check` passes on the CAN robot and shows every bus with its load."""
    assert main(["check", str(CAN_ROBOT)]) == 0
    out = capsys.readouterr().out
    assert "backend  can (virtual, lockstep, device virtual)" in out
    assert "bus 1 torobo_left_arm: 7 joints, 8070 frames/s, worst-case load 61.7%" in out


def test_frame_lengths_by_hand():
    """Worst-case CAN FD frame lengths: a 16-byte status is 34 nominal + 193 data-phase
    bits, 72.6 us at 1/5 Mbit/s; a 32-byte command 34 + 358 bits, 105.6 us."""
    assert fd_length(11) == 12
    assert fd_length(16) == 16
    assert fd_length(30) == 32
    assert fd_frame_bits(16) == (34, 193)
    assert fd_frame_bits(32) == (34, 358)
    assert frame_time(16, 1e6, 5e6) == pytest.approx(72.6e-6)
    assert frame_time(32, 1e6, 5e6) == pytest.approx(105.6e-6)
    with pytest.raises(ValueError, match="at most 64 bytes"):
        fd_length(65)


def test_bus_load_of_the_arrangement():
    """Per limb at 1 kHz and 1/5 Mbit/s: 7 arm joints need 61.7% of their bus, 6 torso and
    head joints 54.4%; all 20 on one bus would need 157%, on two buses of 10 84%."""
    codec = Codec()
    arm = bus_load(7, 1000, 10, 1_000_000, 5_000_000, codec)
    assert arm.load == pytest.approx(0.617062)
    assert arm.frames_per_s == 8070
    assert arm.tick_s == pytest.approx(613.8e-6)
    assert bus_load(6, 1000, 10, 1_000_000, 5_000_000, codec).load == pytest.approx(0.543996)
    assert bus_load(20, 1000, 10, 1_000_000, 5_000_000, codec).load > 1.5
    assert bus_load(10, 1000, 10, 1_000_000, 5_000_000, codec).load == pytest.approx(0.83626)


def _error(write_config, raw: dict) -> str:
    with pytest.raises(ConfigError) as info:
        load_robot_config(write_config(raw))
    return str(info.value)


def test_overloaded_bus_is_refused(write_config):
    """Two buses of 10 joints exceed the default 80% load; the message gives the load and
    what to change."""
    raw = can_robot_yaml()
    buses = raw["backend"]["can"]["buses"]
    joints = [j for b in buses for j in b["joints"]]
    raw["backend"]["can"]["buses"] = [
        {"channel": "a", "joints": joints[:10]},
        {"channel": "b", "joints": joints[10:]},
    ]
    msg = _error(write_config, raw)
    assert "backend.can.buses[0] (a): 10 joints at 1000 Hz need 83.6% of the bus" in msg
    assert "above max_bus_load 80%" in msg
    assert "add a bus, or raise data_bitrate" in msg
    raw["backend"]["can"]["data_bitrate"] = 8_000_000  # 66%: the same buses now fit
    assert load_robot_config(write_config(raw)).backend.can.data_bitrate == 8_000_000


def test_lower_load_limit_refuses_the_bundled_arrangement(write_config):
    """max_bus_load is enforced as given: at 60% the 7-joint arm buses are refused."""
    raw = can_robot_yaml()
    raw["backend"]["can"]["max_bus_load"] = 0.6
    assert "buses[1] (torobo_left_arm): 7 joints at 1000 Hz need 61.7%" in _error(write_config, raw)


def test_too_many_joints_for_one_frame(write_config):
    """A bus with more joints than a command frame has slots is refused."""
    raw = can_robot_yaml()
    buses = raw["backend"]["can"]["buses"]
    buses[1]["joints"] += buses[2]["joints"]
    del buses[2]
    raw["backend"]["can"]["max_bus_load"] = 1.0
    assert "14 joints, but a command frame carries at most 10" in _error(write_config, raw)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda c: c["buses"][0]["joints"].remove("head/joint_2"),
            "backend.can.buses: no bus for head/joint_2",
        ),
        (
            lambda c: c["buses"][1]["joints"].append("head/joint_2"),
            "backend.can.buses[1].joints: `head/joint_2` is already on buses[0]",
        ),
        (
            lambda c: c["buses"][2]["joints"].append("right_arm/joint_8"),
            "backend.can.buses[2].joints: `right_arm/joint_8` is not in joints",
        ),
        (
            lambda c: c["node_ids"].pop("left_arm/joint_3"),
            "backend.can.node_ids: no node id for left_arm/joint_3",
        ),
        (
            lambda c: c["node_ids"].update({"left_arm/joint_9": 40}),
            "backend.can.node_ids: unknown joint(s) left_arm/joint_9",
        ),
        (
            lambda c: c["node_ids"].update({"right_arm/joint_1": 11}),
            "backend.can.node_ids: id 11 is given to left_arm/joint_1 and right_arm/joint_1",
        ),
        (
            lambda c: c["node_ids"].update({"torso/joint_1": 128}),
            "backend.can.node_ids.torso/joint_1: Input should be less than or equal to 127",
        ),
        (
            lambda c: c["buses"][2].update({"channel": "torobo_left_arm"}),
            "buses: channel `torobo_left_arm` is used by two buses",
        ),
        (
            lambda c: c.update({"data_bitrate": 500_000}),
            "data_bitrate 500000 bit/s is below bitrate 1000000 bit/s",
        ),
        (
            lambda c: c.update({"watchdog_timeout": 0.0015}),
            "backend.can.watchdog_timeout 0.0015 s is shorter than two control periods",
        ),
        (
            lambda c: c.update({"interface": "socketcan"}),
            "pacing lockstep is for a simulated device (virtual, udp_loopback or udp_multicast)",
        ),
        (
            lambda c: c.update({"interface": "pcan"}),
            "backend.can.interface: Input should be 'virtual', 'socketcan', 'udp_loopback' or "
            "'udp_multicast'",
        ),
        (lambda c: c.update({"buses": []}), "backend.can.buses: List should have at least 1 item"),
        (lambda c: c.update({"max_bus_load": 1.5}), "max_bus_load: Input should be less than"),
        (
            lambda c: c["plausibility"].update({"velocity_factor": 0}),
            "plausibility.velocity_factor: Input should be greater than 0",
        ),
        (lambda c: c.update({"bus_count": 3}), "backend.can.bus_count: unknown key"),
        (
            lambda c: c.update({"max_missed_status": 10**6}),
            "backend.can.max_missed_status: Input should be less than or equal to 50",
        ),
        (
            lambda c: c.update({"status_timeout": 10.0}),
            "backend.can.status_timeout: Input should be less than or equal to 0.05",
        ),
        (
            lambda c: c.update({"watchdog_timeout": 60.0}),
            "backend.can.watchdog_timeout: Input should be less than or equal to 0.5",
        ),
        (
            lambda c: c.update({"bitrate": 10**9, "data_bitrate": 10**9}),
            "backend.can.bitrate: Input should be less than or equal to 1000000",
        ),
        (
            lambda c: c.update({"heartbeat_hz": 0.01}),
            "backend.can.heartbeat_hz: Input should be greater than or equal to 1",
        ),
        (
            lambda c: c.update({"lockstep_timeout": 1e6}),
            "backend.can.lockstep_timeout: Input should be less than or equal to 30",
        ),
        (
            lambda c: c["plausibility"].update({"torque_factor": 100.0}),
            "plausibility.torque_factor: Input should be less than or equal to 3",
        ),
    ],
)
def test_rejected_can_section(write_config, change, message):
    """Each bad `backend.can` input is refused with its key path and what is wrong."""
    raw = can_robot_yaml()
    raw["backend"]["can"].setdefault("plausibility", {})
    change(raw["backend"]["can"])
    assert message in _error(write_config, raw)


def test_missed_statuses_are_bounded_in_time(write_config):
    """max_missed_status counts ticks: at most 50 ms of them at the control rate, so 20 ticks
    pass at 1 kHz and are refused at 200 Hz, naming the time and the count allowed."""
    raw = can_robot_yaml()
    raw["backend"]["can"]["max_missed_status"] = 20
    assert load_robot_config(write_config(raw)).backend.can.max_missed_status == 20
    raw["control"]["rate_hz"] = 200.0
    raw["estimator"]["observer_gain"] = 100.0  # stable at 5 ms
    assert (
        "backend.can.max_missed_status: 20 ticks at control.rate_hz 200 Hz is 100 ms without a "
        "status, more than 50 ms; at most 10 at this rate"
    ) in _error(write_config, raw)


def test_can_backend_needs_its_section(write_config):
    """backend type `can` without a `can` section is refused."""
    raw = can_robot_yaml()
    del raw["backend"]["can"]
    assert "backend type `can` needs a `can` section" in _error(write_config, raw)


def test_backend_says_whether_it_runs_in_lockstep(write_config):
    """`backend.lockstep`: the bundled MuJoCo and CAN robots step once per write; a CAN robot
    paced in real time does not."""
    assert load_robot_config(DEFAULT_ROBOT).backend.lockstep
    assert load_robot_config(CAN_ROBOT).backend.lockstep
    raw = can_robot_yaml()
    raw["backend"]["can"]["pacing"] = "realtime"
    assert not load_robot_config(write_config(raw)).backend.lockstep


def test_device_command_refuses_configs_it_cannot_serve(capsys):
    """`torobo device` needs a CAN (or master-controller) robot another process can reach."""
    assert main(["device", str(DEFAULT_ROBOT)]) == 2
    assert "`torobo device` needs a `can` or `master_controller` robot" in capsys.readouterr().err
    assert main(["device", str(CAN_ROBOT)]) == 2
    assert "a `virtual` bus lives inside one process; use `udp_loopback`" in capsys.readouterr().err
