"""Lockstep: the virtual controllers share one physics, which advances when each has asked
for time (a packet's timestamp says until when), or after a quarter of `lockstep_timeout`
of wall time with those that did; the others keep their references."""

from __future__ import annotations

import time

from torobo.hal.master_controller.protocol import UNVERIFIED

REACH_US = round(1.0 / UNVERIFIED.timestamp_s)  # a stamp further ahead asks no time


class LockstepGate:
    """Which controllers asked to run until when, and how long to wait for the rest.

    Args:
        period_us: the device period [timestamp counts].
        wait: how long to wait for a controller that has not asked [s of wall time].
    """

    def __init__(self, period_us: int, wait: float) -> None:
        self._period_us = period_us
        self._wait = wait
        self._wants: dict[int, tuple[int, int]] = {}  # controller -> (until, stamp to echo)
        self.deadline: float | None = None  # wall time to run with those that asked [s]

    def until(self, stamp: int, now_us: int) -> int | None:
        """The device time [counts] a packet stamped `stamp` asks to run until (whole
        periods), at device time `now_us`; None if it asks for no time (a stamp within the
        current period, behind it, or more than 1 s ahead: a host stamping with its own
        clock), to be answered at once."""
        until = stamp // self._period_us * self._period_us
        return until if now_us < until <= now_us + REACH_US else None

    def ask(self, c: int, until: int, stamp: int) -> None:
        """Controller `c` asks to run until `until` and then echo `stamp`."""
        self._wants[c] = (until, stamp)
        if self.deadline is None:
            self.deadline = time.perf_counter() + self._wait

    def waiting(self, c: int) -> bool:
        """Whether controller `c` waits for time to pass (its answer comes then)."""
        return c in self._wants

    def drop(self, c: int) -> None:
        """Forget what controller `c` asked (it restarted)."""
        self._wants.pop(c, None)

    def asked_by(self, controllers: set[int]) -> bool:
        """Whether every one of `controllers` has asked."""
        return controllers <= set(self._wants)

    def open(self) -> int | None:
        """The earliest time asked [counts] (None: nobody asked); the wait ends."""
        self.deadline = None
        if not self._wants:
            return None
        return min(u for u, _ in self._wants.values())

    def not_asked(self, controllers: set[int]) -> set[int]:
        """Those of `controllers` that have not asked."""
        return controllers - set(self._wants)

    def reached(self, now_us: int) -> list[tuple[int, int]]:
        """(controller, stamp to echo) of every one whose time has come at `now_us`."""
        done = [(c, echo) for c, (u, echo) in self._wants.items() if u <= now_us]
        for c, _ in done:
            del self._wants[c]
        return done

    def rearm(self) -> None:
        """Wait again for those still asking."""
        if self._wants:
            self.deadline = time.perf_counter() + self._wait
