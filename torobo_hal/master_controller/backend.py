"""The robot over its master controllers: the HAL interface on the vendor's packets, one link
per limb-group controller (docs/master-controller.md).

One control tick (every controller at once)::

    write(u):  a command packet stamped s: current or position references  ->  status(s)
    read():    waits for status(s) of every controller (or sends an empty packet first)

Lifecycle, as the CAN backend's:

- connect(): opens the links (starts the virtual controllers first when configured), asks
  every controller for a status and switches every joint's servo off (brakes on). A joint
  with a latched error puts the robot in FAULT at once, with the error's meaning.
- activate(): sends every joint's PID gains, the control mode (current or position for
  host-side compliance; external force following and its settings for device-side), then
  servo on, and checks that every joint reports the mode and servo on.
- FAULT (the safe state): every controller is told to hold (position mode, which starts
  where the joint is); `write()` still sends an empty packet so that a lockstep controller
  lets one control period pass under the hold.
- clear_fault(): error reset and servo off on every joint, back to INACTIVE.

Commands that change a controller's state are confirmed as the vendor's client does: sent
again when no status echoes them within `confirm_timeout`, at most `max_resends` times. The
per-tick references are not: a lost status is counted and the last value held, up to
`max_missed_status` ticks in a row. What faults the robot, naming the controller, the joint
and the cause: a controller silent for longer; a status the shared plausibility check
(torobo_hal/plausibility.py, the CAN host's) refuses: a position past the limits or a jump no
speed explains, a speed or effort past its bound, a controller clock that runs backwards (a
restart) or ahead of the host's own; such a status is not taken, also in FAULT; a status
echoing a host timestamp not yet sent (a second host, or a corrupted packet); error bits a
joint reports; a joint that is not in the mode or servo state the host set (a restart, or
someone else). Packets that fail the length, header or CRC check are counted in `stats.bad`
and count as missing; statuses echoing an older stamp in `stats.stale`. No reference outside
the joint limits leaves the host: positions are clipped to `position_limits`, currents to
`torque_limit` over the torque constant (counted in `stats.clamped`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import Protocol

import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.errors import ConfigError
from torobo.hal.master_controller.activation import settings
from torobo.hal.master_controller.controller_map import ControllerMap, advice
from torobo.hal.master_controller.errors import LinkError, NotConfirmedError
from torobo.hal.master_controller.host_stamps import HostStamps
from torobo.hal.master_controller.messages import (
    ControlMode,
    JointOrder,
    StatusPacket,
)
from torobo.hal.master_controller.readings import Readings
from torobo.hal.master_controller.references import References
from torobo.hal.master_controller.stats import MasterControllerStats
from torobo.hal.master_controller.status_check import MODE_CODE, Problem, StatusCheck
from torobo.hal.master_controller.status_receiver import StatusReceiver
from torobo.hal.master_controller.tick_statuses import TickCollector
from torobo.hal.master_controller.transport import Link, LinkSpec, link_specs, open_link
from torobo.hal.plausibility import PlausibilityCheck
from torobo.hal.robot import Command, JointState, LifecycleState, Robot


class LocalDevice(Protocol):
    """Virtual controllers the backend starts on connect and stops on close."""

    links: list[Link]

    def start(self) -> None: ...

    def stop(self) -> None: ...


class MasterControllerRobot(Robot):
    """A robot YAML's robot driven through its master controllers
    (`backend.type: master_controller`).

    Built from parts with one concern each: which joints each controller owns
    (`ControllerMap`), the references clipped to the limits (`References`), the host's
    timestamps (`HostStamps`), the settings of activation (`activation.settings`), the status
    answering a packet (`StatusReceiver`), what is wrong in it (`StatusCheck`, with the
    shared `PlausibilityCheck`), a tick's statuses (`TickCollector`) and the joint state the
    plausible ones carry (`Readings`). What stays here is the lifecycle, the confirmation of
    commands and the turning of problems into faults.

    Args:
        config: the validated robot config; `backend.master_controller` gives the links.
        device: virtual controllers to start on connect and stop on close (in this process,
            `device: virtual`), None when the controllers are the robot or another process.
        open_link: connects to one controller (tests pass a wrapper that injects faults).
        force_following: device-side compliance: the settings of the controllers' force
            following by parameter number (`UNVERIFIED.parameters`), per joint in config
            order, sent at activation.
    """

    stats: MasterControllerStats

    def __init__(
        self,
        config: HalConfig,
        *,
        device: LocalDevice | None = None,
        open_link: Callable[..., Link] = open_link,
        force_following: dict[int, np.ndarray] | None = None,
    ) -> None:
        mc = config.backend.master_controller
        if mc is None:
            raise ConfigError(
                f"{config.path or 'robot config'}: backend.master_controller: section missing"
            )
        super().__init__(config.joint_names)
        self.config = config
        self._mc = mc
        self._device = device
        self._open_link = open_link
        self.force_following = force_following
        self._map = ControllerMap(config)
        self.controllers = self._map.names
        self._references = References(config)
        self._stamps = HostStamps(mc.pacing == "lockstep", config.control.rate_hz)
        self.plausibility = PlausibilityCheck(config, mc.plausibility)
        self.stats = MasterControllerStats.zeros(self.n_joints, len(self._map))
        self._receiver = StatusReceiver(self._map, self.stats, mc.max_resends, mc.confirm_timeout)
        self._check = StatusCheck(self._map, self.joint_names, self.plausibility)
        self._readings = Readings(self._map, config.joint_array("home"), self.plausibility)
        self._links: list[Link] = []
        self._specs: list[LinkSpec] = link_specs(mc)
        self._pending: int | None = None  # stamp of the tick whose statuses are not in yet
        self._sent_at = 0.0
        self._ticks = TickCollector(
            mc, self._map, self._receiver, self._check, self._readings, self.stats
        )

    @property
    def mode(self) -> ControlMode:
        """The control mode the host sets at activation: external force following for
        device-side compliance, else current or position as the loop commands (the robot
        YAML's `controller.command`; torque without one)."""
        if self._mc.compliance == "device":
            return ControlMode.EXTERNAL_FORCE_FOLLOWING
        controller = getattr(self.config, "controller", None)
        command = controller.command if controller is not None else "torque"
        return ControlMode.CURRENT if command == "torque" else ControlMode.POSITION

    @property
    def last_status(self) -> list[StatusPacket | None]:
        """Each controller's last status taken (None before its first)."""
        return self._readings.last_status

    # -- lifecycle -------------------------------------------------------------------------
    def connect(self) -> None:
        """Open the links, ask every controller, servo off (see the module docstring). A
        joint with a latched error puts the robot into FAULT."""
        super().connect()
        problems = self._errors_reported()
        if problems:
            joint, reason = problems[0]
            self.raise_fault(f"{reason}; acknowledge with clear_fault()", joint)

    def write(self, command: Command) -> None:
        """Send one command for all joints (see `Robot.write`). In FAULT an empty packet
        tells a lockstep controller that one control period passed."""
        if self.state is LifecycleState.FAULT:
            self._collect(quiet=True)
            self._send_all([()] * len(self._map), self._stamps.next(tick=True))
            return
        super().write(command)

    def _do_connect(self) -> None:
        try:
            if self._device is not None:
                self._device.start()
                self._specs = [link.spec for link in self._device.links]
            for c, spec in enumerate(self._specs):
                codec = self._map.codecs[c]
                self._links.append(self._open_link(spec, codec.status_size, codec.check))
            self._exchange("answer", lambda c: ())
            self._exchange("servo off", lambda c: self._map.all(c, JointOrder.SERVO_OFF))
        except BaseException:
            self._release()
            raise

    def _do_activate(self) -> None:
        self._collect(quiet=True)
        for what, joints_for in settings(self.config, self._map, self.mode, self.force_following):
            self._exchange(what, joints_for)
        statuses = self._exchange("servo on", lambda c: self._map.all(c, JointOrder.SERVO_ON))
        problems = [p for c, s in enumerate(statuses) for p in self._check.faults(c, s, self.mode)]
        if problems:
            self._exchange("servo off", lambda c: self._map.all(c, JointOrder.SERVO_OFF))
            raise NotConfirmedError("activate(): " + "; ".join(p[1] for p in problems))

    def _do_deactivate(self) -> None:
        self._collect(quiet=True)
        self._send_all(self._map.every(JointOrder.SERVO_OFF), self._stamps.next())
        self._collect(quiet=True)

    def _do_clear_fault(self) -> None:
        self._collect(quiet=True)
        self.plausibility.reset()  # a controller that restarted counts its clock afresh
        self._exchange("error reset", lambda c: self._map.all(c, JointOrder.RESET))
        self._exchange("servo off", lambda c: self._map.all(c, JointOrder.SERVO_OFF))
        self._ticks.reset()
        problems = self._errors_reported()
        if problems:
            raise NotConfirmedError("clear_fault(): " + "; ".join(p[1] for p in problems))

    def _do_close(self) -> None:
        self._release()

    def _do_safe_stop(self) -> None:
        """Every controller holds: position mode starts where each joint is."""
        code = float(MODE_CODE[ControlMode.POSITION])
        self._pending = None
        packets = self._map.every(JointOrder.CONTROL_MODE, (code,))
        self._send_all(packets, self._stamps.next(), quiet=True)

    def _now(self) -> float:
        return self._readings.now()

    # -- I/O -------------------------------------------------------------------------------
    def _do_read(self) -> JointState:
        if self._pending is None:
            quiet = self.state is LifecycleState.FAULT
            self._send_all([()] * len(self._map), self._stamps.next(), quiet=quiet)
        problems = self._collect(quiet=self.state is LifecycleState.FAULT)
        if problems and self.state is not LifecycleState.FAULT:
            joint, reason = problems[0]
            self.raise_fault(reason, joint)
        r = self._readings
        return JointState(self._now(), r.q.copy(), r.dq.copy(), r.tau.copy())

    def _do_write(self, command: Command) -> None:
        if self._pending is not None:  # two writes without a read: collect the first
            problems = self._collect()
            if problems:
                self.raise_fault(problems[0][1], problems[0][0])
                return
        order, reference, outside = self._references.of(command)
        if outside.any():
            self.stats.clamped += outside
        packets = [self._map.each(c, order, reference) for c in range(len(self._map))]
        self._send_all(packets, self._stamps.next(tick=True))

    # -- packets ---------------------------------------------------------------------------
    def _send_all(self, joints_per_controller, stamp: int, *, quiet: bool = False) -> list[bytes]:
        """Send one packet to every controller; returns the bytes (for resends)."""
        self._pending, self._sent_at = stamp, time.perf_counter()
        self.stats.requests += 1
        sent = [self._map.encode(c, j, stamp) for c, j in enumerate(joints_per_controller)]
        for c, data in enumerate(sent):
            self._send(c, data, quiet)
        return sent

    def _send(self, c: int, data: bytes, quiet: bool) -> None:
        try:
            self._links[c].send(data)
        except LinkError as exc:
            if not quiet:
                raise NotConfirmedError(f"{exc}: {advice(self._specs[c])}") from None

    def _exchange(self, what: str, joints_for: Callable[[int], tuple]) -> list[StatusPacket]:
        """A confirmed command to every controller: resent to those whose status does not
        echo it within `confirm_timeout`, up to `max_resends` times.

        Raises:
            NotConfirmedError: naming the controllers that never confirmed.
        """
        stamp = self._stamps.next()
        m = len(self._map)
        sent = self._send_all([joints_for(c) for c in range(m)], stamp)
        self._pending = None
        statuses: list[StatusPacket | None] = [None] * m
        problems: list[Problem] = []
        for c in range(m):
            resend = partial(self._send, c, sent[c], quiet=False)
            last = self._stamps.last
            statuses[c] = self._receiver.confirm(self._links[c], c, stamp, last, resend, problems)
        silent = [c for c, s in enumerate(statuses) if s is None]
        if silent:
            raise NotConfirmedError(
                "; ".join(
                    f"{self._specs[c]} did not confirm {what} after {self._mc.max_resends} "
                    f"resends ({1e3 * self._mc.confirm_timeout:g} ms each): "
                    f"{advice(self._specs[c])}"
                    for c in silent
                )
            )
        for c, s in enumerate(statuses):
            problems += self._check.implausible(c, s, self.stats.requests)
        if problems:
            raise NotConfirmedError(f"{what}: " + "; ".join(p[1] for p in problems))
        for c, s in enumerate(statuses):
            self._readings.take(c, s, self.stats.requests)
        self._stamps.meet(int(self._readings.clock.max()))
        return statuses

    def _collect(self, quiet: bool = False) -> list[Problem]:
        """Wait for every controller's status of the pending tick; what went wrong."""
        stamp, self._pending = self._pending, None
        if stamp is None:
            return []
        mode = self.mode if self.state is LifecycleState.ACTIVE and not quiet else None
        last = self._stamps.last
        return self._ticks.collect(
            self._links, self._specs, stamp, last, self._sent_at, quiet=quiet, mode=mode
        )

    def _errors_reported(self) -> list[Problem]:
        """Latched errors in the statuses just taken."""
        return [
            p
            for c, s in enumerate(self._readings.last_status)
            if s is not None
            for p in self._check.faults(c, s, None)
        ]

    def _release(self) -> None:
        for link in self._links:
            link.close()
        self._links = []
        if self._device is not None:
            self._device.stop()
