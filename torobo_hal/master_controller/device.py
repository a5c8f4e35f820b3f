"""The virtual master controllers: the robot's limb-group controllers (left arm, right arm,
torso with head), each on its own link (UDP or TCP port, or a pseudo-terminal for serial),
answering the packets of `protocol.py` with one MuJoCo simulation of the robot behind them.

It runs in the host's process (`backend.master_controller.device: virtual`) or in its own
(`torobo device CONFIG`). The simulation is any HAL robot that advances one device period
per `write()`; the external-force-following law is given too (`torobo.build` builds both from
the robot YAML), so this module knows neither a backend nor the control law.

Per joint, every device period (`device_rate_hz`):

- servo off: the brake holds the joint (the damped position hold below, at the posture where
  it engaged); with the brake released, no torque. Power-up: servo off, brake on.
- servo on (releases the brake), by control mode: current (torque = torque constant x
  reference current), position and velocity (the joint's PID on the reference, plus the
  gravity effort of the host's dynamics feed-forward), trajectory and online trajectory (the
  PID on the via-point trajectory), rotation fixed (holds), external force following (the
  given law: excess torque from the joint's own effort, the paper's threshold and time
  filter, the target law on the host's position reference, the limiter and the PID).
- a latched error bit (a reference outside the limits, the watchdog, an injected fault)
  holds the joint where the error came until `reset`. The watchdog: a servo-on joint in a
  streaming mode (current, position, velocity, force following) without a fresh reference for
  `watchdog_timeout` of device time.

The hold: tau = clip(kp (q_hold - q) - kd dq, +-torque_limit) with the joint's YAML gains.

Packets: each controller serves one host (transport.py: the first to send, until it has been
silent for HOST_RELEASE_S or its TCP connection closed); packets from anyone else are not read
(counted in `stats.foreign`). A packet whose timestamp repeats the last one is a resend
(answered again, not applied twice); one older than the last applied (a replay, or a second
stream) is dropped unanswered and counted in `stats.replayed`; one that fails the length or CRC
check is counted in the joint's communication status. Every packet taken is answered with one
status.

Time. `pacing: lockstep`: the simulation follows the host's timestamps: it runs until a
packet's timestamp (whole device periods), then answers; a packet that asks for no time (a
timestamp within the current period, or behind it, or more than 1 s ahead: a host stamping
with its own clock, as `torobo probe`) is answered at once. The three controllers share the
physics: it advances when each has asked, or after `lockstep_timeout / 4` of wall time with
those that did (the others keep their references). `pacing: realtime`: the physics follows
the wall clock (the Pacer), packets are answered at once with the latest state.
"""

from __future__ import annotations

import contextlib
import queue
import time
from collections.abc import Callable

import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.master_controller.controller_map import ControllerMap
from torobo.hal.master_controller.device_stats import DeviceStats
from torobo.hal.master_controller.drive_law import DriveLaw, ForceFollowing
from torobo.hal.master_controller.errors import LinkError, PacketError
from torobo.hal.master_controller.joint_drives import BIT, JointDrives
from torobo.hal.master_controller.joint_parameters import JointParameters, base_parameters
from torobo.hal.master_controller.lockstep_gate import LockstepGate
from torobo.hal.master_controller.messages import (
    ArmOrder,
    CommandPacket,
    ControlMode,
    JointOrder,
    StatusPacket,
)
from torobo.hal.master_controller.packet_order import Arrival, PacketOrder
from torobo.hal.master_controller.protocol import UNVERIFIED
from torobo.hal.master_controller.status_report import joint_statuses
from torobo.hal.master_controller.transport import Link, link_specs, serve_link
from torobo.hal.robot import Command, JointState, LifecycleState, Robot
from torobo.hal.simulated_device import READ_POLL, SimulatedDevice


class VirtualMasterControllers(SimulatedDevice):
    """The master controllers of a robot YAML's robot, simulated.

    Built from parts with one concern each: which joints each controller owns
    (`ControllerMap`, the host's), the joints' drive state and orders (`JointDrives`, with
    their `JointParameters`), the torque of a period (`DriveLaw`), the order of the host's
    packets (`PacketOrder`), the shared lockstep physics (`LockstepGate`) and the joints'
    statuses (`status_report`). What stays here is the running: links, fault injection,
    stepping the simulation, answering.

    Args:
        config: the robot config (`backend.master_controller`: controllers, links, pacing,
            device rate, watchdog, torque constants).
        simulation: makes the simulated robot, not connected, advancing one device period per
            `write()` (called on every `start()`).
        follower: makes the external-force-following law (None: the mode holds instead).
        wrap_link: wraps each served link (tests inject faults on the wire).
    """

    _reading: JointState
    stats: DeviceStats

    def __init__(
        self,
        config: HalConfig,
        simulation: Callable[[], Robot],
        follower: Callable[[], ForceFollowing] | None = None,
        *,
        wrap_link: Callable[[Link], Link] | None = None,
    ) -> None:
        mc = config.backend.master_controller
        super().__init__("virtual-mcc", mc.pacing == "realtime", 1.0 / mc.device_rate_hz)
        self.config = config
        self._mc = mc
        self._simulation = simulation
        self._make_follower = follower
        self._wrap = wrap_link or (lambda link: link)
        self._map = ControllerMap(config)
        self._period_us = round(self._period / UNVERIFIED.timestamp_s)
        m = len(self._map)
        self.stats = DeviceStats(*(np.zeros(m, dtype=np.int64) for _ in range(6)))
        self.links: list[Link] = []
        self._plant: Robot | None = None
        self._silent: set[int] = set()
        self._actions: queue.Queue = queue.Queue()  # calls from other threads, run in the loop

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints' names, config order."""
        return self.config.joint_names

    @property
    def controllers(self) -> tuple[str, ...]:
        """The controllers' names, config order."""
        return self._map.names

    # -- fault injection and inspection (thread-safe) -------------------------------------
    def restart(self, controller: str) -> None:
        """Power-cycle one controller: its joints boot servo-off with the brakes on, errors,
        references, parameters and trajectories lost, its clock from zero."""
        c = self.controllers.index(controller)
        self._actions.put(lambda: self._boot(c))
        self._inbox.put(None)

    def silence(self, controller: str) -> None:
        """One controller stops taking and answering packets (a cable pulled)."""
        self._actions.put(lambda: self._silent.add(self.controllers.index(controller)))
        self._inbox.put(None)

    def set_error(self, joint: str, bit_name: str) -> None:
        """Latch an error bit on a joint, as its drive would (e.g. `overheat`)."""
        j, bit = self.joint_names.index(joint), BIT[bit_name]
        self._actions.put(lambda: self._drives.latch(j, bit, self._reading.position[j]))
        self._inbox.put(None)

    @property
    def simulation(self) -> Robot | None:
        """The simulated robot behind the controllers while they run (tests push it)."""
        return self._plant

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self._now_us) * UNVERIFIED.timestamp_s if self._plant is not None else 0.0

    def joint_modes(self) -> dict[str, tuple[bool, ControlMode, int]]:
        """Every joint's (servo on, control mode, error bits) as the device sees them."""
        d = self._drives
        return {
            n: (bool(d.servo[j]), d.mode[j], int(d.errors[j]))
            for j, n in enumerate(self.joint_names)
        }

    def payload(self, controller: str) -> dict[str, tuple[float, ...]]:
        """The payload last set on a controller (arm orders), by what was set."""
        return dict(self._payload[self.controllers.index(controller)])

    # -- setup -----------------------------------------------------------------------------
    def _open(self) -> None:
        self._plant = self._simulation()
        self._plant.connect()
        self._plant.activate()
        r = self._reading = self._plant.read()
        self._now_us = round(r.time / UNVERIFIED.timestamp_s)
        follower = self._make_follower() if self._make_follower else None
        defaults = base_parameters(self.config)
        if follower is not None:
            defaults.update(follower.defaults())
        self._drives = JointDrives(self.config, JointParameters(defaults), r.position, r.velocity)
        self._law = DriveLaw(self.config, self._period, follower)
        m = len(self._map)
        self._boot_us = [self._now_us] * m
        self._order = PacketOrder(m, self.stats)
        self._gate = LockstepGate(self._period_us, self._mc.lockstep_timeout / 4)
        self._payload: list[dict] = [{} for _ in range(m)]
        self.links = []
        for c, spec in enumerate(link_specs(self._mc)):
            codec = self._map.codecs[c]
            self.links.append(self._wrap(serve_link(spec, codec.command_size, codec.check)))
        self._start_readers(len(self.links), self._read)

    def _close(self) -> None:
        self._stop_readers()
        for link in self.links:
            link.close()
        if self._plant is not None:
            self._plant.close()

    def _boot(self, c: int) -> None:
        """Power-up state of controller `c`'s joints."""
        q = self._reading.position
        for j in self._map.slots[c]:
            self._drives.boot(j, q[j])
        self._boot_us[c] = self._now_us
        self._order.boot(c)
        self._payload[c] = {}
        self._gate.drop(c)

    def _read(self, c: int) -> tuple[int, bytes, int] | None:
        """The served host's next packet on controller `c`'s link, with its session, for the
        inbox."""
        link = self.links[c]
        data = link.recv(READ_POLL)
        self.stats.foreign[c] = link.foreign
        return None if data is None else (c, data, link.session)

    # -- loops -----------------------------------------------------------------------------
    def _run_lockstep(self) -> None:
        while True:
            wait = (
                None
                if self._gate.deadline is None
                else max(self._gate.deadline - time.perf_counter(), 0)
            )
            if not self._serve_one(wait if wait is not None else 1.0):
                return
            if self._gate.deadline is not None and time.perf_counter() >= self._gate.deadline:
                self._advance(partial=True)

    def _handle(self, item) -> None:
        """One inbox item from a reader, or a marker."""
        while not self._actions.empty():
            self._actions.get_nowait()()
        if item is None:
            return
        c, data, session = item
        if c in self._silent:
            return
        try:
            packet = self._map.codecs[c].decode_command(data)
        except PacketError:
            self._order.bad(c)
            return
        arrival = self._order.arrive(c, session, packet.timestamp)
        if arrival is Arrival.RESEND and not self._gate.waiting(c):
            self._answer(c, packet.timestamp)
        if arrival is not Arrival.FRESH:
            return
        self._apply(c, packet)
        until = None
        if self._mc.pacing == "lockstep":
            until = self._gate.until(packet.timestamp, self._now_us)
        if until is None:
            self._answer(c, packet.timestamp)
            return
        self._gate.ask(c, until, packet.timestamp)
        if self._gate.asked_by(set(range(len(self._map))) - self._silent):
            self._advance(partial=False)

    def _advance(self, *, partial: bool) -> None:
        """Lockstep: run the physics until the earliest time asked, answer who asked."""
        until = self._gate.open()
        if until is None:
            return
        if partial:
            for c in self._gate.not_asked(set(range(len(self._map))) - self._silent):
                self.stats.partial_ticks[c] += 1
        while self._now_us < until:
            self._step()
        for c, echo in self._gate.reached(self._now_us):
            self._answer(c, echo)
        self._gate.rearm()

    def _apply(self, c: int, packet: CommandPacket) -> None:
        if packet.arm_order is not ArmOrder.NONE:
            self._payload[c][packet.arm_order.name.lower()] = packet.arm_values
        now = self._now_us * UNVERIFIED.timestamp_s
        r = self._reading
        for k, command in enumerate(packet.joints):
            if command.order is not JointOrder.NONE:
                j = int(self._map.slots[c][k])
                self._drives.apply(j, command.order, command.values, now, r.position, r.torque)

    # -- physics ---------------------------------------------------------------------------
    def _step(self) -> None:
        """One device period of the simulation under every joint's behaviour."""
        r = self._reading
        now = self._now_us * UNVERIFIED.timestamp_s
        self._drives.watchdog(now, self._mc.watchdog_timeout, r.position)
        self._plant.write(Command.torque(self._law.torque(self._drives, r, now)))
        if self._plant.state is LifecycleState.FAULT:
            for j in range(len(self.joint_names)):
                self._drives.latch(j, BIT["simulation"], r.position[j])
        self._reading = self._plant.read()
        self._now_us += self._period_us

    # -- packets out -----------------------------------------------------------------------
    def _answer(self, c: int, echo: int) -> None:
        """Controller `c` reports every joint's status, echoing the host's stamp."""
        r, d = self._reading, self._drives
        acceleration = (r.velocity - d.last_velocity) / self._period
        current = self._law.current(d.torque)
        com_status = self._order.com_status(c)
        joints = joint_statuses(d, self._map.slots[c], r, acceleration, current, com_status)
        packet = StatusPacket(self._now_us - self._boot_us[c], echo, self._period, joints)
        with contextlib.suppress(LinkError):  # a host that went away sees the silence
            self.links[c].send(self._map.codecs[c].encode_status(packet))
