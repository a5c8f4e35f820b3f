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

from torobo.hal.can.bus_map import BusMap
from torobo.hal.can.codec import Codec
from torobo.hal.can.device_stats import DeviceStats
from torobo.hal.can.errors import BusError, ProtocolError
from torobo.hal.can.joint_controllers import JointControllers
from torobo.hal.can.messages import CommandSet, ErrorCode, NodeControl, NodeState, Sync
from torobo.hal.can.node_frames import NodeFrames
from torobo.hal.can.request_sequence import RequestSequence, Verdict
from torobo.hal.can.transport import BusSpec, Transport, open_bus
from torobo.hal.config import HalConfig
from torobo.hal.robot import Command, JointState, LifecycleState, Robot
from torobo.hal.simulated_device import READ_POLL, SimulatedDevice

_RESTART = object()  # inbox marker: simulate a power cycle of every node


@dataclass
class _Tick:
    """Lockstep: the requests of one host tick gathered so far, per bus."""

    counter: int
    deadline: float
    requests: dict[int, Sync | CommandSet] = field(default_factory=dict)


class VirtualTorobo(SimulatedDevice):
    """The joint controllers of a robot YAML's robot, simulated.

    Built from parts with one concern each: where the joints are (`BusMap`, the host's own),
    each node's state machine and servo law (`JointControllers`), the order of the host's
    requests on each bus (`RequestSequence`) and the frames the nodes send (`NodeFrames`).
    What stays here is the running: gathering a lockstep tick, stepping the simulation,
    answering.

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
        self.joint_names = config.joint_names
        self._map = BusMap(config, self._codec)
        n_buses = self._map.n_buses
        self.stats = DeviceStats(*(np.zeros(n_buses, dtype=np.int64) for _ in range(6)))
        self._nodes = JointControllers(config)
        self._sequence = RequestSequence(n_buses, self._codec, self.stats)
        self._frames = NodeFrames(self._codec, self._map.node, self._can.heartbeat_hz)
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
        nodes = self._nodes
        return {n: (nodes.state[j], nodes.error[j]) for j, n in enumerate(self.joint_names)}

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
        self._start_readers(self._map.n_buses, self._read)
        self._send_heartbeats(boot=True)
        self._frames.start_heartbeats(time.perf_counter())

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
        if msg is not None and (msg.arbitration_id in self._map.host_ids or msg.is_error_frame):
            return (b, msg)
        return None

    def _run_lockstep(self) -> None:
        while True:
            now = time.perf_counter()
            wait = self._frames.next_heartbeat - now
            if self._tick is not None:
                wait = min(wait, self._tick.deadline - now)
            if not self._serve_one(max(wait, 0.0)):
                return
            if self._tick is not None and time.perf_counter() >= self._tick.deadline:
                self._complete_tick()
            self._heartbeat_if_due()

    def _due(self, end: float) -> float:
        self._heartbeat_if_due()
        return min(end, self._frames.next_heartbeat)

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
        """A request of the host: take it, or drop it as a duplicate or stale. A second sender
        on the bus holds every node of the bus, so that neither stream moves it."""
        verdict = self._sequence.judge(b, f.counter, data)
        if verdict is Verdict.SECOND_STREAM:
            for j in self._map.slots[b]:
                self._latch(j, ErrorCode.SECOND_STREAM)
        if verdict is not Verdict.FRESH:
            return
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
        if len(self._tick.requests) == self._map.n_buses:
            self._complete_tick()

    def _complete_tick(self) -> None:
        """Lockstep: apply the tick's commands, run one period if the tick asks, answer."""
        tick, self._tick = self._tick, None
        self._sequence.last_tick = tick.counter
        for b in range(self._map.n_buses):
            if b not in tick.requests:
                self.stats.partial_ticks[b] += 1
                self._sequence.missed(b, tick.counter)  # its request is late or lost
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
        r = self._reading
        self._nodes.apply(self._map.slots[b], f, r.time, r.position)

    def _on_control(self, b: int, f: NodeControl) -> None:
        """Requests are idempotent, so a duplicate is counted and applied again. A control
        frame starts a new request sequence on its bus (a new host counts from anywhere)."""
        self._sequence.control(b, f.counter)
        targets = self._map.slots[b] if f.node == 0 else [self._map.joint_at(b, f.node)]
        self._nodes.control(f.request, targets, self._reading.position)

    # -- physics ---------------------------------------------------------------------------
    def _step(self) -> None:
        """One control period of the simulation under every node's behaviour."""
        r = self._reading
        tau = self._nodes.torque(r.time, r.position, r.velocity, self._can.watchdog_timeout)
        self._plant.write(Command.torque(tau))
        if self._plant.state is LifecycleState.FAULT and not self._plant_failed:
            self._plant_failed = True
            for j in range(len(self.joint_names)):
                self._latch(j, ErrorCode.SIMULATION)
        self._reading = self._plant.read()

    def _latch(self, j: int, error: ErrorCode) -> None:
        """Enter HOLD at the current posture (a hold already latched keeps its reason)."""
        self._nodes.latch(j, error, self._reading.position[j])

    def _reset_nodes(self) -> None:
        """Power-up state of every node (and of the protocol counters)."""
        hold_at = (
            self._reading.position if self._plant is not None else self.config.joint_array("home")
        )
        self._nodes.reset(hold_at)
        self._sequence.reset()
        self._frames.reset()
        self._plant_failed = False

    # -- frames out ------------------------------------------------------------------------
    def _answer(self, b: int, counter: int) -> None:
        """Every node of bus `b` reports its status, echoing the request's counter."""
        self.stats.requests[b] += 1
        nodes = self._nodes
        for j in self._map.slots[b]:
            status = self._frames.status(j, counter, nodes.state[j], nodes.error[j], self._reading)
            self._send(b, status)

    def _heartbeat_if_due(self) -> None:
        if self._frames.heartbeat_due(time.perf_counter()):
            self._send_heartbeats(boot=False)

    def _send_heartbeats(self, *, boot: bool) -> None:
        nodes = self._nodes
        for b, slots in enumerate(self._map.slots):
            for j in slots:
                state = NodeState.BOOT if boot else nodes.state[j]
                self._send(b, self._frames.heartbeat(j, state, nodes.error[j]))

    def _send(self, b: int, frame) -> None:
        # A real node whose bus is down sends nothing; the host sees the silence.
        with contextlib.suppress(BusError):
            self._transport.send(b, self._codec.encode(frame))
