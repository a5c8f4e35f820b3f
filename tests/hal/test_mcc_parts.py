"""The master-controller host's parts, each without a link: which joints each controller
owns, the references, the host's timestamps, what activation sets, the checks of a status,
the status picked from a link's packets (a queue of packets by hand), a tick's statuses and
the joint state taken."""

from __future__ import annotations

from collections import deque

import numpy as np

from tests.mcc_tools import MCC_ROBOT
from torobo.config import load_robot_config
from torobo.hal.master_controller.activation import settings
from torobo.hal.master_controller.controller_map import ControllerMap
from torobo.hal.master_controller.host_stamps import HostStamps
from torobo.hal.master_controller.messages import (
    ControlMode,
    JointOrder,
    JointStatus,
    StatusPacket,
)
from torobo.hal.master_controller.protocol import UNVERIFIED
from torobo.hal.master_controller.readings import Readings
from torobo.hal.master_controller.references import References
from torobo.hal.master_controller.stats import MasterControllerStats
from torobo.hal.master_controller.status_check import MODE_CODE, SERVO_ON, StatusCheck
from torobo.hal.master_controller.status_receiver import StatusReceiver
from torobo.hal.master_controller.tick_statuses import TickCollector
from torobo.hal.master_controller.transport import link_specs
from torobo.hal.plausibility import PlausibilityCheck
from torobo.hal.robot import Command

CONFIG = load_robot_config(MCC_ROBOT, check_model=False)
MC = CONFIG.backend.master_controller
N = len(CONFIG.joint_names)
HOME = CONFIG.joint_array("home")


class QueuedLink:
    """Packets queued by hand, handed out by `recv` until none is left (then: silence)."""

    def __init__(self) -> None:
        self.packets: deque[bytes] = deque()
        self.sent: list[bytes] = []

    def recv(self, timeout: float) -> bytes | None:
        return self.packets.popleft() if self.packets else None

    def send(self, data: bytes) -> None:
        self.sent.append(data)


def _joint(q: float, *, error: int = 0, mode: ControlMode = ControlMode.CURRENT) -> JointStatus:
    values = [0] * len(JointStatus._fields)
    status = JointStatus(*values)
    return status._replace(
        system_mode=SERVO_ON, control_mode=MODE_CODE[mode], error_bits=error, position=q
    )


def _status(m: ControllerMap, c: int, stamp: int, clock: int, q=None, **joint) -> bytes:
    qs = HOME[m.slots[c]] if q is None else q
    joints = tuple(_joint(float(x), **joint) for x in qs)
    return m.codecs[c].encode_status(StatusPacket(clock, stamp, 0.001, joints))


def test_controller_map_owns_every_joint_once_and_encodes_packets():
    """Each joint belongs to one controller; a packet without entries carries an empty entry
    per joint and decodes back with the stamp."""
    m = ControllerMap(CONFIG)
    assert sorted(np.concatenate(m.slots).tolist()) == list(range(N))
    packet = m.codecs[0].decode_command(m.encode(0, (), 42))
    assert packet.timestamp == 42
    assert len(packet.joints) == len(m.slots[0])
    assert all(j.order is JointOrder.SERVO_OFF for j in m.every(JointOrder.SERVO_OFF)[1])


def test_references_clip_to_the_limits_and_convert_torque_to_current():
    """A torque past its limit is clipped and flagged, then divided by the torque constant."""
    refs = References(CONFIG)
    limit = CONFIG.joint_array("torque_limit")
    kt = CONFIG.per_joint(MC.torque_constant, CONFIG.joint_names)
    order, current, outside = refs.of(Command.torque(2 * limit))
    assert order is JointOrder.CURRENT
    assert outside.all()
    assert np.allclose(current, limit / kt)


def test_host_stamps_in_lockstep_follow_the_device_clock():
    """Lockstep: after meeting the device's clock, a tick's stamp is one period later, other
    stamps stay inside the period and always increase."""
    stamps = HostStamps(True, CONFIG.control.rate_hz)
    first = stamps.next()
    stamps.meet(1000)
    period = round(1.0 / CONFIG.control.rate_hz / UNVERIFIED.timestamp_s)
    assert stamps.next(tick=True) == 1000 + period
    other = stamps.next()
    assert other > 1000 + period > first
    stamps.meet(5)  # only the first meeting counts
    assert stamps.next(tick=True) == 1000 + 2 * period


def test_activation_sets_gains_then_the_mode():
    """Four gains, each force-following parameter, then the control mode, in this order."""
    m = ControllerMap(CONFIG)
    steps = settings(CONFIG, m, ControlMode.CURRENT, {7: np.ones(N)})
    assert [what for what, _ in steps] == [
        "kp",
        "ki",
        "kd",
        "windup_limit",
        "force-following parameter 7",
        "control mode current",
    ]
    assert steps[4][1](0)[0].values == (7.0, 1.0)


def _parts():
    m = ControllerMap(CONFIG)
    stats = MasterControllerStats.zeros(N, len(m))
    plausibility = PlausibilityCheck(CONFIG, MC.plausibility)
    check = StatusCheck(m, CONFIG.joint_names, plausibility)
    readings = Readings(m, HOME, plausibility)
    receiver = StatusReceiver(m, stats, max_resends=2, confirm_timeout=0.0)
    return m, stats, check, readings, receiver


def test_status_check_names_errors_servo_and_mode():
    """Error bits are named in words; an active robot wants servo-on in its control mode."""
    m, _, check, _, _ = _parts()
    decode = m.codecs[0].decode_status
    bad = decode(_status(m, 0, 1, 1, error=1))
    assert "reports" in check.faults(0, bad, None)[0][1]
    position = decode(_status(m, 0, 1, 1, mode=ControlMode.POSITION))
    assert check.faults(0, position, None) == []
    assert "control mode" in check.faults(0, position, ControlMode.CURRENT)[0][1]


def test_receiver_picks_the_echo_counts_the_rest_and_resends():
    """Stale echoes and undecodable packets are counted and passed over; an echo of a stamp
    not sent yet is a problem; without an answer the command is resent `max_resends` times."""
    m, stats, _, _, receiver = _parts()
    link = QueuedLink()
    link.packets.extend([_status(m, 0, 3, 1), b"junk", _status(m, 0, 9, 1), _status(m, 0, 5, 1)])
    problems = []
    status = receiver.receive(link, 0, 5, 5, 0.0, problems)
    assert status.host_timestamp == 5
    assert (stats.stale[0], stats.bad[0], stats.ahead[0]) == (1, 1, 1)
    assert "has not sent" in problems[0][1]
    resent = []
    assert receiver.confirm(link, 0, 6, 6, lambda: resent.append(1), problems) is None
    assert len(resent) == stats.resends[0] == 2


def test_tick_collector_holds_a_silent_controller_then_faults():
    """A controller without a status keeps its joints' values until it missed more than
    `max_missed_status` ticks; until then the others' statuses are taken, in the tick that
    faults none is."""
    m, stats, check, readings, receiver = _parts()
    ticks = TickCollector(MC, m, receiver, check, readings, stats)
    links = [QueuedLink() for _ in range(len(m))]
    specs = link_specs(MC)
    for tick in range(1, MC.max_missed_status + 2):
        for c in range(1, len(m)):
            links[c].packets.append(_status(m, c, tick, tick * 1000))
        problems = ticks.collect(links, specs, tick, tick, 0.0, quiet=False, mode=None)
        assert bool(problems) == (tick > MC.max_missed_status)
    assert f"no status from the controller {specs[0]}" in problems[0][1]
    assert stats.lost[0] == MC.max_missed_status + 1
    assert readings.clock[1] == MC.max_missed_status * 1000  # the faulting tick takes none
    assert readings.last_status[0] is None
