"""The statuses that answer one request: which joints answered, which are late, stale or
ahead, whether each answer is plausible, and the joint state they carry."""

from __future__ import annotations

import time

import numpy as np

from torobo.hal.can.bus_map import BusMap
from torobo.hal.can.codec import Codec
from torobo.hal.can.device_clock import DeviceClock
from torobo.hal.can.inbox import Inbox, Problem
from torobo.hal.can.messages import Heartbeat, NodeState, Status
from torobo.hal.can.node_tracker import NodeTracker
from torobo.hal.can.stats import CanStats
from torobo.hal.can.transport import Transport
from torobo.hal.config import CanBackend
from torobo.hal.plausibility import PlausibilityCheck


class StatusCollector:
    """Collects the statuses of each request and keeps the joint state they carry.

    A joint whose status is missing keeps its last value (counted in `stats.lost`) until it
    has missed more than `max_missed_status` requests in a row; a status that fails the
    plausibility check is not taken at all.

    Args:
        can: the `backend.can` section (timeouts, pacing, `max_missed_status`).
        bus_map: the arrangement of joints on the buses.
        codec: the protocol codec, for counter arithmetic.
        inbox: receives and sorts the frames.
        nodes: the nodes' own reports, updated here.
        plausibility: the shared check of each status against its bounds and the last one.
        clock: the device clock, advanced by each plausible status.
        stats: the backend's counters, updated in place.
        home: the joint positions [rad] until the first status (config order).
    """

    def __init__(
        self,
        can: CanBackend,
        bus_map: BusMap,
        codec: Codec,
        inbox: Inbox,
        nodes: NodeTracker,
        plausibility: PlausibilityCheck,
        clock: DeviceClock,
        stats: CanStats,
        home: np.ndarray,
    ) -> None:
        self._can = can
        self._map = bus_map
        self._codec = codec
        self._inbox = inbox
        self._nodes = nodes
        self._plausibility = plausibility
        self._clock = clock
        self._stats = stats
        n = len(home)
        self.q, self.dq, self.tau = home.copy(), np.zeros(n), np.zeros(n)
        self.silent = False  # the last collected request got no status at all
        self.reset()

    def reset(self) -> None:
        """Forget per-joint history (missed ticks, last fresh status) after a fault is cleared."""
        n = len(self.q)
        self._missed = np.zeros(n, dtype=np.int64)
        self._plausibility.reset()
        self._stale_counter: list[int | None] = [None] * n

    def collect(
        self,
        transport: Transport,
        c: int,
        sent_at: float,
        expect: NodeState | None,
        *,
        tolerate: bool,
        in_fault: bool,
        active: bool,
    ) -> list[Problem]:
        """Wait for the statuses of request `c` (sent at wall time `sent_at`) from every
        joint, bus after bus, until the timeout after the request was sent. Returns what went
        wrong; `expect` is the state every node should report (None: any). `tolerate`: a joint
        may miss up to `max_missed_status` ticks in a row (the loop); otherwise one missing
        status is a problem (lifecycle calls). `in_fault` and the last request unanswered:
        the bus is dead, do not wait long on it. `active`: a node's restart is a problem."""
        problems: list[Problem] = []
        can = self._can
        timeout = can.lockstep_timeout if can.pacing == "lockstep" else can.status_timeout
        if in_fault and self.silent:  # do not wait on a dead bus
            timeout = min(timeout, can.status_timeout)
        deadline = sent_at + timeout
        got = np.zeros(len(self.q), dtype=bool)
        for b, slots in enumerate(self._map.slots):
            waiting = set(slots.tolist())
            while waiting:
                msg = self._inbox.recv(transport, b, deadline - time.perf_counter(), problems)
                if msg is None:
                    break
                sorted_ = self._inbox.sort(b, msg, problems)
                if sorted_ is None:
                    continue
                j, frame = sorted_
                if isinstance(frame, Status):
                    self._on_status(j, frame, c, waiting, got, expect, problems)
                else:
                    self.on_heartbeat(j, frame, active, problems)
        self.silent = not got.any()
        self._tally(got, timeout, can.max_missed_status if tolerate else 0, problems)
        return problems

    def on_heartbeat(self, j: int, hb: Heartbeat, active: bool, problems: list[Problem]) -> None:
        """Take a heartbeat; a restart is counted, and a problem while `active`."""
        if not self._nodes.heartbeat(j, hb.state):
            return
        self._stats.restarts[j] += 1
        if active:
            name = self._map.names[j]
            problems.append(
                (
                    name,
                    f"the controller of {name} restarted (boot-up heartbeat): its motors "
                    "are off and its commands lost; clear_fault(), then activate()",
                )
            )

    def _on_status(
        self,
        j: int,
        frame: Status,
        c: int,
        waiting: set[int],
        got: np.ndarray,
        expect: NodeState | None,
        problems: list[Problem],
    ) -> None:
        d = self._codec.counter_delta(frame.counter, c)
        if d == 0 and j in waiting:
            waiting.discard(j)
            got[j] = True
            self._stale_counter[j] = None
            self._accept(j, frame, expect, problems)
        elif d == 0:
            self._stats.duplicates[j] += 1
        elif d < 0:
            self._stats.stale[j] += 1
            self._stale_counter[j] = frame.counter
        else:
            name = self._map.names[j]
            problems.append(
                (
                    name,
                    f"the status of {name} answers request {frame.counter}, "
                    f"which the host has not sent (it is at {c}): a corrupted frame or a "
                    "second host on the bus",
                )
            )

    def _accept(self, j: int, s: Status, expect: NodeState | None, problems: list[Problem]) -> None:
        """Check one fresh status and take its values."""
        name = self._map.names[j]
        self._nodes.report(j, s.state, s.error)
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
        t, offset = self._clock.unwrap(s.time)
        requests = self._stats.requests
        implausible = self._plausibility.check(j, s.position, s.velocity, s.torque, t, requests)
        if implausible:
            problems.append((name, f"the status of {name} {implausible}"))
            return
        self._clock.take(s.time, offset, t)
        self.q[j], self.dq[j], self.tau[j] = s.position, s.velocity, s.torque
        self._plausibility.take(j, s.position, t, requests)

    def _tally(self, got: np.ndarray, timeout: float, limit: int, problems: list[Problem]) -> None:
        """Count the joints that did not answer; past `limit` ticks in a row, a problem."""
        missing = np.flatnonzero(~got)
        self._stats.lost[missing] += 1
        self._missed[missing] += 1
        self._missed[got] = 0
        for j in missing:
            if self._missed[j] > limit:
                ms = 1e3 * timeout
                why = (
                    f"; its last status repeated the old counter {self._stale_counter[j]}"
                    if self._stale_counter[j] is not None
                    else ""
                )
                problems.append(
                    (
                        self._map.names[j],
                        f"no status from {self._map.where(int(j))} for {self._missed[j]} ticks "
                        f"in a row (each waited {ms:g} ms){why}: the controller or its bus stopped "
                        "answering",
                    )
                )
