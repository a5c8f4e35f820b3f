"""What each virtual controller has seen of its host's packets: the last timestamp applied
(a repeat is a resend, answered again but not applied twice; an older one a replay or a
second stream, dropped), the link session it came in (a new host's stamps start afresh), and
the bad packets since the last answer (its communication status)."""

from __future__ import annotations

import enum

import numpy as np

from torobo.hal.master_controller.device_stats import DeviceStats


class Arrival(enum.Enum):
    """What a packet is, against the last one applied."""

    FRESH = "fresh"  # apply and answer
    RESEND = "resend"  # answer again, do not apply
    REPLAYED = "replayed"  # older than the last applied: drop, unanswered


class PacketOrder:
    """Per controller, the order of the host's packets; counts in the device's stats.

    Args:
        n_controllers: the number of controllers.
        stats: the device's counters (`packets`, `resends`, `replayed`, `bad`), in place.
    """

    def __init__(self, n_controllers: int, stats: DeviceStats) -> None:
        self._stats = stats
        self._last_ts: list[int | None] = [None] * n_controllers  # of the last packet applied
        self._session = [0] * n_controllers  # the link's session of that packet
        self.bad_since = np.zeros(n_controllers, dtype=np.int64)

    def boot(self, c: int) -> None:
        """Controller `c` powered up: no packet applied yet."""
        self._last_ts[c] = None

    def bad(self, c: int) -> None:
        """A packet to controller `c` failed the length, header or CRC check."""
        self._stats.bad[c] += 1
        self.bad_since[c] += 1

    def arrive(self, c: int, session: int, timestamp: int) -> Arrival:
        """Judge a decoded packet to controller `c` from link session `session`."""
        if session != self._session[c]:  # a new host: its stamps start afresh
            self._session[c], self._last_ts[c] = session, None
        if timestamp == self._last_ts[c]:
            self._stats.resends[c] += 1
            return Arrival.RESEND
        last = self._last_ts[c]
        if last is not None and timestamp < last:
            self._stats.replayed[c] += 1
            return Arrival.REPLAYED
        self._last_ts[c] = timestamp
        self._stats.packets[c] += 1
        return Arrival.FRESH

    def com_status(self, c: int) -> int:
        """Controller `c`'s communication status: bad packets since its last answer (at most
        255); the answer starts the count afresh."""
        status = int(min(self.bad_since[c], 255))
        self.bad_since[c] = 0
        return status
