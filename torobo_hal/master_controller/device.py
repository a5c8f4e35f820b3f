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
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.master_controller.codec import PacketCodec
from torobo.hal.master_controller.errors import LinkError, PacketError
from torobo.hal.master_controller.messages import (
    ArmOrder,
    CommandPacket,
    ControlMode,
    JointOrder,
    JointStatus,
    StatusPacket,
)
from torobo.hal.master_controller.protocol import PARAMETERS, UNVERIFIED
from torobo.hal.master_controller.trajectory import RUNNING, Trajectory, Via
from torobo.hal.master_controller.transport import Link, link_specs, serve_link
from torobo.hal.robot import Command, JointState, LifecycleState, Robot
from torobo.hal.simulated_device import READ_POLL, SimulatedDevice

STREAMING = (
    ControlMode.CURRENT,
    ControlMode.POSITION,
    ControlMode.VELOCITY,
    ControlMode.EXTERNAL_FORCE_FOLLOWING,
)
_MODE_CODE = {ControlMode(k): v for k, v in UNVERIFIED.control_modes.items()}
_MODE_OF_CODE = {v: k for k, v in _MODE_CODE.items()}
_SERVO = UNVERIFIED.system_modes
_BIT = {name: bit for bit, (name, _) in UNVERIFIED.error_bits.items()}
_P = PARAMETERS
_VIA = {
    JointOrder.VIA_ABS_LINEAR: ("linear", True),
    JointOrder.VIA_ABS_TRAPEZOIDAL: ("trapezoidal", True),
    JointOrder.VIA_ABS_DOUBLE_S: ("double_s", True),
    JointOrder.VIA_ABS_PVT: ("pvt", True),
    JointOrder.VIA_ABS_PVAT: ("pvat", True),
    JointOrder.VIA_REL_LINEAR: ("linear", False),
    JointOrder.VIA_REL_TRAPEZOIDAL: ("trapezoidal", False),
    JointOrder.VIA_REL_DOUBLE_S: ("double_s", False),
    JointOrder.VIA_REL_PVT: ("pvt", False),
    JointOrder.VIA_REL_PVAT: ("pvat", False),
}
_REFERENCES = (
    JointOrder.CURRENT,
    JointOrder.POSITION,
    JointOrder.VELOCITY,
    JointOrder.POSITION_VELOCITY,
    JointOrder.POSITION_VELOCITY_ACCELERATION,
)
TEMPERATURE = 30.0  # degC: the virtual motors stay at room temperature
LOCKSTEP_REACH_US = round(1.0 / UNVERIFIED.timestamp_s)  # a stamp further ahead asks no time


class ForceFollowing(Protocol):
    """The law of the external-force-following mode over all joints (config order)."""

    def defaults(self) -> dict[int, np.ndarray]:
        """Its settings by parameter number (`UNVERIFIED.parameters`), per joint."""

    def reset(self, q: np.ndarray, settings: Mapping[int, np.ndarray]) -> None:
        """Start afresh at position `q` [rad] with the settings (and PID gains, parameter
        numbers 1-4) by number, per joint."""

    def step(
        self, q: np.ndarray, dq: np.ndarray, effort: np.ndarray, reference: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One device period: (torque [N m], target [rad], excess torque [N m]) from the
        measured state and effort and the host's position references [rad]."""


@dataclass
class DeviceStats:
    """What each controller saw.

    Args:
        packets: command packets taken (and answered).
        resends: packets repeating the last timestamp (answered again, not applied).
        replayed: packets with a timestamp older than the last applied, dropped.
        foreign: packets (UDP) and connections (TCP) from a host other than the one served.
        bad: packets failing the length, header or CRC check, dropped.
        partial_ticks: lockstep: periods run without this controller's packet.
        overruns: realtime: device periods the simulation fell behind the wall clock.
    """

    packets: np.ndarray
    resends: np.ndarray
    replayed: np.ndarray
    foreign: np.ndarray
    bad: np.ndarray
    partial_ticks: np.ndarray
    overruns: int = 0


class VirtualMasterControllers(SimulatedDevice):
    """The master controllers of a robot YAML's robot, simulated.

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
        names = config.joint_names
        self.joint_names = names
        self.controllers = tuple(c.name for c in mc.controllers)
        self._slots = [np.array([names.index(j) for j in c.joints]) for c in mc.controllers]
        self._codecs = [PacketCodec(len(c.joints)) for c in mc.controllers]
        self._period_us = round(self._period / UNVERIFIED.timestamp_s)
        n = len(names)
        self._kt = config.per_joint(mc.torque_constant, names)
        self._torque_limit = config.joint_array("torque_limit")
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._lo, self._hi = limits[:, 0], limits[:, 1]
        self._home = config.joint_array("home")
        self._hold_kp = np.array([j.pid.kp for j in config.joints.values()])
        self._hold_kd = np.array([j.pid.kd for j in config.joints.values()])
        pid = [j.pid for j in config.joints.values()]
        self._base_params = {
            _P["kp"]: np.array([g.kp for g in pid]),
            _P["ki"]: np.array([g.ki for g in pid]),
            _P["kd"]: np.array([g.kd for g in pid]),
            _P["windup_limit"]: np.array([g.i_limit for g in pid]),
            _P["velocity_override"]: np.ones(n),
            _P["max_velocity"]: config.joint_array("velocity_limit"),
            _P["max_acceleration"]: np.full(n, 10.0),
            _P["max_jerk"]: np.full(n, 100.0),
        }
        self.stats = DeviceStats(*(np.zeros(len(self._slots), dtype=np.int64) for _ in range(6)))
        self.links: list[Link] = []
        self._plant: Robot | None = None
        self._follower: ForceFollowing | None = None
        self._silent: set[int] = set()
        self._actions: queue.Queue = queue.Queue()  # calls from other threads, run in the loop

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
        j, bit = self.joint_names.index(joint), _BIT[bit_name]
        self._actions.put(lambda: self._latch(j, bit))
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
        return {
            n: (bool(self._servo[j]), self._mode[j], int(self._errors[j]))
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
        self._reading = self._plant.read()
        self._now_us = round(self._reading.time / UNVERIFIED.timestamp_s)
        self._follower = self._make_follower() if self._make_follower else None
        n = len(self.joint_names)
        self._defaults = dict(self._base_params)
        if self._follower is not None:
            self._defaults.update(self._follower.defaults())
        self._servo = np.zeros(n, dtype=bool)
        self._brake = np.ones(n, dtype=bool)
        self._errors = np.zeros(n, dtype=np.int64)
        self._mode = [ControlMode.POSITION] * n
        self._hold_at = self._reading.position.copy()
        self._ref = np.zeros((5, n))  # rows: current [A], position, velocity, acceleration, effort
        self._dynamics = np.zeros((4, n))  # gravity, reference dynamics, current dynamics, inertia
        self._integral = np.zeros(n)
        self._fresh_at = np.zeros(n)
        self._offset = np.zeros(n)
        self._registers = [[0, 0, 0, 0] for _ in range(n)]
        self._params = [{k: float(v[j]) for k, v in self._defaults.items()} for j in range(n)]
        self._trajectory = [Trajectory() for _ in range(n)]
        self._target = self._reading.position.copy()
        self._torque = np.zeros(n)
        self._excess = np.zeros(n)
        self._follow_fresh = True
        self._last_velocity = self._reading.velocity.copy()
        m = len(self._slots)
        self._boot_us = [self._now_us] * m
        self._last_ts: list[int | None] = [None] * m  # of the last packet applied
        self._session = [0] * m  # the link's session of that packet
        self._bad_since = np.zeros(m, dtype=np.int64)
        self._wants: dict[int, tuple[int, int]] = {}  # lockstep: controller -> (until, echo)
        self._deadline: float | None = None
        self._payload: list[dict] = [{} for _ in range(m)]
        self.links = []
        for c, spec in enumerate(link_specs(self._mc)):
            codec = self._codecs[c]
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
        for j in self._slots[c]:
            self._servo[j], self._brake[j], self._errors[j] = False, True, 0
            self._mode[j], self._hold_at[j] = ControlMode.POSITION, q[j]
            self._ref[:, j], self._dynamics[:, j], self._offset[j] = 0.0, 0.0, 0.0
            self._params[j] = {k: float(v[j]) for k, v in self._defaults.items()}
            self._registers[j] = [0, 0, 0, 0]
            self._trajectory[j] = Trajectory()
        self._boot_us[c], self._last_ts[c] = self._now_us, None
        self._payload[c] = {}
        self._wants.pop(c, None)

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
            wait = None if self._deadline is None else max(self._deadline - time.perf_counter(), 0)
            if not self._serve_one(wait if wait is not None else 1.0):
                return
            if self._deadline is not None and time.perf_counter() >= self._deadline:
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
        codec = self._codecs[c]
        try:
            packet = codec.decode_command(data)
        except PacketError:
            self.stats.bad[c] += 1
            self._bad_since[c] += 1
            return
        if session != self._session[c]:  # a new host: its stamps start afresh
            self._session[c], self._last_ts[c] = session, None
        if packet.timestamp == self._last_ts[c]:
            self.stats.resends[c] += 1
            if c not in self._wants:
                self._answer(c, packet.timestamp)
            return
        if self._last_ts[c] is not None and packet.timestamp < self._last_ts[c]:
            self.stats.replayed[c] += 1
            return
        self._last_ts[c] = packet.timestamp
        self.stats.packets[c] += 1
        self._apply(c, packet)
        if self._mc.pacing == "realtime":
            self._answer(c, packet.timestamp)
            return
        until = packet.timestamp // self._period_us * self._period_us
        if not self._now_us < until <= self._now_us + LOCKSTEP_REACH_US:
            self._answer(c, packet.timestamp)
            return
        self._wants[c] = (until, packet.timestamp)
        if self._deadline is None:
            self._deadline = time.perf_counter() + self._mc.lockstep_timeout / 4
        live = set(range(len(self._slots))) - self._silent
        if live <= set(self._wants):
            self._advance(partial=False)

    def _advance(self, *, partial: bool) -> None:
        """Lockstep: run the physics until the earliest time asked, answer who asked."""
        self._deadline = None
        if not self._wants:
            return
        until = min(u for u, _ in self._wants.values())
        if partial:
            for c in set(range(len(self._slots))) - set(self._wants) - self._silent:
                self.stats.partial_ticks[c] += 1
        while self._now_us < until:
            self._step()
        for c, (u, echo) in list(self._wants.items()):
            if u <= self._now_us:
                del self._wants[c]
                self._answer(c, echo)
        if self._wants:
            self._deadline = time.perf_counter() + self._mc.lockstep_timeout / 4

    # -- commands --------------------------------------------------------------------------
    def _apply(self, c: int, packet: CommandPacket) -> None:
        if packet.arm_order is not ArmOrder.NONE:
            self._payload[c][packet.arm_order.name.lower()] = packet.arm_values
        now = self._now_us * UNVERIFIED.timestamp_s
        q = self._reading.position
        for k, command in enumerate(packet.joints):
            j = int(self._slots[c][k])
            order, v = command.order, command.values
            if order is JointOrder.NONE:
                continue
            if order in _REFERENCES:
                self._reference(j, order, v, now)
            elif order is JointOrder.DYNAMICS:
                self._dynamics[:, j] = v
            elif order is JointOrder.SERVO_ON:
                if not self._errors[j] and not self._servo[j]:
                    self._servo[j], self._brake[j] = True, False
                    self._enter(j, self._mode[j], now)
            elif order is JointOrder.SERVO_OFF:
                self._servo[j], self._brake[j], self._hold_at[j] = False, True, q[j]
            elif order in (JointOrder.BRAKE_ON, JointOrder.BRAKE_OFF) and not self._servo[j]:
                self._brake[j], self._hold_at[j] = order is JointOrder.BRAKE_ON, q[j]
            elif order is JointOrder.RESET:
                self._errors[j], self._hold_at[j] = 0, q[j]
                self._enter(j, self._mode[j], now)
            elif order is JointOrder.CONTROL_MODE:
                mode = _MODE_OF_CODE.get(round(v[0]))
                if mode is None:
                    self._latch(j, _BIT["unknown_order"])
                else:
                    self._enter(j, mode, now)
            elif order is JointOrder.GET_EFFORT_OFFSET:
                self._offset[j] = self._reading.torque[j]
            elif order.name in _PARAMETER_ORDERS:
                self._params[j][_P[_PARAMETER_ORDERS[order.name]]] = v[0]
            elif order in (
                JointOrder.ARBITRARY_PARAMETER,
                JointOrder.PARAMETER_WRITE,
                JointOrder.PARAMETER_WRITE_TEMPORARY,
            ):
                self._params[j][round(v[0])] = v[1]
            elif order is JointOrder.PARAMETER_RESTORE_ALL:
                self._params[j] = {k2: float(d[j]) for k2, d in self._defaults.items()}
            elif order in (JointOrder.PARAMETER_RESTORE, JointOrder.PARAMETER_RESTORE_TEMPORARY):
                number = round(v[0])
                if number in self._defaults:
                    self._params[j][number] = float(self._defaults[number][j])
            elif order is JointOrder.PARAMETER_READ:
                self._registers[j][3] = round(v[0])
            elif order is JointOrder.GENERAL_REGISTER_TYPE:
                if 0 <= round(v[0]) <= 3:
                    self._registers[j][round(v[0])] = round(v[1])
            elif order is JointOrder.SPECIAL_TASK:
                self._params[j][("task", round(v[0]))] = v[1]
            elif order in _VIA:
                kind, absolute = _VIA[order]
                position, velocity, acceleration, t = _via_values(kind, v)
                self._trajectory[j].append(Via(kind, position, velocity, acceleration, t, absolute))
            elif order is JointOrder.VIA_DOUBLE_S_POSITION:
                self._trajectory[j].append(Via("double_s", v[0]))
            elif order is JointOrder.VIA_CLEAR:
                self._trajectory[j].clear()
            elif order is JointOrder.TRAJECTORY_START:
                self._start_trajectory(j, now)
            elif order is JointOrder.TRAJECTORY_CANCEL:
                self._trajectory[j].cancel()
                self._ref[1, j], self._ref[2, j] = q[j], 0.0
            elif order is JointOrder.MOVE_HOME:
                self._trajectory[j].clear()
                self._trajectory[j].append(Via("double_s", float(self._home[j])))
                self._enter(j, ControlMode.TRAJECTORY, now)
                self._start_trajectory(j, now)

    def _reference(self, j: int, order: JointOrder, v: tuple[float, ...], now: float) -> None:
        self._fresh_at[j] = now
        if order is JointOrder.CURRENT:
            self._ref[0, j] = v[0]
            return
        if order is JointOrder.VELOCITY:
            self._ref[2, j] = v[0]
            return
        if not self._lo[j] <= v[0] <= self._hi[j]:
            self._latch(j, _BIT["reference_range"])
            return
        self._ref[1, j] = v[0]
        self._ref[2, j] = v[1] if order is not JointOrder.POSITION else 0.0
        self._ref[3, j] = v[2] if order is JointOrder.POSITION_VELOCITY_ACCELERATION else 0.0

    def _enter(self, j: int, mode: ControlMode, now: float) -> None:
        """Switch joint `j` to `mode`, bumpless: references start where the joint is."""
        q = self._reading.position[j]
        self._mode[j] = mode
        self._ref[:, j] = 0.0
        self._ref[1, j], self._integral[j], self._fresh_at[j] = q, 0.0, now
        if mode is ControlMode.EXTERNAL_FORCE_FOLLOWING:
            self._follow_fresh = True

    def _start_trajectory(self, j: int, now: float) -> None:
        p = self._params[j]
        self._trajectory[j].start(
            now,
            self._reading.position[j],
            p[_P["max_velocity"]] * p[_P["velocity_override"]],
            p[_P["max_acceleration"]],
        )

    def _latch(self, j: int, bit: int) -> None:
        if not self._errors[j]:
            self._hold_at[j] = self._reading.position[j]
        self._errors[j] |= 1 << bit

    # -- physics ---------------------------------------------------------------------------
    def _step(self) -> None:
        """One device period of the simulation under every joint's behaviour."""
        r = self._reading
        q, dq = r.position, r.velocity
        now = self._now_us * UNVERIFIED.timestamp_s
        n = len(self.joint_names)
        watchdog = self._mc.watchdog_timeout
        for j in range(n):
            if (
                self._servo[j]
                and not self._errors[j]
                and self._mode[j] in STREAMING
                and now - self._fresh_at[j] > watchdog + 1e-9
            ):
                self._latch(j, _BIT["watchdog"])
        hold = self._hold_kp * (self._hold_at - q) - self._hold_kd * dq
        tau = np.zeros(n)
        target = self._hold_at.copy()
        following = [
            j
            for j in range(n)
            if self._servo[j]
            and not self._errors[j]
            and self._mode[j] is ControlMode.EXTERNAL_FORCE_FOLLOWING
        ]
        if following and self._follower is not None:
            if self._follow_fresh:
                settings = {k: np.array([p[k] for p in self._params]) for k in self._defaults}
                self._follower.reset(q, settings)
                self._follow_fresh = False
            torque, follow_target, self._excess = self._follower.step(
                q, dq, r.torque - self._offset, self._ref[1]
            )
        for j in range(n):
            mode = self._mode[j]
            if not self._servo[j]:
                tau[j] = hold[j] if self._brake[j] else 0.0
            elif self._errors[j] or mode is ControlMode.ROTATION_FIXED:
                tau[j] = hold[j]
            elif mode is ControlMode.CURRENT:
                tau[j] = self._kt[j] * self._ref[0, j]
                target[j] = q[j]
            elif mode is ControlMode.EXTERNAL_FORCE_FOLLOWING:
                if self._follower is None:
                    tau[j] = hold[j]
                else:
                    tau[j], target[j] = torque[j], follow_target[j]
            else:
                tau[j], target[j] = self._pid(j, mode, q[j], dq[j], now)
        self._follow_fresh = self._follow_fresh or not following
        self._torque = np.clip(tau, -self._torque_limit, self._torque_limit)
        self._target = target
        self._last_velocity = dq.copy()
        self._plant.write(Command.torque(self._torque))
        if self._plant.state is LifecycleState.FAULT:
            for j in range(n):
                self._latch(j, _BIT["simulation"])
        self._reading = self._plant.read()
        self._now_us += self._period_us

    def _pid(self, j: int, mode: ControlMode, q: float, dq: float, now: float):
        """The joint's PID on its reference (position-like modes): (torque, target)."""
        p = self._params[j]
        if mode is ControlMode.VELOCITY:
            self._ref[1, j] = min(
                max(self._ref[1, j] + self._ref[2, j] * self._period, self._lo[j]), self._hi[j]
            )
        elif mode in (ControlMode.TRAJECTORY, ControlMode.ONLINE_TRAJECTORY):
            traj = self._trajectory[j]
            if mode is ControlMode.ONLINE_TRAJECTORY and traj.queue and traj.status != RUNNING:
                self._start_trajectory(j, now)
            point = traj.at(now)
            if point is not None:
                self._ref[1, j], self._ref[2, j], self._ref[3, j] = point
        error = self._ref[1, j] - q
        windup = p[_P["windup_limit"]]
        self._integral[j] = min(
            max(self._integral[j] + p[_P["ki"]] * error * self._period, -windup), windup
        )
        tau = (
            p[_P["kp"]] * error
            + p[_P["kd"]] * (self._ref[2, j] - dq)
            + self._integral[j]
            + self._dynamics[0, j]
        )
        return tau, self._ref[1, j]

    # -- packets out -----------------------------------------------------------------------
    def _answer(self, c: int, echo: int) -> None:
        """Controller `c` reports every joint's status, echoing the host's stamp."""
        r = self._reading
        acceleration = (r.velocity - self._last_velocity) / self._period
        joints = []
        for j in self._slots[c]:
            mode = self._mode[j]
            traj = self._trajectory[j]
            effort = float(r.torque[j] - self._offset[j])
            joints.append(
                JointStatus(
                    slave_type=1,
                    com_status=int(min(self._bad_since[c], 255)),
                    system_mode=_SERVO["servo_on" if self._servo[j] else "servo_off"],
                    control_mode=_MODE_CODE[mode],
                    error_bits=int(self._errors[j]),
                    trajectory_status=traj.status,
                    via_points_remaining=traj.remaining,
                    ref_current=float(self._ref[0, j]),
                    ref_position=float(self._target[j]),
                    ref_velocity=float(self._ref[2, j]),
                    ref_acceleration=float(self._ref[3, j]),
                    ref_effort=float(self._torque[j]),
                    current=float(self._torque[j] / self._kt[j]),
                    position=float(r.position[j]),
                    velocity=float(r.velocity[j]),
                    out_velocity=float(r.velocity[j]),
                    acceleration=float(acceleration[j]),
                    out_acceleration=float(acceleration[j]),
                    effort=effort,
                    temperature=TEMPERATURE,
                    general_0=self._register(j, 0),
                    general_1=self._register(j, 1),
                    general_2=self._register(j, 2),
                    general_3=self._register(j, 3),
                )
            )
        self._bad_since[c] = 0
        clock = self._now_us - self._boot_us[c]
        packet = StatusPacket(clock, echo, self._period, tuple(joints))
        with contextlib.suppress(LinkError):  # a host that went away sees the silence
            self.links[c].send(self._codecs[c].encode_status(packet))

    def _register(self, j: int, k: int) -> float:
        """What general register `k` of joint `j` reports (a quantity or a parameter)."""
        number = self._registers[j][k]
        quantities = {
            _P["gravity_effort"]: self._dynamics[0, j],
            _P["reference_dynamics_effort"]: self._dynamics[1, j],
            _P["dynamics_effort"]: self._dynamics[2, j],
            _P["external_effort"]: self._excess[j],
        }
        if number in quantities:
            return float(quantities[number])
        return float(self._params[j].get(number, 0.0))


_PARAMETER_ORDERS = {
    "KP": "kp",
    "KI": "ki",
    "KD": "kd",
    "WINDUP_LIMIT": "windup_limit",
    "VELOCITY_OVERRIDE": "velocity_override",
    "MAX_VELOCITY": "max_velocity",
    "MAX_ACCELERATION": "max_acceleration",
    "MAX_JERK": "max_jerk",
}


def _via_values(kind: str, v: tuple[float, ...]) -> tuple[float, float, float, float]:
    """(position, velocity, acceleration, time) of a via-point order's values."""
    if kind == "pvt":
        return v[0], v[1], 0.0, v[2]
    if kind == "pvat":
        return v[0], v[1], v[2], v[3]
    return v[0], 0.0, 0.0, v[1]
