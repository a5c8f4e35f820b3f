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
from collections.abc import Callable
from typing import Protocol

import can

from torobo.hal.can.bus_map import BusMap
from torobo.hal.can.codec import Codec
from torobo.hal.can.command_limits import CommandLimits
from torobo.hal.can.device_clock import DeviceClock
from torobo.hal.can.errors import BusError, DeviceNotReadyError
from torobo.hal.can.inbox import CAN_ERR_BUSOFF as CAN_ERR_BUSOFF  # its home before the split
from torobo.hal.can.inbox import Inbox, Problem
from torobo.hal.can.messages import CommandSet, Frame, NodeControl, NodeState, Request, Sync
from torobo.hal.can.node_tracker import NodeTracker
from torobo.hal.can.stats import CanStats
from torobo.hal.can.statuses import StatusCollector
from torobo.hal.can.transport import BusSpec, Transport, open_bus
from torobo.hal.config import HalConfig
from torobo.hal.errors import ConfigError
from torobo.hal.plausibility import PlausibilityCheck
from torobo.hal.robot import Command, JointState, LifecycleState, Robot


class LocalDevice(Protocol):
    """A device simulation the backend starts on connect and stops on close."""

    def start(self) -> None: ...

    def stop(self) -> None: ...


class CanRobot(Robot):
    """A robot YAML's robot driven over CAN (`backend.type: can`).

    Built from parts with one concern each: where the joints are (`BusMap`), the limits a
    command is clipped to (`CommandLimits`), the frames coming in (`Inbox`), the nodes' own
    reports (`NodeTracker`), the device's clock (`DeviceClock`), and the statuses answering
    each request (`StatusCollector`, with the shared `PlausibilityCheck`). What stays here is
    the lifecycle, the requests going out and the turning of problems into faults.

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
        self._map = BusMap(config, self._codec)
        self._limits = CommandLimits(config, self._codec)
        self.plausibility = PlausibilityCheck(config, self._can.plausibility)
        self.stats = CanStats.zeros(self.n_joints, self._map.n_buses)
        self._inbox = Inbox(self._map, self._codec, self.stats)
        self._nodes = NodeTracker(self.n_joints)
        self._clock = DeviceClock(self._codec)
        self._statuses = StatusCollector(
            self._can,
            self._map,
            self._codec,
            self._inbox,
            self._nodes,
            self.plausibility,
            self._clock,
            self.stats,
            config.joint_array("home"),
        )
        self._transport: Transport | None = None
        self._counter = 0  # last request counter sent
        self._control_counter = 0  # last NODE_CONTROL counter sent
        self._pending: int | None = None  # request whose statuses are not collected yet
        self._sent_at = 0.0  # wall time the pending request went out [s]

    # -- lifecycle -------------------------------------------------------------------------
    def connect(self) -> None:
        """Open the buses, find every node, switch the motors off (see the module docstring).
        A node that still holds from an earlier fault puts the robot into FAULT."""
        super().connect()
        holding = self._nodes.holding()
        if holding:
            j = holding[0]
            others = f" (and {len(holding) - 1} more joints)" if len(holding) > 1 else ""
            self.raise_fault(
                f"the controller of {self.joint_names[j]} holds from before{others}: "
                f"{self._nodes.error[j].text}; acknowledge with clear_fault()",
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
        self._statuses.reset()
        self._round(NodeState.DISABLED, "clear_fault")

    def _do_close(self) -> None:
        self._release()

    def _do_safe_stop(self) -> None:
        self._control(Request.HOLD, quiet=True)

    def _now(self) -> float:
        return self._clock.now

    # -- I/O -------------------------------------------------------------------------------
    def _do_read(self) -> JointState:
        if self._pending is None:
            self._request(lambda b, c: Sync(c), quiet=self.state is LifecycleState.FAULT)
        self._fault_on(self._collect(self._expected_state()))
        s = self._statuses
        return JointState(self._clock.now, s.q.copy(), s.dq.copy(), s.tau.copy())

    def _do_write(self, command: Command) -> None:
        if self._pending is not None:  # two writes without a read: collect the first
            self._fault_on(self._collect(NodeState.ENABLED))
            if self.state is LifecycleState.FAULT:
                return
        value, outside = self._limits.clip(command)
        if outside.any():
            self.stats.clamped += outside
        mode, slots = command.mode, self._map.slots
        self._request(lambda b, c: CommandSet(mode, tuple(value[slots[b]].tolist()), c))

    # -- requests and their statuses -------------------------------------------------------
    def _request(self, frame_for: Callable[[int, int], Frame], *, quiet: bool = False) -> None:
        """Send one request, `frame_for(bus, counter)` (SYNC or a command set), on every bus
        with the next counter; its statuses are collected by the next `_collect`. A bus that
        refuses faults the robot (or is only counted when `quiet`: in FAULT)."""
        self._counter = (self._counter + 1) % self._codec.counter_modulus
        c = self._counter
        self._pending, self._sent_at = c, time.perf_counter()
        self.stats.requests += 1
        for b in range(self._map.n_buses):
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
        """The problems with the statuses of the pending request (see
        `StatusCollector.collect`); none if no request is pending."""
        c, self._pending = self._pending, None
        if c is None:
            return []
        assert self._transport is not None  # open from connect to close
        return self._statuses.collect(
            self._transport,
            c,
            self._sent_at,
            expect,
            tolerate=tolerate,
            in_fault=self.state is LifecycleState.FAULT,
            active=self.state is LifecycleState.ACTIVE,
        )

    def _await_heartbeats(self) -> None:
        """Wait until every node has sent a heartbeat (connect)."""
        deadline = time.perf_counter() + self._can.connect_timeout
        problems: list[Problem] = []
        assert self._transport is not None  # opened by connect before this
        for b, slots in enumerate(self._map.slots):
            while not self._nodes.heard[slots].all():
                msg = self._inbox.recv(self._transport, b, deadline - time.perf_counter(), problems)
                if msg is None:
                    break
                heartbeat = self._inbox.heartbeat(b, msg)
                if heartbeat is not None:
                    active = self.state is LifecycleState.ACTIVE
                    self._statuses.on_heartbeat(*heartbeat, active, problems)
        silent = [self._map.where(j) for j in self._nodes.unheard()]
        if problems or silent:
            what = [p[1] for p in problems]
            if silent:
                what.append(
                    f"no heartbeat within {self._can.connect_timeout:g} s from "
                    f"{', '.join(silent)}: is the robot powered (or `torobo device` running), "
                    "the bus up and every node id right?"
                )
            raise DeviceNotReadyError("connect(): " + "; ".join(what))

    # -- frames out ------------------------------------------------------------------------
    def _control(self, request: Request, *, quiet: bool = False) -> None:
        """Send one NODE_CONTROL to every node of every bus."""
        if self._transport is None:
            return
        self._control_counter = (self._control_counter + 1) % self._codec.counter_modulus
        for b in range(self._map.n_buses):
            self._send(b, NodeControl(request, 0, self._control_counter), quiet)

    def _send(self, b: int, frame, quiet: bool) -> bool:
        msg = self._codec.encode(frame)
        self._inbox.sent(b, msg)
        assert self._transport is not None  # open from connect to close
        try:
            self._transport.send(b, msg)
            return True
        except BusError as exc:
            self.stats.bus_errors[b] += 1
            if quiet:
                return False
            if self.state in (LifecycleState.ACTIVE, LifecycleState.INACTIVE):
                self.raise_fault(f"{exc}: {self._map.advice()}")
                return False
            raise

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

    def _release(self) -> None:
        if self._device is not None:
            self._device.stop()
        if self._transport is not None:
            self._transport.close()
            self._transport = None
