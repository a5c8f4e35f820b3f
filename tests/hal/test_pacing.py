"""Pacing of simulated time against a (fake, deterministic) wall clock."""

from __future__ import annotations

import pytest

from torobo.hal.pacing import Pacer


class FakeClock:
    """A wall clock that moves only when told to (or when slept on)."""

    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


def test_lockstep_never_waits_nor_counts_lateness():
    """Lockstep: no missed periods, no sleeping, whatever the wall clock does."""
    clock = FakeClock()
    pacer = Pacer(False, 0.001, clock=clock, sleep=clock.sleep)
    assert pacer.missed_periods(0.0) == 0
    clock.now += 5.0
    assert pacer.missed_periods(0.001) == 0
    pacer.wait_until(10.0)
    assert clock.slept == []


def test_realtime_anchors_waits_and_counts_missed_periods():
    """Realtime: the first call anchors; a step sleeps until its end time; a caller 3.5 periods
    late has missed 3 whole periods; reset() re-anchors."""
    clock = FakeClock()
    pacer = Pacer(True, 0.001, clock=clock, sleep=clock.sleep)
    assert pacer.missed_periods(0.0) == 0  # anchor: sim 0 <-> wall 100
    clock.now += 0.0002  # stepping took 0.2 ms
    pacer.wait_until(0.001)
    assert clock.slept == [pytest.approx(0.0008)]
    assert clock.now == pytest.approx(100.001)
    clock.now += 0.0035  # the caller computed for 3.5 ms
    assert pacer.missed_periods(0.001) == 3
    assert pacer.missed_periods(0.004) == 0  # after catching up
    pacer.wait_until(0.004)  # already past: no sleep
    assert len(clock.slept) == 1
    pacer.reset()
    clock.now += 10.0
    assert pacer.missed_periods(0.005) == 0  # re-anchored, not 10 s late
