"""The robot over CAN: the HAL interface on the joint controllers' protocol (docs/can.md).

One control tick on the bus (every bus of `backend.can.buses` at once)::

    write(u):  COMMAND_TORQUE / COMMAND_POSITION (counter c)  ->  every node answers STATUS(c)
    read():    waits for STATUS(c) of every joint (or sends SYNC(c) first if nothing is pending)

Lifecycle and fault semantics are the MuJoCo backend's (docs/hal.md):

- connect(): opens the buses, (starts the in-process virtual device,) waits for every node's
  heartbeat, disables every node (motors off) and reads the state. A node still holding from
  an earlier fault puts the robot in FAULT at once, with the node's reason.
- activate(): enables every node; deactivate(): disables them (a holding node keeps holding).
- FAULT (the safe state): every node is told to hold position with damping; commands are
  dropped; `write()` still sends a SYNC with `tick` set, so a lockstep simulated device lets
  one control period pass under the hold, as the MuJoCo backend does.
- clear_fault(): clears the nodes' latched faults (motors off), back to INACTIVE.

What faults the robot, with the joint and what happened in plain words: a joint's status
missing for more than `max_missed_status` ticks in a row (timeout; a single late or lost one is
counted in `stats.lost` and the last value is held), a status that repeats an old counter
instead (stale), a counter ahead of the host's, a status the shared plausibility check refuses
(torobo_hal/plausibility.py: a value past its bounds, a position jump no speed explains,
device time going backwards or running ahead of the host's clock), a frame that does not
decode, a node that holds or is not in the state the host put it in (device fault, restart), a
boot-up heartbeat while active, a bus that is off or refuses frames. No command outside the
joint limits leaves the host: every value is clipped to `torque_limit` / `position_limits`
(and counted in `stats.clamped`) before it is encoded, and the codec refuses what its frame
cannot carry.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import can
import numpy as np

from torobo.hal.can.codec import Codec
from torobo.hal.can.errors import BusError, DeviceNotReadyError, ProtocolError
from torobo.hal.can.messages import (
    CommandSet,
    ErrorCode,
    Frame,
    Heartbeat,
    NodeControl,
    NodeState,
    Request,
    Status,
    Sync,
)
from torobo.hal.can.transport import BusSpec, Transport, open_bus
from torobo.hal.config import HalConfig
from torobo.hal.errors import ConfigError
from torobo.hal.plausibility import PlausibilityCheck
from torobo.hal.robot import Command, CommandMode, JointState, LifecycleState, Robot, RobotStats

CAN_ERR_BUSOFF = 0x40  # error class bit of a bus-off error frame (linux/can/error.h)

Problem = tuple[str | None, str]  # (joint or None, what happened in plain words)


class LocalDevice(Protocol):
    """A device simulation the backend starts on connect and stops on close."""

    def start(self) -> None: ...

    def stop(self) -> None: ...


@dataclass
class CanStats(RobotStats):
    """RobotStats plus what the bus saw. Per joint in config order unless said.

    Args:
        requests: request rounds sent (a command or SYNC frame on every bus).
        lost: statuses that did not come within the timeout; the joint's last value was held.
        stale: statuses that came with an old counter (late, or repeated), ignored.
        duplicates: extra copies of a status already received, ignored.
        restarts: boot-up heartbeats of a node after connect.
        bus_errors: per bus: error frames received and frames the bus refused.
        foreign: per bus: frames from nodes that are not configured on that bus, and frames
            with a host's id that this host did not send (a second sender: a fault).
    """

    requests: int = 0
    lost: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    stale: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    duplicates: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    restarts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    bus_errors: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    foreign: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


class CanRobot(Robot):
    """A robot YAML's robot driven over CAN (`backend.type: can`).

    Args:
        config: the validated robot config; `backend.can` gives the buses, node ids, timeouts.
        device: a simulated device to start on connect and stop on close (the virtual Torobo
            in this process, `backend.can.device: virtual`); None when the joint controllers
            are the robot or another process.
        open_bus: opens one bus (tests pass a wrapper that injects faults).
        codec: the protocol codec (default: the bundled description).
    """

    stats: CanStats

    def __init__(
        self,
        config: HalConfig,
        *,
        device: LocalDevice | None = None,
        open_bus: Callable[[BusSpec], can.BusABC] = open_bus,
        codec: Codec | None = None,
    ) -> None:
        if config.backend.can is None:
            raise ConfigError(f"{config.path or 'robot config'}: backend.can: section missing")
        super().__init__(config.joint_names)
        self.config = config
        self._can = config.backend.can
        self._device = device
        self._open_bus = open_bus
        self._codec = codec or Codec()
        n, names = self.n_joints, self.joint_names
        self._slots = [np.array([names.index(j) for j in b.joints]) for b in self._can.buses]
        self._node = np.array([self._can.node_ids[j] for j in names])
        self._bus_of = np.zeros(n, dtype=np.int64)
        for b, slots in enumerate(self._slots):
            self._bus_of[slots] = b
        self._joint_at = {(int(self._bus_of[j]), int(self._node[j])): j for j in range(n)}
        self._joint_of_id = {  # (bus, frame id) -> joint, for frames that do not decode
            (b, self._codec.frame_id(m, node)): j
            for (b, node), j in self._joint_at.items()
            for m in ("STATUS", "HEARTBEAT")
        }
        self._host_ids = self._codec.frame_ids(
            "NODE_CONTROL", "SYNC", "COMMAND_TORQUE", "COMMAND_POSITION"
        )
        # per bus: (id, data) of the frames sent lately, to know this host's own frames
        # when an interface echoes them (udp_multicast); any other frame with a host's id
        # on the bus comes from a second sender
        self._sent: list[deque[tuple[int, bytes]]] = [deque(maxlen=64) for _ in self._slots]
        self._torque_limit = config.joint_array("torque_limit")
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._position_lo, self._position_hi = limits[:, 0], limits[:, 1]
        self._command_limits = {  # mode -> (limits, limits on the frame's grid) per joint
            CommandMode.TORQUE: _on_grid(
                -self._torque_limit, self._torque_limit, self._codec, CommandMode.TORQUE
            ),
            CommandMode.POSITION: _on_grid(
                self._position_lo, self._position_hi, self._codec, CommandMode.POSITION
            ),
        }
        self.plausibility = PlausibilityCheck(config, self._can.plausibility)
        self._time_wrap = self._codec.signal_range("STATUS", "time")[1] + self._codec.resolution(
            "STATUS", "time"
        )
        self.stats = CanStats(
            clamped=np.zeros(n, dtype=np.int64),
            lost=np.zeros(n, dtype=np.int64),
            stale=np.zeros(n, dtype=np.int64),
            duplicates=np.zeros(n, dtype=np.int64),
            restarts=np.zeros(n, dtype=np.int64),
            bus_errors=np.zeros(len(self._slots), dtype=np.int64),
            foreign=np.zeros(len(self._slots), dtype=np.int64),
        )
        self._transport: Transport | None = None
        self._q = config.joint_array("home")
        self._dq = np.zeros(n)
        self._tau = np.zeros(n)
        self._time = 0.0
        self._clock_raw: float | None = None  # last device time as sent (wrapping)
        self._clock_offset = 0.0  # wraps of the device clock so far [s]
        self._reset_tracking()
        self._counter = 0  # last request counter sent
        self._control_counter = 0  # last NODE_CONTROL counter sent
        self._pending: int | None = None  # request whose statuses are not collected yet
        self._sent_at = 0.0  # wall time the pending request went out [s]
        self._silent = False  # the last collected request got no status at all
        self._heard = np.zeros(n, dtype=bool)  # a heartbeat came since connect began
        self._node_state = [NodeState.BOOT] * n  # as last reported
        self._node_error = [ErrorCode.NONE] * n

    # -- lifecycle -------------------------------------------------------------------------
    def connect(self) -> None:
        """Open the buses, find every node, switch the motors off (see the module docstring).
        A node that still holds from an earlier fault puts the robot into FAULT."""
        super().connect()
        holding = [j for j in range(self.n_joints) if self._node_state[j] is NodeState.HOLD]
        if holding:
            j = holding[0]
            others = f" (and {len(holding) - 1} more joints)" if len(holding) > 1 else ""
            self.raise_fault(
                f"the controller of {self.joint_names[j]} holds from before{others}: "
                f"{self._node_error[j].text}; acknowledge with clear_fault()",
                self.joint_names[j],
            )

    def write(self, command: Command) -> None:
        """Send one command for all joints (see `Robot.write`). In FAULT the command is
        dropped and a SYNC with `tick` set tells the device that one control period passed."""
        if self.state is LifecycleState.FAULT:
            self._collect(None)
            self._request(lambda b, c: Sync(c, tick=True), quiet=True)
            return
        super().write(command)

    def _do_connect(self) -> None:
        self._transport = Transport(self._can, self._open_bus)
        try:
            if self._device is not None:
                self._device.start()
            self._await_heartbeats()
            self._control(Request.DISABLE)
            self._round(None, "connect")
        except BaseException:
            self._release()
            raise

    def _do_activate(self) -> None:
        self._collect(None)
        self._control(Request.ENABLE)
        try:
            self._round(NodeState.ENABLED, "activate")
        except DeviceNotReadyError:
            self._control(Request.DISABLE, quiet=True)
            raise

    def _do_deactivate(self) -> None:
        self._collect(None)
        self._control(Request.DISABLE, quiet=True)

    def _do_clear_fault(self) -> None:
        self._collect(None)
        self._control(Request.CLEAR_FAULT)
        self._reset_tracking()
        self._round(NodeState.DISABLED, "clear_fault")

    def _do_close(self) -> None:
        self._release()

    def _do_safe_stop(self) -> None:
        self._control(Request.HOLD, quiet=True)

    def _now(self) -> float:
        return self._time

    # -- I/O -------------------------------------------------------------------------------
    def _do_read(self) -> JointState:
        if self._pending is None:
            self._request(lambda b, c: Sync(c), quiet=self.state is LifecycleState.FAULT)
        self._fault_on(self._collect(self._expected_state()))
        return JointState(self._time, self._q.copy(), self._dq.copy(), self._tau.copy())

    def _do_write(self, command: Command) -> None:
        if self._pending is not None:  # two writes without a read: collect the first
            self._fault_on(self._collect(NodeState.ENABLED))
            if self.state is LifecycleState.FAULT:
                return
        lo, hi, grid_lo, grid_hi = self._command_limits[command.mode]
        value = command.value
        outside = (value < lo) | (value > hi)
        if outside.any():
            self.stats.clamped += outside
        value = np.clip(value, grid_lo, grid_hi)
        mode = command.mode
        self._request(lambda b, c: CommandSet(mode, tuple(value[self._slots[b]].tolist()), c))

    # -- requests and their statuses -------------------------------------------------------
    def _request(self, frame_for: Callable[[int, int], Frame], *, quiet: bool = False) -> None:
        """Send one request, `frame_for(bus, counter)` (SYNC or a command set), on every bus
        with the next counter; its statuses are collected by the next `_collect`. A bus that
        refuses faults the robot (or is only counted when `quiet`: in FAULT)."""
        self._counter = (self._counter + 1) % self._codec.counter_modulus
        c = self._counter
        self._pending, self._sent_at = c, time.perf_counter()
        self.stats.requests += 1
        for b in range(len(self._slots)):
            if not self._send(b, frame_for(b, c), quiet):
                self._pending = None
                return

    def _round(self, expect: NodeState | None, action: str) -> None:
        """One SYNC round during a lifecycle call; any problem raises (the robot's state
        does not change)."""
        self._request(lambda b, c: Sync(c))
        problems = self._collect(expect, tolerate=False)
        if problems:
            raise DeviceNotReadyError(f"{action}(): " + "; ".join(p[1] for p in problems))

    def _collect(self, expect: NodeState | None, tolerate: bool = True) -> list[Problem]:
        """Wait for the statuses of the pending request from every joint, bus after bus, until
        the timeout after the request was sent. Returns what went wrong; `expect` is the
        state every node should report (None: any). `tolerate`: a joint may miss up to
        `max_missed_status` ticks in a row (the loop); otherwise one missing status is a
        problem (lifecycle calls)."""
        c, self._pending = self._pending, None
        if c is None:
            return []
        problems: list[Problem] = []
        timeout = (
            self._can.lockstep_timeout
            if self._can.pacing == "lockstep"
            else self._can.status_timeout
        )
        if self.state is LifecycleState.FAULT and self._silent:  # do not wait on a dead bus
            timeout = min(timeout, self._can.status_timeout)
        deadline = self._sent_at + timeout
        got = np.zeros(self.n_joints, dtype=bool)
        for b, slots in enumerate(self._slots):
            waiting = set(slots.tolist())
            while waiting:
                msg = self._recv(b, deadline - time.perf_counter(), problems)
                if msg is None:
                    break
                self._handle(b, msg, c, waiting, got, expect, problems)
        self._silent = not got.any()
        missing = np.flatnonzero(~got)
        self.stats.lost[missing] += 1
        self._missed[missing] += 1
        self._missed[got] = 0
        for j in missing:
            if self._missed[j] > (self._can.max_missed_status if tolerate else 0):
                ms = 1e3 * timeout
                why = (
                    f"; its last status repeated the old counter {self._stale_counter[j]}"
                    if self._stale_counter[j] is not None
                    else ""
                )
                problems.append(
                    (
                        self.joint_names[j],
                        f"no status from {self._where(j)} for {self._missed[j]} ticks in a row "
                        f"(each waited {ms:g} ms){why}: the controller or its bus stopped "
                        "answering",
                    )
                )
        return problems

    def _handle(
        self,
        b: int,
        msg: can.Message,
        c: int,
        waiting: set[int],
        got: np.ndarray,
        expect: NodeState | None,
        problems: list[Problem],
    ) -> None:
        if msg.is_error_frame:
            self.stats.bus_errors[b] += 1
            if msg.arbitration_id & CAN_ERR_BUSOFF:
                problems.append((None, f"{self._spec(b)} is bus-off: {self._bus_advice()}"))
            return
        if msg.arbitration_id in self._host_ids and not msg.is_extended_id:
            own = (msg.arbitration_id, bytes(msg.data))
            if own in self._sent[b]:
                self._sent[b].remove(own)  # our own frame, echoed by the interface
            else:
                self.stats.foreign[b] += 1
                problems.append(
                    (
                        None,
                        f"{self._spec(b)} carries a frame with the host's id "
                        f"0x{msg.arbitration_id:03x} that this host did not send: a second "
                        "host (or a replayed frame) on the bus; stop it before clear_fault()",
                    )
                )
            return
        try:
            frame = self._codec.decode(msg)
        except ProtocolError as exc:
            j = self._joint_of_id.get((b, msg.arbitration_id))
            name = self.joint_names[j] if j is not None else None
            problems.append((name, f"a frame on {self._spec(b)} does not decode ({exc})"))
            return
        if isinstance(frame, Status):
            j = self._joint_at.get((b, frame.node))
            if j is None:
                self.stats.foreign[b] += 1
                return
            d = self._codec.counter_delta(frame.counter, c)
            if d == 0 and j in waiting:
                waiting.discard(j)
                got[j] = True
                self._stale_counter[j] = None
                self._accept(j, frame, expect, problems)
            elif d == 0:
                self.stats.duplicates[j] += 1
            elif d < 0:
                self.stats.stale[j] += 1
                self._stale_counter[j] = frame.counter
            else:
                problems.append(
                    (
                        self.joint_names[j],
                        f"the status of {self.joint_names[j]} answers request {frame.counter}, "
                        f"which the host has not sent (it is at {c}): a corrupted frame or a "
                        "second host on the bus",
                    )
                )
        elif isinstance(frame, Heartbeat):
            self._on_heartbeat(b, frame, problems)

    def _accept(self, j: int, s: Status, expect: NodeState | None, problems: list[Problem]) -> None:
        """Check one fresh status and take its values."""
        name = self.joint_names[j]
        self._node_state[j], self._node_error[j] = s.state, s.error
        if expect is not None and s.state is not expect:
            if s.state is NodeState.HOLD:
                problems.append((name, f"the controller of {name} holds: {s.error.text}"))
            else:
                problems.append(
                    (
                        name,
                        f"the controller of {name} is {s.state.value}, expected "
                        f"{expect.value} (restarted, or switched by someone else)",
                    )
                )
        offset = self._clock_offset
        if self._clock_raw is not None and s.time < self._clock_raw - self._time_wrap / 2:
            offset += self._time_wrap  # the device clock wrapped around
        t = s.time + offset
        requests = self.stats.requests
        implausible = self.plausibility.check(j, s.position, s.velocity, s.torque, t, requests)
        if implausible:
            problems.append((name, f"the status of {name} {implausible}"))
            return
        self._clock_raw, self._clock_offset = s.time, offset
        self._q[j], self._dq[j], self._tau[j] = s.position, s.velocity, s.torque
        self.plausibility.take(j, s.position, t, requests)
        self._time = max(self._time, t)

    def _on_heartbeat(self, b: int, hb: Heartbeat, problems: list[Problem]) -> None:
        j = self._joint_at.get((b, hb.node))
        if j is None:
            self.stats.foreign[b] += 1
            return
        restarted = hb.state is NodeState.BOOT and self._heard[j]
        self._heard[j] = True
        if restarted:
            self.stats.restarts[j] += 1
            if self.state is LifecycleState.ACTIVE:
                name = self.joint_names[j]
                problems.append(
                    (
                        name,
                        f"the controller of {name} restarted (boot-up heartbeat): its motors "
                        "are off and its commands lost; clear_fault(), then activate()",
                    )
                )

    def _await_heartbeats(self) -> None:
        """Wait until every node has sent a heartbeat (connect)."""
        deadline = time.perf_counter() + self._can.connect_timeout
        problems: list[Problem] = []
        for b, slots in enumerate(self._slots):
            while not self._heard[slots].all():
                msg = self._recv(b, deadline - time.perf_counter(), problems)
                if msg is None:
                    break
                frame = None if msg.is_error_frame else self._decode_quietly(msg)
                if isinstance(frame, Heartbeat):
                    self._on_heartbeat(b, frame, problems)
        silent = [self._where(j) for j in np.flatnonzero(~self._heard)]
        if problems or silent:
            what = [p[1] for p in problems]
            if silent:
                what.append(
                    f"no heartbeat within {self._can.connect_timeout:g} s from "
                    f"{', '.join(silent)}: is the robot powered (or `torobo device` running), "
                    "the bus up and every node id right?"
                )
            raise DeviceNotReadyError("connect(): " + "; ".join(what))

    # -- frames out, frames in -------------------------------------------------------------
    def _control(self, request: Request, *, quiet: bool = False) -> None:
        """Send one NODE_CONTROL to every node of every bus."""
        if self._transport is None:
            return
        self._control_counter = (self._control_counter + 1) % self._codec.counter_modulus
        for b in range(len(self._slots)):
            self._send(b, NodeControl(request, 0, self._control_counter), quiet)

    def _send(self, b: int, frame, quiet: bool) -> bool:
        msg = self._codec.encode(frame)
        self._sent[b].append((msg.arbitration_id, bytes(msg.data)))
        assert self._transport is not None  # open from connect to close
        try:
            self._transport.send(b, msg)
            return True
        except BusError as exc:
            self.stats.bus_errors[b] += 1
            if quiet:
                return False
            if self.state in (LifecycleState.ACTIVE, LifecycleState.INACTIVE):
                self.raise_fault(f"{exc}: {self._bus_advice()}")
                return False
            raise

    def _recv(self, b: int, timeout: float, problems: list[Problem]) -> can.Message | None:
        assert self._transport is not None  # open from connect to close
        try:
            return self._transport.recv(b, timeout)
        except BusError as exc:
            self.stats.bus_errors[b] += 1
            problems.append((None, f"{exc}: {self._bus_advice()}"))
            return None

    def _decode_quietly(self, msg: can.Message):
        try:
            return self._codec.decode(msg)
        except ProtocolError:
            return None

    def _fault_on(self, problems: list[Problem]) -> None:
        if problems:
            joint, reason = problems[0]
            self.raise_fault(reason, joint)

    # -- helpers ---------------------------------------------------------------------------
    def _expected_state(self) -> NodeState | None:
        return {
            LifecycleState.ACTIVE: NodeState.ENABLED,
            LifecycleState.INACTIVE: NodeState.DISABLED,
        }.get(self.state)

    def _reset_tracking(self) -> None:
        """Forget per-joint history (missed ticks, last fresh status) after a fault is cleared."""
        self._missed = np.zeros(self.n_joints, dtype=np.int64)
        self.plausibility.reset()
        self._stale_counter: list[int | None] = [None] * self.n_joints

    def _where(self, j: int | np.integer) -> str:
        return f"{self.joint_names[j]} (node {self._node[j]} on {self._spec(int(self._bus_of[j]))})"

    def _spec(self, b: int) -> str:
        return str(self._transport.specs[b]) if self._transport else f"bus {b}"

    def _bus_advice(self) -> str:
        return (
            "check the cabling, the 120 ohm termination at both ends, and that every node runs "
            f"at {self._can.bitrate}/{self._can.data_bitrate} bit/s (CAN FD); then clear_fault()"
        )

    def _release(self) -> None:
        if self._device is not None:
            self._device.stop()
        if self._transport is not None:
            self._transport.close()
            self._transport = None


def _on_grid(
    lo: np.ndarray, hi: np.ndarray, codec: Codec, mode: CommandMode
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The limits and the largest range inside them that the frame's scaled integers carry
    exactly, so that rounding in the encoder never puts a command past a limit."""
    step = codec.command_resolution(mode)
    return lo, hi, np.ceil(lo / step - 1e-6) * step, np.floor(hi / step + 1e-6) * step
