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
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.errors import ConfigError
from torobo.hal.master_controller.codec import PacketCodec
from torobo.hal.master_controller.errors import LinkError, NotConfirmedError, PacketError
from torobo.hal.master_controller.messages import (
    CommandPacket,
    ControlMode,
    JointCommand,
    JointOrder,
    StatusPacket,
)
from torobo.hal.master_controller.protocol import UNVERIFIED
from torobo.hal.master_controller.transport import Link, LinkSpec, link_specs, open_link
from torobo.hal.plausibility import PlausibilityCheck
from torobo.hal.robot import Command, CommandMode, JointState, LifecycleState, Robot, RobotStats

_SERVO_ON = UNVERIFIED.system_modes["servo_on"]
_MODE_CODE = {ControlMode(k): v for k, v in UNVERIFIED.control_modes.items()}
_GAINS = (
    (JointOrder.KP, "kp"),
    (JointOrder.KI, "ki"),
    (JointOrder.KD, "kd"),
    (JointOrder.WINDUP_LIMIT, "i_limit"),
)

Problem = tuple[str | None, str]  # (joint or None, what happened in plain words)


class LocalDevice(Protocol):
    """Virtual controllers the backend starts on connect and stops on close."""

    links: list[Link]

    def start(self) -> None: ...

    def stop(self) -> None: ...


@dataclass
class MasterControllerStats(RobotStats):
    """RobotStats plus what the links saw, per controller (config order of
    `backend.master_controller.controllers`).

    Args:
        requests: command packets sent to every controller (ticks and lifecycle commands).
        lost: statuses that did not come in time; the controller's last values were held.
        stale: statuses echoing an older command (late), ignored.
        bad: packets that failed the length, header or CRC check.
        ahead: statuses echoing a host timestamp this host has not sent (a fault).
        resends: commands sent again for want of confirmation.
    """

    requests: int = 0
    lost: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    stale: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    bad: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    ahead: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    resends: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


class MasterControllerRobot(Robot):
    """A robot YAML's robot driven through its master controllers
    (`backend.type: master_controller`).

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
        names = self.joint_names
        self.controllers = tuple(c.name for c in mc.controllers)
        self._slots = [np.array([names.index(j) for j in c.joints]) for c in mc.controllers]
        self._codecs = [PacketCodec(len(c.joints)) for c in mc.controllers]
        self._controller_of = np.zeros(self.n_joints, dtype=np.int64)
        for c, slots in enumerate(self._slots):
            self._controller_of[slots] = c
        self._kt = config.per_joint(mc.torque_constant, names)
        self._torque_limit = config.joint_array("torque_limit")
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._lo, self._hi = limits[:, 0], limits[:, 1]
        self._period_us = round(1.0 / config.control.rate_hz / UNVERIFIED.timestamp_s)
        self.plausibility = PlausibilityCheck(config, mc.plausibility)
        m = len(self._slots)
        self.stats = MasterControllerStats(
            clamped=np.zeros(self.n_joints, dtype=np.int64),
            lost=np.zeros(m, dtype=np.int64),
            stale=np.zeros(m, dtype=np.int64),
            bad=np.zeros(m, dtype=np.int64),
            ahead=np.zeros(m, dtype=np.int64),
            resends=np.zeros(m, dtype=np.int64),
        )
        self._links: list[Link] = []
        self._specs: list[LinkSpec] = link_specs(mc)
        self._q = config.joint_array("home")
        self._dq = np.zeros(self.n_joints)
        self._tau = np.zeros(self.n_joints)
        self._clock = np.full(m, -1, dtype=np.int64)  # each controller's last clock [counts]
        self._stamp = 0  # last host timestamp sent
        self._tick_us: int | None = None  # lockstep: device time the next tick runs until
        self._pending: int | None = None  # stamp of the tick whose statuses are not in yet
        self._sent_at = 0.0
        self._missed = np.zeros(m, dtype=np.int64)
        self._bad: list[str | None] = [None] * m  # why the last packets did not decode
        self.last_status: list[StatusPacket | None] = [None] * m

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
            self._send_all([self._none()] * len(self._slots), self._next_stamp(tick=True))
            return
        super().write(command)

    def _do_connect(self) -> None:
        try:
            if self._device is not None:
                self._device.start()
                self._specs = [link.spec for link in self._device.links]
            for c, spec in enumerate(self._specs):
                codec = self._codecs[c]
                self._links.append(self._open_link(spec, codec.status_size, codec.check))
            self._exchange("answer", lambda c: self._none())
            self._exchange("servo off", lambda c: self._all(c, JointOrder.SERVO_OFF))
        except BaseException:
            self._release()
            raise

    def _do_activate(self) -> None:
        self._collect(quiet=True)
        joints = list(self.config.joints.values())
        for order, gain in _GAINS:
            values = np.array([getattr(j.pid, gain) for j in joints])
            self._exchange(order.name.lower(), lambda c, o=order, v=values: self._each(c, o, v))
        if self.force_following is not None:
            for number, values in self.force_following.items():
                self._exchange(
                    f"force-following parameter {number}",
                    lambda c, n=number, v=values: self._each(
                        c, JointOrder.ARBITRARY_PARAMETER, v, first=float(n)
                    ),
                )
        code = float(_MODE_CODE[self.mode])
        self._exchange(
            f"control mode {self.mode.value}",
            lambda c: self._all(c, JointOrder.CONTROL_MODE, (code,)),
        )
        statuses = self._exchange("servo on", lambda c: self._all(c, JointOrder.SERVO_ON))
        problems = [p for c, s in enumerate(statuses) for p in self._check(c, s, servo=True)]
        if problems:
            self._exchange("servo off", lambda c: self._all(c, JointOrder.SERVO_OFF))
            raise NotConfirmedError("activate(): " + "; ".join(p[1] for p in problems))

    def _do_deactivate(self) -> None:
        self._collect(quiet=True)
        self._send_all(
            [self._all(c, JointOrder.SERVO_OFF) for c in range(len(self._slots))],
            self._next_stamp(),
        )
        self._collect(quiet=True)

    def _do_clear_fault(self) -> None:
        self._collect(quiet=True)
        self.plausibility.reset()  # a controller that restarted counts its clock afresh
        self._exchange("error reset", lambda c: self._all(c, JointOrder.RESET))
        self._exchange("servo off", lambda c: self._all(c, JointOrder.SERVO_OFF))
        self._missed[:] = 0
        problems = self._errors_reported()
        if problems:
            raise NotConfirmedError("clear_fault(): " + "; ".join(p[1] for p in problems))

    def _do_close(self) -> None:
        self._release()

    def _do_safe_stop(self) -> None:
        """Every controller holds: position mode starts where each joint is."""
        code = float(_MODE_CODE[ControlMode.POSITION])
        packets = [self._all(c, JointOrder.CONTROL_MODE, (code,)) for c in range(len(self._slots))]
        self._pending = None
        self._send_all(packets, self._next_stamp(), quiet=True)

    def _now(self) -> float:
        return max(0, int(self._clock.max())) * UNVERIFIED.timestamp_s

    # -- I/O -------------------------------------------------------------------------------
    def _do_read(self) -> JointState:
        if self._pending is None:
            quiet = self.state is LifecycleState.FAULT
            self._send_all([self._none()] * len(self._slots), self._next_stamp(), quiet=quiet)
        problems = self._collect(quiet=self.state is LifecycleState.FAULT)
        if problems and self.state is not LifecycleState.FAULT:
            joint, reason = problems[0]
            self.raise_fault(reason, joint)
        return JointState(self._now(), self._q.copy(), self._dq.copy(), self._tau.copy())

    def _do_write(self, command: Command) -> None:
        if self._pending is not None:  # two writes without a read: collect the first
            problems = self._collect()
            if problems:
                self.raise_fault(problems[0][1], problems[0][0])
                return
        value = command.value
        if command.mode is CommandMode.TORQUE:
            lo, hi, order, scale = (
                -self._torque_limit,
                self._torque_limit,
                JointOrder.CURRENT,
                self._kt,
            )
        else:
            lo, hi, order, scale = self._lo, self._hi, JointOrder.POSITION, 1.0
        outside = (value < lo) | (value > hi)
        if outside.any():
            self.stats.clamped += outside
        reference = np.clip(value, lo, hi) / scale
        packets = [self._each(c, order, reference) for c in range(len(self._slots))]
        self._send_all(packets, self._next_stamp(tick=True))

    # -- packets ---------------------------------------------------------------------------
    def _none(self) -> tuple[JointCommand, ...]:
        return ()

    def _all(self, c: int, order: JointOrder, values=(0.0,)) -> tuple[JointCommand, ...]:
        return tuple(JointCommand(order, tuple(values)) for _ in self._slots[c])

    def _each(
        self, c: int, order: JointOrder, values: np.ndarray, first: float | None = None
    ) -> tuple[JointCommand, ...]:
        """One entry per joint of controller `c`, its value from `values` (config order);
        `first` goes before it (a parameter number)."""
        return tuple(
            JointCommand(order, (float(values[j]),) if first is None else (first, float(values[j])))
            for j in self._slots[c]
        )

    def _next_stamp(self, tick: bool = False) -> int:
        """The next host timestamp. Lockstep: a tick's stamp is the device time it runs
        until; other packets stay inside the current device period. Realtime: host clock."""
        if self._mc.pacing == "lockstep":
            base = self._tick_us if self._tick_us is not None else 0
            if tick:
                self._tick_us = base + self._period_us
                stamp = self._tick_us
            else:
                stamp = max(self._stamp + 1, base + 1)
        else:
            stamp = max(self._stamp + 1, time.monotonic_ns() // 1000)
        self._stamp = stamp
        return stamp

    def _send_all(self, joints_per_controller, stamp: int, *, quiet: bool = False) -> list[bytes]:
        """Send one packet to every controller; returns the bytes (for resends)."""
        self._pending, self._sent_at = stamp, time.perf_counter()
        self.stats.requests += 1
        sent = []
        for c, joints in enumerate(joints_per_controller):
            packet = CommandPacket(stamp, joints or tuple(JointCommand() for _ in self._slots[c]))
            data = self._codecs[c].encode_command(packet)
            sent.append(data)
            self._send(c, data, quiet)
        return sent

    def _send(self, c: int, data: bytes, quiet: bool) -> None:
        try:
            self._links[c].send(data)
        except LinkError as exc:
            if not quiet:
                raise NotConfirmedError(f"{exc}: {self._advice(c)}") from None

    def _exchange(self, what: str, joints_for: Callable[[int], tuple]) -> list[StatusPacket]:
        """A confirmed command to every controller: resent to those whose status does not
        echo it within `confirm_timeout`, up to `max_resends` times.

        Raises:
            NotConfirmedError: naming the controllers that never confirmed.
        """
        stamp = self._next_stamp()
        sent = self._send_all([joints_for(c) for c in range(len(self._slots))], stamp)
        self._pending = None
        statuses: list[StatusPacket | None] = [None] * len(self._slots)
        problems: list[Problem] = []
        for c in range(len(self._slots)):
            for attempt in range(self._mc.max_resends + 1):
                if attempt:
                    self.stats.resends[c] += 1
                    self._send(c, sent[c], quiet=False)
                deadline = time.perf_counter() + self._mc.confirm_timeout
                statuses[c] = self._receive(c, stamp, deadline, problems)
                if statuses[c] is not None:
                    break
        silent = [c for c, s in enumerate(statuses) if s is None]
        if silent:
            raise NotConfirmedError(
                "; ".join(
                    f"{self._specs[c]} did not confirm {what} after {self._mc.max_resends} "
                    f"resends ({1e3 * self._mc.confirm_timeout:g} ms each): "
                    f"{self._advice(c)}"
                    for c in silent
                )
            )
        for c, s in enumerate(statuses):
            problems += self._implausible(c, s)
        if problems:
            raise NotConfirmedError(f"{what}: " + "; ".join(p[1] for p in problems))
        for c, s in enumerate(statuses):
            self._take(c, s)
        if self._mc.pacing == "lockstep" and self._tick_us is None:
            self._tick_us = int(self._clock.max())
        return statuses

    def _receive(
        self, c: int, stamp: int, deadline: float, problems: list[Problem]
    ) -> StatusPacket | None:
        """The status of controller `c` that echoes `stamp`, or None by the deadline. One
        echoing a stamp this host has not sent yet is a problem (a second host, or a
        corrupted packet); one echoing an older stamp is stale."""
        while True:
            try:
                data = self._links[c].recv(deadline - time.perf_counter())
            except LinkError:
                return None
            if data is None:
                return None
            try:
                status = self._codecs[c].decode_status(data)
            except PacketError as exc:
                self.stats.bad[c] += 1
                self._bad[c] = str(exc)
                continue
            if status.host_timestamp == stamp:
                self._bad[c] = None
                return status
            if status.host_timestamp < stamp:
                self.stats.stale[c] += 1
            elif status.host_timestamp > self._stamp:
                self.stats.ahead[c] += 1
                problems.append(
                    (
                        self._mc.controllers[c].joints[0],
                        f"the controller {self.controllers[c]} answers host timestamp "
                        f"{status.host_timestamp}, which this host has not sent (it is at "
                        f"{self._stamp}): a second host or a corrupted packet; stop it "
                        "before clear_fault()",
                    )
                )

    def _collect(self, quiet: bool = False) -> list[Problem]:
        """Wait for every controller's status of the pending tick; what went wrong."""
        stamp, self._pending = self._pending, None
        if stamp is None:
            return []
        timeout = (
            self._mc.lockstep_timeout if self._mc.pacing == "lockstep" else self._mc.status_timeout
        )
        if quiet:
            timeout = min(timeout, self._mc.status_timeout)
        deadline = self._sent_at + timeout
        problems: list[Problem] = []
        for c in range(len(self._slots)):
            status = self._receive(c, stamp, deadline, problems)
            if status is None:
                self.stats.lost[c] += 1
                self._missed[c] += 1
                if self._missed[c] > self._mc.max_missed_status and not quiet:
                    joints = self._mc.controllers[c].joints
                    bad = f"; the last did not decode: {self._bad[c]}" if self._bad[c] else ""
                    problems.append(
                        (
                            joints[0],
                            f"no status from the controller {self._specs[c]} for "
                            f"{self._missed[c]} ticks in a row (each waited "
                            f"{1e3 * timeout:g} ms{bad}): its joints {', '.join(joints)} are "
                            f"not under control: {self._advice(c)}",
                        )
                    )
                continue
            self._missed[c] = 0
            implausible = self._implausible(c, status)
            if not quiet:
                active = self.state is LifecycleState.ACTIVE
                problems += implausible or self._check(c, status, servo=active)
            if not implausible and (quiet or not problems):
                self._take(c, status)
        return [] if quiet else problems

    def _check(self, c: int, s: StatusPacket, *, servo: bool) -> list[Problem]:
        """What is wrong in a fresh status of controller `c`, joint by joint."""
        problems: list[Problem] = []
        name = self.controllers[c]
        want = _MODE_CODE[self.mode]
        for k, js in enumerate(s.joints):
            joint = self.joint_names[self._slots[c][k]]
            if js.error_bits:
                problems.append(
                    (
                        joint,
                        f"the controller {name} reports {joint}: {describe_errors(js.error_bits)}",
                    )
                )
            elif servo and js.system_mode != _SERVO_ON:
                problems.append(
                    (
                        joint,
                        f"the controller {name} reports {joint} servo-off while the robot "
                        "is active (it restarted, or was switched off by someone else)",
                    )
                )
            elif servo and js.control_mode != want:
                problems.append(
                    (
                        joint,
                        f"the controller {name} reports {joint} in control mode "
                        f"{js.control_mode}, not {self.mode.value} ({want}) as set",
                    )
                )
        return problems

    def _implausible(self, c: int, s: StatusPacket) -> list[Problem]:
        """The first joint of a fresh status of controller `c` that the shared plausibility
        check refuses, with why (a status is taken whole or not at all)."""
        t = s.timestamp * UNVERIFIED.timestamp_s
        for k, js in enumerate(s.joints):
            j = int(self._slots[c][k])
            why = self.plausibility.check(
                j, js.position, js.velocity, js.effort, t, self.stats.requests
            )
            if why:
                joint = self.joint_names[j]
                return [
                    (
                        joint,
                        f"the status of {joint} from the controller {self.controllers[c]} {why}",
                    )
                ]
        return []

    def _take(self, c: int, s: StatusPacket) -> None:
        """A plausible status of controller `c` becomes its joints' state."""
        t = s.timestamp * UNVERIFIED.timestamp_s
        for k, js in enumerate(s.joints):
            self.plausibility.take(int(self._slots[c][k]), js.position, t, self.stats.requests)
        slots = self._slots[c]
        self._q[slots] = [j.position for j in s.joints]
        self._dq[slots] = [j.velocity for j in s.joints]
        self._tau[slots] = [j.effort for j in s.joints]
        self._clock[c] = s.timestamp
        self.last_status[c] = s

    def _errors_reported(self) -> list[Problem]:
        """Latched errors in the statuses just taken."""
        return [
            p
            for c, s in enumerate(self.last_status)
            if s is not None
            for p in self._check(c, s, servo=False)
        ]

    def _advice(self, c: int) -> str:
        spec = self._specs[c]
        if spec.transport == "serial":
            return (
                f"is the controller powered, the USB cable in and {spec.device} the right "
                f"device at {spec.baud_rate} baud (or `torobo device` running)?"
            )
        return (
            f"is the controller powered, {spec.address}:{spec.port} right and reachable (or "
            "`torobo device` running)?"
        )

    def _release(self) -> None:
        for link in self._links:
            link.close()
        self._links = []
        if self._device is not None:
            self._device.stop()


def describe_errors(bits: int) -> str:
    """The error bits of a joint in words (`UNVERIFIED.error_bits`)."""
    known = UNVERIFIED.error_bits
    words = [
        f"{known[b][1]} (error bit {b}, {known[b][0]})" if b in known else f"error bit {b}"
        for b in range(32)
        if bits >> b & 1
    ]
    return "; ".join(words)
