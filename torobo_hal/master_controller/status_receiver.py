"""The status that answers a host packet, picked from what a link delivers: packets that do
not decode are counted (and why is kept), older echoes are stale, an echo of a stamp not yet
sent is a second host or a corrupted packet."""

from __future__ import annotations

import time
from collections.abc import Callable

from torobo.hal.master_controller.controller_map import ControllerMap
from torobo.hal.master_controller.errors import LinkError, PacketError
from torobo.hal.master_controller.messages import StatusPacket
from torobo.hal.master_controller.stats import MasterControllerStats
from torobo.hal.master_controller.status_check import Problem
from torobo.hal.master_controller.transport import Link


class StatusReceiver:
    """Receives statuses per controller; counts bad, stale and ahead packets in `stats`.

    Args:
        controllers: the controllers, their joints and codecs.
        stats: the backend's counters, updated in place.
        max_resends: how often a command is sent again for want of confirmation.
        confirm_timeout: how long to wait for each confirmation [s].
    """

    def __init__(
        self,
        controllers: ControllerMap,
        stats: MasterControllerStats,
        max_resends: int,
        confirm_timeout: float,
    ) -> None:
        self._map = controllers
        self._stats = stats
        self._max_resends = max_resends
        self._confirm_timeout = confirm_timeout
        self.bad: list[str | None] = [None] * len(controllers)  # why the last did not decode

    def confirm(
        self,
        link: Link,
        c: int,
        stamp: int,
        last_sent: int,
        resend: Callable[[], None],
        problems: list[Problem],
    ) -> StatusPacket | None:
        """The status confirming the command stamped `stamp` to controller `c`: waited for
        `confirm_timeout` after each sending, `resend()` at most `max_resends` times (each
        counted in `stats.resends`); None if none came."""
        for attempt in range(self._max_resends + 1):
            if attempt:
                self._stats.resends[c] += 1
                resend()
            deadline = time.perf_counter() + self._confirm_timeout
            status = self.receive(link, c, stamp, last_sent, deadline, problems)
            if status is not None:
                return status
        return None

    def receive(
        self,
        link: Link,
        c: int,
        stamp: int,
        last_sent: int,
        deadline: float,
        problems: list[Problem],
    ) -> StatusPacket | None:
        """The status of controller `c` on `link` that echoes `stamp`, or None by the
        deadline (wall time [s]). One echoing a stamp past `last_sent` (the last this host
        sent) is a problem; one echoing an older stamp is stale."""
        while True:
            try:
                data = link.recv(deadline - time.perf_counter())
            except LinkError:
                return None
            if data is None:
                return None
            try:
                status = self._map.codecs[c].decode_status(data)
            except PacketError as exc:
                self._stats.bad[c] += 1
                self.bad[c] = str(exc)
                continue
            if status.host_timestamp == stamp:
                self.bad[c] = None
                return status
            if status.host_timestamp < stamp:
                self._stats.stale[c] += 1
            elif status.host_timestamp > last_sent:
                self._stats.ahead[c] += 1
                problems.append(
                    (
                        self._map.joints[c][0],
                        f"the controller {self._map.names[c]} answers host timestamp "
                        f"{status.host_timestamp}, which this host has not sent (it is at "
                        f"{last_sent}): a second host or a corrupted packet; stop it "
                        "before clear_fault()",
                    )
                )
