"""The virtual master controllers, spoken to packet by packet over loopback UDP as a host
would: every documented command does what docs/master-controller.md says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.mcc_tools import mcc_config
from torobo.build import build_virtual_master_controllers
from torobo.hal.master_controller.codec import PacketCodec
from torobo.hal.master_controller.messages import (
    ArmOrder,
    CommandPacket,
    ControlMode,
    JointCommand,
    JointOrder,
    StatusPacket,
)
from torobo.hal.master_controller.protocol import PARAMETERS, UNVERIFIED
from torobo.hal.master_controller.transport import open_link

MODE = UNVERIFIED.control_modes
ELBOW = 3  # left_arm/joint_4, the 4th joint of the left-arm controller


class Host:
    """A bare host on the left-arm controller: stamps advance one device period per tick."""

    def __init__(self, device) -> None:
        self.device = device
        self.codec = PacketCodec(7)
        self.link = open_link(device.links[0].spec, self.codec.status_size, self.codec.check)
        self.stamp, self.others = (
            0,
            [
                (
                    open_link(link.spec, PacketCodec(n).status_size, PacketCodec(n).check),
                    PacketCodec(n),
                )
                for link, n in zip(device.links[1:], (7, 6), strict=True)
            ],
        )

    def send(self, orders: dict[int, JointCommand], *, ticks: int = 0, arm=None) -> StatusPacket:
        """One packet (joint index -> entry), then `ticks` device periods with no command;
        the last status."""
        self.stamp += 1
        joints = tuple(orders.get(k, JointCommand()) for k in range(7))
        arm_order, arm_values = arm or (ArmOrder.NONE, (0.0,) * 4)
        status = self._exchange(CommandPacket(self.stamp, joints, arm_order, arm_values))
        for _ in range(ticks):
            status = self.tick(orders)
        return status

    def tick(self, orders=None) -> StatusPacket:
        """One device period; references in `orders` are sent again (fresh)."""
        self.stamp = (self.stamp // 1000 + 1) * 1000
        fresh = {k: o for k, o in (orders or {}).items() if o.order in REFERENCES}
        joints = tuple(fresh.get(k, JointCommand()) for k in range(7))
        for link, codec in self.others:  # the other controllers take part in lockstep
            link.send(
                codec.encode_command(CommandPacket(self.stamp, (JointCommand(),) * codec.n_joints))
            )
        status = self._exchange(CommandPacket(self.stamp, joints))
        for link, _ in self.others:
            link.recv(1.0)
        return status

    def _exchange(self, packet: CommandPacket) -> StatusPacket:
        data = self.codec.encode_command(packet)
        self.link.send(data)
        return self.codec.decode_status(self.link.recv(2.0))

    def close(self) -> None:
        self.link.close()
        for link, _ in self.others:
            link.close()


REFERENCES = (JointOrder.CURRENT, JointOrder.POSITION, JointOrder.VELOCITY)


@pytest.fixture
def host(tmp_path):
    config = mcc_config(tmp_path, watchdog_timeout=0.5)
    device = build_virtual_master_controllers(config)
    device.start()
    h = Host(device)
    yield h
    h.close()
    device.stop()


def _all(order, values=(0.0,)) -> dict[int, JointCommand]:
    return {k: JointCommand(order, values) for k in range(7)}


def _servo_on(host, mode: str) -> None:
    host.send(_all(JointOrder.CONTROL_MODE, (float(MODE[mode]),)))
    host.send(_all(JointOrder.SERVO_ON))


def test_power_up_servo_off_brakes_hold_and_released_brakes_let_go(host):
    """At power-up every joint is servo-off with the brake on: the arm stays put under
    gravity; with the brakes released the elbow falls."""
    s = host.send({}, ticks=300)
    servo_off = UNVERIFIED.system_modes["servo_off"]
    assert all(j.system_mode == servo_off for j in s.joints)
    assert s.joints[ELBOW].position == pytest.approx(1.2, abs=0.06)  # held, sagging by g/kp
    s = host.send(_all(JointOrder.BRAKE_OFF), ticks=300)
    assert s.joints[ELBOW].position < 1.0


def test_position_mode_tracks_and_the_gravity_feed_forward_removes_the_sag(host):
    """Position mode: the joint PID settles at a reference 0.2 rad away, less the gravity sag;
    the host's dynamics feed-forward (its gravity effort) removes the sag."""
    _servo_on(host, "position")
    ref = {ELBOW: JointCommand(JointOrder.POSITION, (1.0,))}
    s = host.send(ref, ticks=600)
    sag = 1.0 - s.joints[ELBOW].position
    assert 0.005 < abs(sag) < 0.06
    gravity = 350.0 * sag  # the joint's kp times the sag holds it against gravity
    host.send({ELBOW: JointCommand(JointOrder.DYNAMICS, (gravity, 0.0, 0.0, 0.0))})
    s = host.send(ref, ticks=600)
    assert abs(1.0 - s.joints[ELBOW].position) < 0.2 * abs(sag)


def test_pid_parameters_are_set_and_read_back(host):
    """kp set over the wire (per degree on the wire, N m/rad inside) reads back through a
    general register; the arbitrary parameter and the register type set do the same."""
    host.send({ELBOW: JointCommand(JointOrder.KP, (123.0,))})
    s = host.send({ELBOW: JointCommand(JointOrder.PARAMETER_READ, (float(PARAMETERS["kp"]),))})
    assert s.joints[ELBOW].general_3 == pytest.approx(123.0, rel=1e-5)
    host.send({ELBOW: JointCommand(JointOrder.ARBITRARY_PARAMETER, (1.0, 77.0))})
    s = host.send({ELBOW: JointCommand(JointOrder.GENERAL_REGISTER_TYPE, (0.0, 1.0))})
    assert s.joints[ELBOW].general_0 == pytest.approx(77.0)
    host.send({ELBOW: JointCommand(JointOrder.PARAMETER_RESTORE_ALL)})
    s = host.send({})
    assert s.joints[ELBOW].general_0 == pytest.approx(350.0)  # the YAML's kp


def test_current_mode_applies_the_torque_constant(host):
    """Current mode: the joint's torque is the torque constant (1 N m/A) times the current;
    the status reports it as the reference effort and the current."""
    _servo_on(host, "current")
    s = host.send({ELBOW: JointCommand(JointOrder.CURRENT, (2.5,))}, ticks=3)
    assert s.joints[ELBOW].ref_effort == pytest.approx(2.5)
    assert s.joints[ELBOW].current == pytest.approx(2.5)


def test_velocity_mode_moves_at_the_reference_speed(host):
    """Velocity mode: at -0.2 rad/s the elbow moves 0.1 rad in 0.5 s (once it has sagged
    under gravity after servo-on)."""
    _servo_on(host, "velocity")
    velocity = {ELBOW: JointCommand(JointOrder.VELOCITY, (-0.2,))}
    start = host.send(velocity, ticks=300).joints[ELBOW].position
    s = host.send(velocity, ticks=500)
    assert s.joints[ELBOW].position - start == pytest.approx(-0.1, abs=0.01)


@pytest.mark.integration
@pytest.mark.parametrize(
    ("order", "values"),
    [
        (JointOrder.VIA_ABS_LINEAR, (0.9, 0.5)),
        (JointOrder.VIA_ABS_TRAPEZOIDAL, (0.9, 0.5)),
        (JointOrder.VIA_REL_DOUBLE_S, (0.9, 0.5)),
        (JointOrder.VIA_REL_PVT, (0.9, 0.0, 0.5)),
        (JointOrder.VIA_ABS_PVAT, (0.9, 0.0, 0.0, 0.5)),
        (JointOrder.VIA_DOUBLE_S_POSITION, (0.9,)),
    ],
)
def test_trajectory_via_points(host, order, values):
    """A via-point appended (a resend of it is not appended twice), the trajectory started:
    the status counts it down and the joint arrives."""
    _servo_on(host, "trajectory")
    via = {ELBOW: JointCommand(order, values)}
    host.send(via)
    host.stamp -= 1
    s = host.send(via)  # the same stamp again: a resend
    assert s.joints[ELBOW].via_points_remaining == 1
    s = host.send({ELBOW: JointCommand(JointOrder.TRAJECTORY_START)}, ticks=100)
    assert s.joints[ELBOW].trajectory_status == 1  # running
    s = host.send({}, ticks=1200)
    assert s.joints[ELBOW].trajectory_status == 2  # finished
    assert s.joints[ELBOW].via_points_remaining == 0
    assert s.joints[ELBOW].position == pytest.approx(0.9, abs=0.06)


@pytest.mark.integration
def test_move_home(host):
    """Move home runs the joint back to its home posture."""
    _servo_on(host, "position")
    host.send({ELBOW: JointCommand(JointOrder.POSITION, (0.8,))}, ticks=400)
    s = host.send({ELBOW: JointCommand(JointOrder.MOVE_HOME)}, ticks=1500)
    assert s.joints[ELBOW].position == pytest.approx(1.2, abs=0.06)


def test_a_reference_outside_the_limits_latches_until_reset(host):
    """A position reference past the joint's limits latches error bit 1 and the joint holds;
    reset clears it. An unknown control mode latches bit 2."""
    _servo_on(host, "position")
    s = host.send({ELBOW: JointCommand(JointOrder.POSITION, (3.0,))}, ticks=50)
    assert s.joints[ELBOW].error_bits == 1 << 1
    assert s.joints[ELBOW].position == pytest.approx(1.2, abs=0.06)
    s = host.send({ELBOW: JointCommand(JointOrder.RESET)})
    assert s.joints[ELBOW].error_bits == 0
    s = host.send({ELBOW: JointCommand(JointOrder.CONTROL_MODE, (42.0,))})
    assert s.joints[ELBOW].error_bits == 1 << 2


def test_payload_and_effort_offset(host):
    """The payload arm orders are kept per controller; get-effort-offset zeroes the joint's
    reported effort where it is."""
    host.send({}, arm=(ArmOrder.PAYLOAD, (1.5, 0.0, 0.0, 0.05)))
    host.send({}, arm=(ArmOrder.PAYLOAD_INERTIA_DIAGONAL, (0.01, 0.01, 0.02, 0.0)))
    payload = host.device.payload("left_arm")
    assert payload["payload"] == pytest.approx((1.5, 0.0, 0.0, 0.05))
    assert payload["payload_inertia_diagonal"][:3] == pytest.approx((0.01, 0.01, 0.02))
    s = host.send({}, ticks=300)
    assert abs(s.joints[ELBOW].effort) > 1.0  # the brake holds the forearm's weight
    host.send({ELBOW: JointCommand(JointOrder.GET_EFFORT_OFFSET)})
    assert abs(host.send({}, ticks=2).joints[ELBOW].effort) < 0.3


def test_external_force_following_reports_its_excess_torque(host):
    """External force following: the joint holds its reference while nobody pushes; pushed
    with 10 N m the controller's own excess-torque estimate (register type 203) shows the push
    and, with k_p set, the joint yields in the push's direction."""
    host.send({ELBOW: JointCommand(JointOrder.ARBITRARY_PARAMETER, (1002.0, 0.004))})
    host.send({ELBOW: JointCommand(JointOrder.GENERAL_REGISTER_TYPE, (1.0, 203.0))})
    _servo_on(host, "external_force_following")
    ref = {ELBOW: JointCommand(JointOrder.POSITION, (1.2,))}
    s = host.send(ref, ticks=300)
    assert host.device.joint_modes()["left_arm/joint_4"][1] is ControlMode.EXTERNAL_FORCE_FOLLOWING
    assert abs(s.joints[ELBOW].general_1) < 0.5
    start = s.joints[ELBOW].position
    host.device.simulation.apply_joint_torque("left_arm/joint_4", 10.0)
    s = host.send(ref, ticks=300)
    assert s.joints[ELBOW].general_1 == pytest.approx(10.0, abs=1.0)
    assert s.joints[ELBOW].position - start > 0.02
    assert math.isfinite(np.float64(s.joints[ELBOW].ref_position))
