"""Faults between the host and the virtual master controllers, injected on the wire or in a
controller while the robot moves: every one ends in a safe state (the robot in FAULT, the
controllers holding) with a reason that names the controller, the joint and the cause, or is
ridden out as the vendor's client does (resends, a lost or bad status held over)."""

from __future__ import annotations

import contextlib
import math
import struct
import time

import numpy as np
import pytest

from tests.can_bench_tools import private_config, run_pd
from tests.mcc_tools import FaultyLink, Script, faulty_host_links, mcc_config
from torobo.build import build_virtual_master_controllers
from torobo.hal.can import CanRobot
from torobo.hal.master_controller import MasterControllerRobot, NotConfirmedError
from torobo.hal.master_controller.codec import PacketCodec, layout
from torobo.hal.master_controller.errors import LinkError
from torobo.hal.master_controller.messages import (
    CommandPacket,
    ControlMode,
    JointCommand,
    JointOrder,
)
from torobo.hal.master_controller.protocol import STATUS_JOINT, STATUS_PREAMBLE, UNVERIFIED
from torobo.hal.master_controller.transport import open_link
from torobo.hal.plausibility import PlausibilityCheck
from torobo.hal.robot import Command, LifecycleState

ARM = PacketCodec(7)  # the left arm's packets
ELBOW = 3  # left_arm/joint_4 in its controller


def _robot(tmp_path, device_faults=None, host_faults=None, **options):
    config = mcc_config(tmp_path, **options)
    wrap = (lambda link: FaultyLink(link, device_faults)) if device_faults else None
    device = build_virtual_master_controllers(config, wrap_link=wrap)
    extra = {"open_link": faulty_host_links(host_faults)} if host_faults else {}
    return config, device, MasterControllerRobot(config, device=device, **extra)


def _flip(data: bytes) -> list[bytes]:
    return [data[:40] + bytes([data[40] ^ 0x10]) + data[41:]]


def _truncate(data: bytes) -> list[bytes]:
    return [data[:-7]]


def _held(device, controller_joints) -> bool:
    """Every joint of the list holds: position mode (the host's hold) or an error latched."""
    modes = device.joint_modes()
    return all(
        m[1] is ControlMode.POSITION or m[2] for j, m in modes.items() if j in controller_joints
    )


@pytest.mark.integration
@pytest.mark.parametrize(("fault", "word"), [(_flip, "CRC"), (_truncate, "truncated")])
def test_a_bad_status_is_held_over_and_three_in_a_row_fault(tmp_path, fault, word):
    """One status that fails the CRC or comes truncated is counted and the last values are
    held; three in a row from the right arm fault the robot naming that controller, and every
    controller holds. Load-proof: each bad status costs the lockstep timeout, 1 s, which a busy
    machine's late status does not reach (three late ones in a row would fault without the
    bad packet's words); a tick run without a late controller answers it when it comes."""
    script = Script()
    config, device, robot = _robot(tmp_path, device_faults=script, lockstep_timeout=1.0)
    robot.connect()
    robot.activate()
    script.arm()
    script.plan[("right_arm", 5)] = fault
    run_pd(robot, config, 50)
    assert robot.state is LifecycleState.ACTIVE
    assert robot.stats.bad.tolist() == [0, 1, 0]
    for n in (60, 61, 62):
        script.plan[("right_arm", n)] = fault
    run_pd(robot, config, 30)
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == "right_arm/joint_1"
    assert "no status from the controller right_arm (udp 127.0.0.1:" in robot.fault.reason
    assert "for 3 ticks in a row (each waited 1000 ms; the last did not decode: a status " in (
        robot.fault.reason
    )
    assert word in robot.fault.reason
    run_pd(robot, config, 5, stop_on_fault=False)
    assert _held(device, config.joint_names)
    robot.close()


def test_a_stale_status_is_ignored(tmp_path):
    """A status repeated from an earlier tick (a late copy) is counted as stale and the tick
    still takes the fresh one."""
    script = Script()
    config, _, robot = _robot(tmp_path, device_faults=script)
    robot.connect()
    robot.activate()
    script.arm()
    kept = {}
    script.plan[("left_arm", 3)] = lambda d: (kept.setdefault("old", d), [d])[1]
    script.plan[("left_arm", 8)] = lambda d: [kept["old"], d]
    run_pd(robot, config, 20)
    assert robot.state is LifecycleState.ACTIVE
    assert robot.stats.stale.tolist() == [1, 0, 0]
    robot.close()


def test_a_lost_command_is_resent_until_confirmed(tmp_path):
    """The servo-on packet to the torso lost twice: the host resends it after the confirm
    timeout, as the vendor's client does, and the robot activates. Load-proof: the confirm
    timeout (250 ms) is one that a status which does come does not exceed on a busy machine,
    so that only the lost packets are resent."""
    script = Script()
    _, device, robot = _robot(tmp_path, host_faults=script, confirm_timeout=0.25)
    robot.connect()
    script.arm()
    # activation: 4 gain packets, the control mode, then servo on (the 6th packet)
    script.plan[("torso_head", 5)] = lambda d: []
    script.plan[("torso_head", 6)] = lambda d: []
    robot.activate()
    assert robot.stats.resends.tolist() == [0, 0, 2]
    assert all(servo for servo, _, _ in device.joint_modes().values())
    robot.close()


def test_a_command_never_confirmed_gives_up_after_five_resends(tmp_path):
    """Every servo-on packet to the torso lost: after five resends activate() raises naming
    the controller and its link, and the robot stays inactive. Load-proof: the controllers
    that get the packet confirm within the confirm timeout also on a busy machine (250 ms; a
    thread there may wait tens of ms for a core, which 20 ms did not allow for)."""
    script = Script()
    _, _, robot = _robot(tmp_path, host_faults=script, confirm_timeout=0.25)
    robot.connect()
    script.arm()
    for n in range(5, 11):
        script.plan[("torso_head", n)] = lambda d: []
    with pytest.raises(NotConfirmedError) as err:
        robot.activate()
    assert "torso_head (udp 127.0.0.1:" in str(err.value)
    assert "did not confirm servo on after 5 resends (250 ms each)" in str(err.value)
    assert robot.state is LifecycleState.INACTIVE
    assert robot.stats.resends.tolist() == [0, 0, 5]
    robot.close()


def test_an_error_bit_set_by_a_drive_faults_naming_joint_and_cause(tmp_path):
    """The right elbow's drive reports over temperature: the robot faults naming the
    controller, the joint and the bit's meaning; the joint holds where it was; clear_fault()
    resets the bit and the robot activates again."""
    config, device, robot = _robot(tmp_path)
    robot.connect()
    robot.activate()
    run_pd(robot, config, 100)
    device.set_error("right_arm/joint_4", "overheat")
    run_pd(robot, config, 10)
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == "right_arm/joint_4"
    assert robot.fault.reason == (
        "the controller right_arm reports right_arm/joint_4: its motor is over temperature "
        "(error bit 3, overheat)"
    )
    q = robot.read().position[16]
    run_pd(robot, config, 200, stop_on_fault=False)
    assert abs(robot.read().position[16] - q) < 0.06  # held (sags by g/kp at most)
    assert _held(device, config.joint_names)
    robot.clear_fault()  # error reset on every joint, servo off
    assert device.joint_modes()["right_arm/joint_4"][2] == 0
    robot.activate()
    run_pd(robot, config, 20)
    assert robot.state is LifecycleState.ACTIVE
    robot.close()


def test_a_restarted_controller_faults_the_robot(tmp_path):
    """The left-arm controller power-cycles while the robot moves: its clock starts again,
    its joints are servo-off; the robot faults naming it, and clear_fault() then activate()
    resume."""
    config, device, robot = _robot(tmp_path)
    robot.connect()
    robot.activate()
    run_pd(robot, config, 100)
    device.restart("left_arm")
    run_pd(robot, config, 10)
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == "left_arm/joint_1"
    reason = robot.fault.reason
    assert reason.startswith("the status of left_arm/joint_1 from the controller left_arm is ")
    assert reason.endswith(
        " s older than its previous one (device time went backwards): a corrupted frame or a "
        "restarted device"
    )
    robot.clear_fault()
    robot.activate()
    run_pd(robot, config, 50)
    assert robot.state is LifecycleState.ACTIVE
    robot.close()


@pytest.mark.integration
def test_one_of_three_controllers_goes_silent(tmp_path):
    """The torso controller stops answering (its cable pulled): after three missed ticks the
    robot faults naming it and its joints; the arms hold under their controllers and the
    torso's joints hold on their watchdog. Load-proof: each silent tick waits the lockstep
    timeout, 1 s, which the arms' statuses do not reach on a busy machine."""
    config, device, robot = _robot(tmp_path, lockstep_timeout=1.0)
    robot.connect()
    robot.activate()
    run_pd(robot, config, 100)
    device.silence("torso_head")
    run_pd(robot, config, 10)
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == "torso/joint_1"
    assert "no status from the controller torso_head (udp 127.0.0.1:" in robot.fault.reason
    assert "its joints torso/joint_1, torso/joint_2" in robot.fault.reason
    run_pd(robot, config, 60, stop_on_fault=False)
    modes = device.joint_modes()
    torso = [j for j in config.joint_names if j.startswith(("torso", "head"))]
    assert all(modes[j][2] == 1 for j in torso)  # error bit 0: the watchdog
    assert _held(device, config.joint_names)
    robot.close()


def test_the_realtime_watchdog_holds_when_the_host_stops(tmp_path):
    """Real time: the host holds the posture through the controllers' position loops (a
    host-side torque PD is not stable with a real-time round trip, docs/can.md), then stops
    sending; every joint of every controller latches the watchdog bit and holds where it was.
    Load-proof: the confirmation timeout is one a busy machine does not exceed (the vendor's
    100 ms is for a real-time host); statuses later than the schema's longest status timeout
    (50 ms) are only counted, as the 20 ticks sent cannot miss more than max_missed_status (20)
    in a row; the hold is waited for as an event (the 30 s only bound a hang), and a host
    starved past the watchdog while it still sent meets the same hold at the same posture."""
    config, device, robot = _robot(
        tmp_path,
        pacing="realtime",
        watchdog_timeout=0.05,
        status_timeout=0.05,
        max_missed_status=20,
        confirm_timeout=1.0,
        controller={"command": "position"},
    )
    robot.connect()
    robot.activate()
    home = Command.position(config.joint_array("home"))
    for _ in range(20):
        robot.read()
        robot.write(home)
        time.sleep(0.002)
    q = robot.read().position
    quiet = time.perf_counter()
    while not all(m[2] == 1 for m in device.joint_modes().values()):
        assert time.perf_counter() - quiet < 30, f"no watchdog hold: {device.joint_modes()}"
        time.sleep(0.01)
    robot.deactivate()
    assert np.abs(robot.read().position - q).max() < 0.1  # held, sagging by g/kp (0.07 rad)
    robot.close()


def _on_the_wire(field: str, delta: float, k: int = ELBOW):
    """A change of one joint's status field as the wire carries it (degrees for angles), the
    CRC made to match: what a corrupted or forged packet looks like to the host."""
    order = UNVERIFIED.byte_order
    names = [f.name for f in STATUS_JOINT]
    at = struct.calcsize(order + layout(STATUS_PREAMBLE) + layout(STATUS_JOINT) * k)
    at += struct.calcsize(order + layout(STATUS_JOINT[: names.index(field)]))

    def change(data: bytes) -> list[bytes]:
        body = bytearray(data[:-2])
        (value,) = struct.unpack_from(order + "f", body, at)
        struct.pack_into(order + "f", body, at, value + delta)
        return [bytes(body) + struct.pack(order + "H", ARM.crc(bytes(body)))]

    return change


def _decoded(change):
    """A change of the decoded status packet (SI), encoded again."""
    return lambda data: [ARM.encode_status(change(ARM.decode_status(data)))]


def _joint(k: int, **values):
    def change(s):
        joints = list(s.joints)
        joints[k] = joints[k]._replace(**values)
        return s._replace(joints=tuple(joints))

    return _decoded(change)


@pytest.mark.parametrize(
    ("fault", "joint", "message"),
    [
        (
            _on_the_wire("position", 30.0),
            "left_arm/joint_4",
            "the status of left_arm/joint_4 from the controller left_arm jumps by 0.52",  # rad
        ),
        (
            _joint(ELBOW, position=3.0),
            "left_arm/joint_4",
            "the status of left_arm/joint_4 from the controller left_arm reports position 3.0000 "
            "rad, more than 0.1 rad outside its limits [-0.0872665, 2.35619] rad",
        ),
        (
            _joint(ELBOW, velocity=-12.0),
            "left_arm/joint_4",
            "the status of left_arm/joint_4 from the controller left_arm reports velocity "
            "-12.000 rad/s, beyond the plausible 10 rad/s: a corrupted frame or a runaway joint",
        ),
        (
            _joint(ELBOW, effort=500.0),
            "left_arm/joint_4",
            "the status of left_arm/joint_4 from the controller left_arm reports torque 500.00 "
            "N m, beyond the plausible 90 N m: a corrupted frame or a torque sensor fault",
        ),
        (
            _decoded(lambda s: s._replace(timestamp=s.timestamp + 3_000_000_000)),
            "left_arm/joint_1",
            "the status of left_arm/joint_1 from the controller left_arm claims 3000.1",
        ),
        (
            _decoded(lambda s: s._replace(timestamp=s.timestamp - 50_000)),
            "left_arm/joint_1",
            "the status of left_arm/joint_1 from the controller left_arm is 0.049 s older than "
            "its previous one (device time went backwards)",
        ),
    ],
    ids=[
        "position 30 deg",
        "position outside",
        "velocity",
        "effort 500 N m",
        "clock +3000 s",
        "clock backwards",
    ],
)
def test_an_implausible_status_faults_at_once_and_the_arm_holds(tmp_path, fault, joint, message):
    """The probes: one status of the left arm with a position 30 degrees off on the wire (or
    past the limits), a speed past 4 x velocity_limit, an effort of 500 N m, the clock 3000 s
    ahead or 50 ms back. The robot faults at that tick naming the controller and the joint;
    the value is not passed on, and under a saturated torque command afterwards every joint
    holds."""
    script = Script()
    config, device, robot = _robot(tmp_path, device_faults=script)
    robot.connect()
    robot.activate()
    script.arm()
    script.plan[("left_arm", 120)] = fault
    q = run_pd(robot, config, 200)
    assert len(q) == 121
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.joint == joint
    assert message in robot.fault.reason
    elbow = config.joint_names.index("left_arm/joint_4")
    assert abs(q[-1][elbow] - q[-2][elbow]) < 0.01
    saturated = Command.torque(config.joint_array("torque_limit"))
    for _ in range(200):
        robot.read()
        robot.write(saturated)
    assert np.abs(robot.read().position - q[-1]).max() < 0.06  # held (sags by g/kp at most)
    assert _held(device, config.joint_names)
    robot.close()


def test_a_status_answering_a_stamp_never_sent_faults(tmp_path):
    """A status of the left arm echoing a host timestamp ahead of the last this host sent
    (a second host's answer, or a corrupted packet), beside the right one: FAULT at that
    tick naming the controller; every controller holds."""
    script = Script()
    config, device, robot = _robot(tmp_path, device_faults=script)
    robot.connect()
    robot.activate()
    script.arm()
    forged = _decoded(lambda s: s._replace(host_timestamp=s.host_timestamp + 7))
    script.plan[("left_arm", 80)] = lambda data: [*forged(data), data]
    q = run_pd(robot, config, 200)
    assert len(q) == 81
    assert robot.fault.joint == "left_arm/joint_1"
    assert robot.fault.reason.startswith("the controller left_arm answers host timestamp ")
    assert "which this host has not sent (it is at " in robot.fault.reason
    assert "a second host or a corrupted packet" in robot.fault.reason
    assert robot.stats.ahead.tolist() == [1, 0, 0]
    run_pd(robot, config, 5, stop_on_fault=False)
    assert _held(device, config.joint_names)
    robot.close()


@pytest.mark.parametrize("transport", ["udp", "tcp"])
def test_a_second_sender_is_ignored_and_the_arm_keeps_holding(tmp_path, transport):
    """A second local sender on the left arm's port sends current references of 50 A to
    every joint each tick, between the host's packet to the left arm and the others (so that,
    taken, they would drive that tick's physics). The controller serves the host only: it
    counts the other's packets (UDP) or refuses its connection (TCP); the arm moves as it does
    undisturbed and the robot stays active."""
    config, device, robot = _robot(tmp_path, transport=transport)
    _, _, undisturbed = _robot(tmp_path, transport=transport)
    undisturbed.connect()
    undisturbed.activate()
    expected = run_pd(undisturbed, config, 150)[100:]
    undisturbed.close()
    kick = ARM.encode_command(
        CommandPacket(10**12, tuple(JointCommand(JointOrder.CURRENT, (50.0,)) for _ in range(7)))
    )
    robot.connect()
    robot.activate()
    run_pd(robot, config, 100)
    other = open_link(device.links[0].spec, ARM.status_size, ARM.check)
    sent = 0

    def attack(name: str, data: bytes) -> list[bytes]:
        nonlocal sent
        if name == "right_arm":  # the host's packet to the left arm is out
            with contextlib.suppress(LinkError):  # TCP: the controller closed the connection
                other.send(kick)
                sent += 1
        return [data]

    robot._links = [FaultyLink(link, attack) for link in robot._links]
    q = run_pd(robot, config, 50)
    robot._links = [link._inner for link in robot._links]
    run_pd(robot, config, 2)  # a packet of the host answered: every other's was read before
    other.close()
    assert robot.state is LifecycleState.ACTIVE
    assert sent >= 1
    assert device.stats.foreign.tolist() == [sent if transport == "udp" else 1, 0, 0]
    assert np.abs(q - expected).max() < 1e-3  # the undisturbed motion
    robot.close()


def test_a_replayed_packet_is_ignored(tmp_path):
    """An old packet of the host sent again on its own link (a replay) after a newer one: the
    controller drops it unanswered and counts it; the robot runs on."""
    script = Script()
    config, device, robot = _robot(tmp_path, host_faults=script)
    robot.connect()
    robot.activate()
    script.arm()
    kept = {}
    script.plan[("left_arm", 10)] = lambda d: (kept.setdefault("old", d), [d])[1]
    script.plan[("left_arm", 60)] = lambda d: [d, kept["old"]]
    run_pd(robot, config, 100)
    assert robot.state is LifecycleState.ACTIVE
    assert device.stats.replayed.tolist() == [1, 0, 0]
    assert robot.stats.stale.tolist() == [0, 0, 0]  # not answered
    robot.close()


def test_both_wire_hosts_use_the_one_plausibility_check(tmp_path):
    """The CAN host and the master-controller host check every status with the same class
    and the same default bounds: the same 30 degree glitch is refused in the same words."""
    hosts = (MasterControllerRobot(mcc_config(tmp_path)), CanRobot(private_config(tmp_path)))
    assert {type(h.plausibility) for h in hosts} == {PlausibilityCheck}
    words = []
    for host in hosts:
        j = host.joint_names.index("left_arm/joint_4")
        host.plausibility.take(j, 1.2, 0.0, 0)
        words.append(host.plausibility.check(j, 1.2 + math.radians(30), 0.0, 0.0, 0.001, 1))
    assert words[0] == words[1]
    assert words[0].startswith("jumps by 0.5236 rad in 1 ms (more than 0.0200 rad at 10 rad/s)")
