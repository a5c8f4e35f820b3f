"""The virtual master controllers' parts, each without a link or a simulation: the joints'
parameter table and registers, their drive state and orders, the torque of a period, the
order of the host's packets, the lockstep gate and the joints' statuses."""

from __future__ import annotations

import numpy as np

from tests.mcc_tools import MCC_ROBOT
from torobo.config import load_robot_config
from torobo.hal.master_controller.device_stats import DeviceStats
from torobo.hal.master_controller.drive_law import DriveLaw
from torobo.hal.master_controller.joint_drives import BIT, MODE_CODE, JointDrives
from torobo.hal.master_controller.joint_parameters import JointParameters, base_parameters
from torobo.hal.master_controller.lockstep_gate import REACH_US, LockstepGate
from torobo.hal.master_controller.messages import ControlMode, JointOrder
from torobo.hal.master_controller.packet_order import Arrival, PacketOrder
from torobo.hal.master_controller.protocol import PARAMETERS
from torobo.hal.master_controller.status_report import joint_statuses
from torobo.hal.robot import JointState

CONFIG = load_robot_config(MCC_ROBOT, check_model=False)
N = len(CONFIG.joint_names)
HOME = CONFIG.joint_array("home")
PERIOD = 1.0 / CONFIG.backend.master_controller.device_rate_hz


def _drives() -> JointDrives:
    return JointDrives(CONFIG, JointParameters(base_parameters(CONFIG)), HOME, np.zeros(N))


def _reading(q=HOME, torque=None) -> JointState:
    return JointState(0.0, q.copy(), np.zeros(N), np.zeros(N) if torque is None else torque)


def test_parameters_write_restore_and_report_in_registers():
    """A gain order writes its parameter, a restore brings the default back, a register
    reports a parameter or a measured quantity by number."""
    params = JointParameters(base_parameters(CONFIG))
    kp = params[0, "kp"]
    params.apply(0, JointOrder.KP, (kp * 2,))
    assert params[0, "kp"] == kp * 2
    params.apply(0, JointOrder.PARAMETER_RESTORE, (float(PARAMETERS["kp"]),))
    assert params[0, "kp"] == kp
    params.apply(0, JointOrder.GENERAL_REGISTER_TYPE, (1.0, float(PARAMETERS["kd"])))
    assert params.register(0, 1, {}) == params[0, "kd"]
    params.apply(0, JointOrder.PARAMETER_READ, (float(PARAMETERS["gravity_effort"]),))
    assert params.register(0, 3, {PARAMETERS["gravity_effort"]: 1.5}) == 1.5


def test_drives_servo_mode_and_errors():
    """Servo on releases the brake; an unknown mode code and a reference past the limits
    latch error bits that hold the joint until reset; the watchdog fires on a stale
    streaming reference."""
    d = _drives()
    d.apply(0, JointOrder.SERVO_ON, (0.0,), 0.0, HOME, np.zeros(N))
    assert d.servo[0]
    assert not d.brake[0]
    d.apply(0, JointOrder.CONTROL_MODE, (999.0,), 0.0, HOME, np.zeros(N))
    assert d.errors[0] == 1 << BIT["unknown_order"]
    d.apply(0, JointOrder.RESET, (0.0,), 0.0, HOME, np.zeros(N))
    assert d.errors[0] == 0
    _, hi = CONFIG.joints[CONFIG.joint_names[0]].position_limits
    d.apply(0, JointOrder.POSITION, (hi + 1.0,), 0.0, HOME, np.zeros(N))
    assert d.errors[0] == 1 << BIT["reference_range"]
    d.apply(1, JointOrder.SERVO_ON, (0.0,), 0.0, HOME, np.zeros(N))
    d.watchdog(10.0, 0.1, HOME)
    assert d.errors[1] == 1 << BIT["watchdog"]


def test_drive_law_holds_on_the_brake_and_passes_current():
    """Brake on: the damped hold to where it engaged; servo on in current mode: the torque
    constant times the reference current, clipped to the torque limit."""
    d = _drives()
    law = DriveLaw(CONFIG, PERIOD, None)
    kp = np.array([j.pid.kp for j in CONFIG.joints.values()])
    limit = CONFIG.joint_array("torque_limit")
    tau = law.torque(d, _reading(HOME + 1e-3), 0.0)
    assert np.allclose(tau, np.clip(-kp * 1e-3, -limit, limit))
    d.apply(0, JointOrder.SERVO_ON, (0.0,), 0.0, HOME, np.zeros(N))
    d.apply(0, JointOrder.CONTROL_MODE, (float(MODE_CODE[ControlMode.CURRENT]),), 0.0, HOME, HOME)
    d.apply(0, JointOrder.CURRENT, (0.5,), 0.0, HOME, np.zeros(N))
    tau = law.torque(d, _reading(), 0.0)
    kt = CONFIG.per_joint(CONFIG.backend.master_controller.torque_constant, CONFIG.joint_names)
    assert tau[0] == np.clip(kt[0] * 0.5, -limit[0], limit[0])


def test_packet_order_tells_fresh_resend_and_replay():
    """A new stamp is fresh, the same again a resend, an older one a replay; a new session
    starts afresh."""
    stats = DeviceStats(*(np.zeros(1, dtype=np.int64) for _ in range(6)))
    order = PacketOrder(1, stats)
    assert order.arrive(0, 1, 10) is Arrival.FRESH
    assert order.arrive(0, 1, 10) is Arrival.RESEND
    assert order.arrive(0, 1, 5) is Arrival.REPLAYED
    assert order.arrive(0, 2, 5) is Arrival.FRESH
    assert (stats.packets[0], stats.resends[0], stats.replayed[0]) == (2, 1, 1)
    order.bad(0)
    assert order.com_status(0) == 1
    assert order.com_status(0) == 0


def test_lockstep_gate_runs_to_the_earliest_time_asked():
    """A stamp asks for whole periods ahead (not its own period, not more than a second);
    the gate opens at the earliest time asked and answers who reached it."""
    gate = LockstepGate(1000, 0.25)
    assert gate.until(1500, 1000) is None  # within the current period
    assert gate.until(1000 + REACH_US + 1000, 1000) is None  # a host's own clock
    assert gate.until(2500, 1000) == 2000
    gate.ask(0, 2000, 2500)
    gate.ask(1, 3000, 3100)
    assert gate.deadline is not None
    assert gate.asked_by({0, 1})
    assert gate.not_asked({0, 1, 2}) == {2}
    assert gate.open() == 2000
    assert gate.reached(2000) == [(0, 2500)]
    assert gate.waiting(1)


def test_joint_statuses_report_the_drive_and_the_measurement():
    """Each joint reports its servo state and mode, the measured effort less its offset and
    the controller's communication status."""
    d = _drives()
    d.apply(0, JointOrder.GET_EFFORT_OFFSET, (0.0,), 0.0, HOME, np.full(N, 0.25))
    reading = _reading(torque=np.ones(N))
    joints = joint_statuses(d, np.arange(2), reading, np.zeros(N), np.zeros(N), 3)
    assert joints[0].effort == 0.75
    assert joints[1].effort == 1.0
    assert joints[0].com_status == 3
    assert joints[0].control_mode == MODE_CODE[ControlMode.POSITION]
