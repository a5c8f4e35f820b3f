"""The virtual Torobo: the robot's joint controllers on the bus, backed by the MuJoCo simulation.

It answers the protocol of `torobo.dbc` on the buses of the robot YAML exactly as the host
expects the real controllers to (one node per joint, node ids from `backend.can.node_ids`), so
the host backend is tested against it the way python-canopen tests a client against a
simulated node. It runs in the host's process (`backend.can.device: virtual`, any interface)
or in its own (`torobo device CONFIG`, udp_multicast). The simulation behind it is any robot of
the HAL interface that advances one control period per `write()` (`make_virtual_torobo` in
`torobo.hal.backends` gives it the MuJoCo backend); this module knows no backend.

Per node (joint):

- DISABLED (after boot, `disable`, `clear_fault`): the brakes hold the joint, modelled as the
  damped position hold below at the posture where it was disabled.
- ENABLED: applies the host's latest command, a torque or a position target for the
  controller's position loop. Until the first command after `enable` it holds where it was
  enabled. Commands outside the joint's limits, a frame whose slot count differs from the
  bus's joints, or a second sender on the bus (one request counter carrying two different
  frames) latch HOLD.
- HOLD (latched until `clear_fault`): the damped position hold at the posture where it began,
  after the host asked (`hold`) or the watchdog fired: no fresh command for
  `backend.can.watchdog_timeout` of device time.

The position loop and the hold are the MuJoCo backend's servo law with the joint's `pid` gains,
tau = clip(kp (target - q) - kd dq, +-torque_limit), computed here once per control period from
the measured state (a real controller's loop), so that joints in different modes can mix.

Time. `pacing: lockstep`: the physics advances one control period per tick of the host (a
command set on every bus, or a SYNC with `tick` set), then every node that got the tick's
request answers; results are deterministic for a seed. A tick whose request is missing on some
bus is run with what came after `lockstep_timeout / 4` of wall time; the nodes of that bus keep
their last command (and their watchdog runs). SYNC without `tick` only reports. `pacing:
realtime`: the physics advances with the wall clock (the MuJoCo backend's Pacer); requests are
answered at once with the latest state, as the real controllers do.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can
import numpy as np

from torobo.hal.can.codec import Codec
from torobo.hal.can.errors import BusError, ProtocolError
from torobo.hal.can.messages import (
    CommandSet,
    ErrorCode,
    Heartbeat,
    NodeControl,
    NodeState,
    Request,
    Status,
    Sync,
)
from torobo.hal.can.transport import BusSpec, Transport, open_bus
from torobo.hal.config import HalConfig
from torobo.hal.robot import Command, CommandMode, JointState, LifecycleState, Robot
from torobo.hal.simulated_device import READ_POLL, SimulatedDevice

_RESTART = object()  # inbox marker: simulate a power cycle of every node


@dataclass
class DeviceStats:
    """What the device saw, per bus.

    Args:
        requests: requests (command sets and SYNCs) answered.
        duplicates: requests whose counter repeated the previous one, ignored.
        stale: requests with an older counter (late), ignored.
        lost: requests skipped over (the counter jumped).
        bad_frames: frames that did not decode.
        partial_ticks: lockstep ticks run without this bus's request.
        overruns: realtime: control periods the device fell behind the wall clock (caught up).
    """

    requests: np.ndarray
    duplicates: np.ndarray
    stale: np.ndarray
    lost: np.ndarray
    bad_frames: np.ndarray
    partial_ticks: np.ndarray
    overruns: int = 0


@dataclass
class _Tick:
    """Lockstep: the requests of one host tick gathered so far, per bus."""

    counter: int
    deadline: float
    requests: dict[int, Sync | CommandSet] = field(default_factory=dict)


class VirtualTorobo(SimulatedDevice):
    """The joint controllers of a robot YAML's robot, simulated.

    Args:
        config: the robot config (`backend.can` gives buses, node ids, pacing, watchdog).
        simulation: makes the simulated robot, not yet connected, that advances one control
            period per `write()` (called on every `start()`).
        open_bus: opens one bus (tests pass a wrapper that injects faults).
        codec: the protocol codec (default: the bundled description).
    """

    _reading: JointState
    stats: DeviceStats

    def __init__(
        self,
        config: HalConfig,
        simulation: Callable[[], Robot],
        *,
        open_bus: Callable[[BusSpec], can.BusABC] = open_bus,
        codec: Codec | None = None,
    ) -> None:
        realtime = config.backend.can.pacing == "realtime"
        super().__init__("virtual-torobo", realtime, 1.0 / config.control.rate_hz)
        self.config = config
        self._simulation = simulation
        self._can = config.backend.can
        self._open_bus = open_bus
        self._codec = codec or Codec()
        names = config.joint_names
        self.joint_names = names
        self._slots = [np.array([names.index(j) for j in b.joints]) for b in self._can.buses]
        self._node = np.array([self._can.node_ids[j] for j in names])
        self._joint_at = [
            {int(self._node[j]): int(j) for j in slots} for slots in self._slots
        ]  # per bus: node id -> joint
        self._torque_limit = config.joint_array("torque_limit")
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._position_lo, self._position_hi = limits[:, 0], limits[:, 1]
        self._kp = np.array([j.pid.kp for j in config.joints.values()])
        self._kd = np.array([j.pid.kd for j in config.joints.values()])
        self._wanted = self._codec.frame_ids(
            "NODE_CONTROL", "SYNC", "COMMAND_TORQUE", "COMMAND_POSITION"
        )
        self._time_wrap = self._codec.signal_range("STATUS", "time")[1] + self._codec.resolution(
            "STATUS", "time"
        )
        self._ranges = {
            s: self._codec.signal_range("STATUS", s) for s in ("position", "velocity", "torque")
        }
        n_buses = len(self._slots)
        self.stats = DeviceStats(*(np.zeros(n_buses, dtype=np.int64) for _ in range(6)))
        self._transport: Transport | None = None
        self._plant = None
        self._tick: _Tick | None = None  # lockstep: the host tick being gathered
        self._partial_wait = self._can.lockstep_timeout / 4  # lockstep: wait for a late bus [s]
        self._reset_nodes()

    # -- running ---------------------------------------------------------------------------
    def restart(self) -> None:
        """Simulate a power cycle of every joint controller: commands and latched faults are
        lost, every node boots DISABLED and says so in a boot-up heartbeat. The simulated
        world keeps going (the arms stay where they are)."""
        self._inbox.put(_RESTART)

    def node_states(self) -> dict[str, tuple[NodeState, ErrorCode]]:
        """Every joint's controller state and error, as the device sees them."""
        return {n: (self._state[j], self._error[j]) for j, n in enumerate(self.joint_names)}

    @property
    def time(self) -> float:
        """Device time [s] (simulated time)."""
        return self._reading.time if self._plant is not None else 0.0

    def _open(self) -> None:
        self._plant = self._simulation()
        self._plant.connect()
        self._plant.activate()
        self._reading = self._plant.read()
        self._reset_nodes()
        self._transport = Transport(self._can, self._open_bus)
        self._start_readers(len(self._slots), self._read)
        self._send_heartbeats(boot=True)
        self._next_heartbeat = time.perf_counter() + 1.0 / self._can.heartbeat_hz

    def _close(self) -> None:
        self._stop_readers()
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        if self._plant is not None:
            self._plant.close()

    def _read(self, b: int) -> tuple | None:
        """The host's next frame (or error frame) on bus `b`, for the inbox."""
        msg = self._transport.recv(b, READ_POLL)
        if msg is not None and (msg.arbitration_id in self._wanted or msg.is_error_frame):
            return (b, msg)
        return None

    def _run_lockstep(self) -> None:
        while True:
            now = time.perf_counter()
            wait = self._next_heartbeat - now
            if self._tick is not None:
                wait = min(wait, self._tick.deadline - now)
            if not self._serve_one(max(wait, 0.0)):
                return
            if self._tick is not None and time.perf_counter() >= self._tick.deadline:
                self._complete_tick()
            self._heartbeat_if_due()

    def _due(self, end: float) -> float:
        self._heartbeat_if_due()
        return min(end, self._next_heartbeat)

    def _handle(self, item) -> None:
        """One inbox item from a reader, or a marker."""
        if item is _RESTART:
            self._reset_nodes()
            self._send_heartbeats(boot=True)
            return
        b, msg = item
        if msg.is_error_frame:
            return
        try:
            frame = self._codec.decode(msg)
        except ProtocolError:
            self.stats.bad_frames[b] += 1
            return
        if isinstance(frame, NodeControl):
            self._on_control(b, frame)
        elif isinstance(frame, Sync | CommandSet):
            self._on_request(b, frame, bytes(msg.data))

    # -- requests --------------------------------------------------------------------------
    def _on_request(self, b: int, f: Sync | CommandSet, data: bytes) -> None:
        """A request of the host: take it, or drop it as a duplicate or stale. One counter
        carrying two different frames is a second sender on the bus (one host counts each
        counter once): every node of the bus holds, so that neither stream moves it."""
        last = self._last_request[b]
        done = self._last_tick
        if last is None and done is not None and self._codec.counter_delta(f.counter, done) <= 0:
            last = done  # lockstep: that tick already ran without this bus; this is late
        if last is not None:
            d = self._codec.counter_delta(f.counter, last)
            if d == 0:
                self.stats.duplicates[b] += 1
                if self._last_data[b] is not None and data != self._last_data[b]:
                    for j in self._slots[b]:
                        self._latch(j, ErrorCode.SECOND_STREAM)
                return
            if d < 0:
                self.stats.stale[b] += 1
                return
            self.stats.lost[b] += d - 1
        self._last_request[b], self._last_data[b] = f.counter, data
        if self._can.pacing == "realtime":
            if isinstance(f, CommandSet):
                self._apply(b, f)
            self._answer(b, f.counter)
            return
        if self._tick is not None and self._tick.counter != f.counter:
            self._complete_tick()  # a newer tick began: run the open one with what came
        if self._tick is None:
            self._tick = _Tick(f.counter, time.perf_counter() + self._partial_wait)
        self._tick.requests[b] = f
        if len(self._tick.requests) == len(self._slots):
            self._complete_tick()

    def _complete_tick(self) -> None:
        """Lockstep: apply the tick's commands, run one period if the tick asks, answer."""
        tick, self._tick = self._tick, None
        self._last_tick = tick.counter
        for b in range(len(self._slots)):
            if b not in tick.requests:
                self.stats.partial_ticks[b] += 1
                self._last_request[b] = tick.counter  # its request is late or lost
                self._last_data[b] = None
        advance = False
        for b, f in tick.requests.items():
            if isinstance(f, CommandSet):
                self._apply(b, f)
                advance = True
            elif f.tick:
                advance = True
        if advance:
            self._step()
        for b in tick.requests:
            self._answer(b, tick.counter)

    def _apply(self, b: int, f: CommandSet) -> None:
        """Take one bus's command set: each enabled node gets its slot."""
        slots = self._slots[b]
        if len(f.values) != len(slots):
            for j in slots:
                self._latch(j, ErrorCode.ARRANGEMENT)
            return
        if f.mode is CommandMode.TORQUE:
            lo, hi = -self._torque_limit, self._torque_limit
        else:
            lo, hi = self._position_lo, self._position_hi
        now = self._reading.time
        for j, v in zip(slots, f.values, strict=True):
            if self._state[j] is not NodeState.ENABLED:
                continue
            if not lo[j] <= v <= hi[j]:
                self._latch(j, ErrorCode.COMMAND_RANGE)
                continue
            self._mode[j], self._value[j], self._fresh_at[j] = f.mode, v, now

    def _on_control(self, b: int, f: NodeControl) -> None:
        """Requests are idempotent, so a duplicate is counted and applied again. A control
        frame starts a new request sequence on its bus (a new host counts from anywhere)."""
        if f.counter == self._last_control[b]:
            self.stats.duplicates[b] += 1
        self._last_control[b] = f.counter
        self._last_request[b], self._last_data[b] = None, None
        self._last_tick = None
        targets = self._slots[b] if f.node == 0 else [self._joint_at[b].get(f.node)]
        q = self._reading.position
        for j in targets:
            if j is None:
                continue
            state = self._state[j]
            if f.request is Request.HOLD:
                self._latch(j, ErrorCode.HOST_HOLD)
            elif f.request is Request.ENABLE and state is NodeState.DISABLED:
                self._state[j], self._mode[j], self._hold_at[j] = NodeState.ENABLED, None, q[j]
            elif f.request is Request.DISABLE and state is NodeState.ENABLED:
                self._state[j], self._mode[j], self._hold_at[j] = NodeState.DISABLED, None, q[j]
            elif f.request is Request.CLEAR_FAULT and state is NodeState.HOLD:
                self._state[j], self._error[j], self._hold_at[j] = (
                    NodeState.DISABLED,
                    ErrorCode.NONE,
                    q[j],
                )

    # -- physics ---------------------------------------------------------------------------
    def _step(self) -> None:
        """One control period of the simulation under every node's behaviour."""
        r = self._reading
        for j in range(len(self.joint_names)):
            if (
                self._state[j] is NodeState.ENABLED
                and self._mode[j] is not None
                and r.time - self._fresh_at[j] > self._can.watchdog_timeout + 1e-9
            ):
                self._latch(j, ErrorCode.WATCHDOG)
        target = self._hold_at.copy()
        torque_mode = np.zeros(len(self.joint_names), dtype=bool)
        for j in range(len(self.joint_names)):
            if self._state[j] is NodeState.ENABLED and self._mode[j] is not None:
                if self._mode[j] is CommandMode.TORQUE:
                    torque_mode[j] = True
                else:
                    target[j] = self._value[j]
        servo = self._kp * (target - r.position) - self._kd * r.velocity
        tau = np.clip(
            np.where(torque_mode, self._value, servo), -self._torque_limit, self._torque_limit
        )
        self._plant.write(Command.torque(tau))
        if self._plant.state is LifecycleState.FAULT and not self._plant_failed:
            self._plant_failed = True
            for j in range(len(self.joint_names)):
                self._latch(j, ErrorCode.SIMULATION)
        self._reading = self._plant.read()

    def _latch(self, j: int, error: ErrorCode) -> None:
        """Enter HOLD at the current posture (a hold already latched keeps its reason)."""
        if self._state[j] is NodeState.HOLD:
            return
        self._state[j], self._error[j], self._mode[j] = NodeState.HOLD, error, None
        self._hold_at[j] = self._reading.position[j]

    def _reset_nodes(self) -> None:
        """Power-up state of every node (and of the protocol counters)."""
        n = len(self.joint_names)
        self._state = [NodeState.DISABLED] * n
        self._error = [ErrorCode.NONE] * n
        self._mode: list[CommandMode | None] = [None] * n
        self._value = np.zeros(n)
        self._fresh_at = np.zeros(n)
        self._hold_at = (
            self._reading.position.copy()
            if self._plant is not None
            else self.config.joint_array("home")
        )
        self._last_request: list[int | None] = [None] * len(self._slots)
        self._last_data: list[bytes | None] = [None] * len(self._slots)  # its frame's bytes
        self._last_tick: int | None = None  # lockstep: counter of the last tick run
        self._last_control: list[int | None] = [None] * len(self._slots)
        self._heartbeat_counter = np.zeros(n, dtype=np.int64)
        self._plant_failed = False

    # -- frames out ------------------------------------------------------------------------
    def _answer(self, b: int, counter: int) -> None:
        """Every node of bus `b` reports its status, echoing the request's counter."""
        self.stats.requests[b] += 1
        r = self._reading
        (plo, phi), (vlo, vhi), (tlo, thi) = (
            self._ranges[s] for s in ("position", "velocity", "torque")
        )
        t = r.time % self._time_wrap
        for j in self._slots[b]:
            status = Status(
                node=int(self._node[j]),
                counter=counter,
                state=self._state[j],
                error=self._error[j],
                position=min(max(float(r.position[j]), plo), phi),  # saturate what the frame
                velocity=min(max(float(r.velocity[j]), vlo), vhi),  # cannot carry: the host
                torque=min(max(float(r.torque[j]), tlo), thi),  # sees an implausible value
                time=t,
            )
            self._send(b, status)

    def _heartbeat_if_due(self) -> None:
        now = time.perf_counter()
        if now >= self._next_heartbeat:
            self._send_heartbeats(boot=False)
            self._next_heartbeat = max(self._next_heartbeat + 1.0 / self._can.heartbeat_hz, now)

    def _send_heartbeats(self, *, boot: bool) -> None:
        for b, slots in enumerate(self._slots):
            for j in slots:
                c = int(self._heartbeat_counter[j])
                self._heartbeat_counter[j] = (c + 1) % self._codec.counter_modulus
                state = NodeState.BOOT if boot else self._state[j]
                self._send(b, Heartbeat(int(self._node[j]), c, state, self._error[j]))

    def _send(self, b: int, frame) -> None:
        # A real node whose bus is down sends nothing; the host sees the silence.
        with contextlib.suppress(BusError):
            self._transport.send(b, self._codec.encode(frame))
