"""The order of the host's requests on each bus, as the device sees it: a fresh request, a
duplicate, a late one, a gap, or a second sender (one counter carrying two different frames:
one host counts each counter once)."""

from __future__ import annotations

import enum

from torobo.hal.can.codec import Codec
from torobo.hal.can.device_stats import DeviceStats


class Verdict(enum.Enum):
    """What a request is, against the ones before it on its bus."""

    FRESH = "fresh"  # take it
    DUPLICATE = "duplicate"  # the same counter again, the same frame: ignore
    SECOND_STREAM = "second stream"  # the same counter, another frame: a second host
    STALE = "stale"  # an older counter: late, ignore


class RequestSequence:
    """Per bus, the last request counter taken and its frame's bytes; counts duplicates,
    stale and lost (skipped) requests in the device's stats.

    Args:
        n_buses: the number of buses.
        codec: the protocol codec, for counter arithmetic.
        stats: the device's counters, updated in place.
    """

    def __init__(self, n_buses: int, codec: Codec, stats: DeviceStats) -> None:
        self._codec = codec
        self._stats = stats
        self._n = n_buses
        self.reset()

    def reset(self) -> None:
        """Power-up: no request seen on any bus."""
        self._last: list[int | None] = [None] * self._n
        self._data: list[bytes | None] = [None] * self._n  # its frame's bytes
        self.last_tick: int | None = None  # lockstep: counter of the last tick run
        self._last_control: list[int | None] = [None] * self._n

    def judge(self, b: int, counter: int, data: bytes) -> Verdict:
        """Judge a request on bus `b`; a fresh one becomes the bus's last."""
        last = self._last[b]
        done = self.last_tick
        if last is None and done is not None and self._codec.counter_delta(counter, done) <= 0:
            last = done  # lockstep: that tick already ran without this bus; this is late
        if last is not None:
            d = self._codec.counter_delta(counter, last)
            if d == 0:
                self._stats.duplicates[b] += 1
                if self._data[b] is not None and data != self._data[b]:
                    return Verdict.SECOND_STREAM
                return Verdict.DUPLICATE
            if d < 0:
                self._stats.stale[b] += 1
                return Verdict.STALE
            self._stats.lost[b] += d - 1
        self._last[b], self._data[b] = counter, data
        return Verdict.FRESH

    def missed(self, b: int, counter: int) -> None:
        """Lockstep: tick `counter` ran without bus `b`'s request (late or lost)."""
        self._last[b], self._data[b] = counter, None

    def control(self, b: int, counter: int) -> None:
        """A NODE_CONTROL on bus `b` starts a new request sequence there (a new host counts
        from anywhere); a repeated control counter is counted as a duplicate."""
        if counter == self._last_control[b]:
            self._stats.duplicates[b] += 1
        self._last_control[b] = counter
        self._last[b], self._data[b] = None, None
        self.last_tick = None
