"""The statuses of one tick, from every controller: a controller without one keeps its last
values (counted lost) until it has missed more than `max_missed_status` ticks in a row; a
status is taken whole, and only if it is plausible (and, outside FAULT, nothing is wrong)."""

from __future__ import annotations

import numpy as np

from torobo.hal.config import MasterControllerBackend
from torobo.hal.master_controller.controller_map import ControllerMap, advice
from torobo.hal.master_controller.messages import ControlMode
from torobo.hal.master_controller.readings import Readings
from torobo.hal.master_controller.stats import MasterControllerStats
from torobo.hal.master_controller.status_check import Problem, StatusCheck
from torobo.hal.master_controller.status_receiver import StatusReceiver
from torobo.hal.master_controller.transport import Link, LinkSpec


class TickCollector:
    """Collects a tick's statuses and counts each controller's missed ticks in a row.

    Args:
        mc: the `backend.master_controller` section (timeouts, pacing, `max_missed_status`).
        controllers: the controllers and their joints.
        receiver: picks the status echoing a stamp from a link.
        check: what is wrong in a status.
        readings: the joint state, given every status taken.
        stats: the backend's counters, updated in place.
    """

    def __init__(
        self,
        mc: MasterControllerBackend,
        controllers: ControllerMap,
        receiver: StatusReceiver,
        check: StatusCheck,
        readings: Readings,
        stats: MasterControllerStats,
    ) -> None:
        self._mc = mc
        self._map = controllers
        self._receiver = receiver
        self._check = check
        self._readings = readings
        self._stats = stats
        self._missed = np.zeros(len(controllers), dtype=np.int64)

    def reset(self) -> None:
        """Forget the missed ticks (a fault cleared)."""
        self._missed[:] = 0

    def collect(
        self,
        links: list[Link],
        specs: list[LinkSpec],
        stamp: int,
        last_sent: int,
        sent_at: float,
        *,
        quiet: bool,
        mode: ControlMode | None,
    ) -> list[Problem]:
        """Wait for every controller's status echoing `stamp` (sent at wall time `sent_at`;
        `last_sent`: the last stamp sent); what went wrong. `quiet` (in FAULT): wait briefly,
        report nothing, take what is plausible. `mode`: the robot is active, every joint
        must be servo-on in this control mode."""
        mc = self._mc
        timeout = mc.lockstep_timeout if mc.pacing == "lockstep" else mc.status_timeout
        if quiet:
            timeout = min(timeout, mc.status_timeout)
        deadline = sent_at + timeout
        problems: list[Problem] = []
        requests = self._stats.requests
        for c in range(len(self._map)):
            status = self._receiver.receive(links[c], c, stamp, last_sent, deadline, problems)
            if status is None:
                self._stats.lost[c] += 1
                self._missed[c] += 1
                if self._missed[c] > mc.max_missed_status and not quiet:
                    problems.append(self._silent(c, specs[c], timeout))
                continue
            self._missed[c] = 0
            implausible = self._check.implausible(c, status, requests)
            if not quiet:
                problems += implausible or self._check.faults(c, status, mode)
            if not implausible and (quiet or not problems):
                self._readings.take(c, status, requests)
        return [] if quiet else problems

    def _silent(self, c: int, spec: LinkSpec, timeout: float) -> Problem:
        """Controller `c` missed more ticks in a row than allowed, in words."""
        joints = self._map.joints[c]
        bad = self._receiver.bad[c]
        bad = f"; the last did not decode: {bad}" if bad else ""
        return (
            joints[0],
            f"no status from the controller {spec} for {self._missed[c]} ticks in a row (each "
            f"waited {1e3 * timeout:g} ms{bad}): its joints {', '.join(joints)} are not under "
            f"control: {advice(spec)}",
        )
