"""Who sets the pace of the control loop, and how late ticks are counted.

Each tick calls `wait()` before it reads the robot, then `period_index(device_time)`.
Every clock gives each tick its period index: the number of control periods since the run
started. It is the tick count in lockstep; in real time it jumps over periods a late tick
missed, so the loop keeps phase by skipping whole periods instead of bursting to catch up
(ros2_control's rule). A jump is one overrun; the periods jumped over are `skipped`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Protocol


class Clock(Protocol):
    """What the loop needs from a clock."""

    realtime: bool  # the planner then runs in a worker thread
    overruns: int  # ticks that ended after their period was over
    skipped: int  # periods without a tick because of them

    def start(self) -> None:
        """The run starts now."""

    def wait(self) -> None:
        """Called before each tick reads the robot (a pacing clock sleeps here)."""

    def period_index(self, device_time: float) -> int:
        """Period index of this tick, given the reading's device time [s]."""


class Lockstep:
    """Simulation in lockstep: the robot advances one period per `write()`; never wait, never
    late. Deterministic whatever the machine's speed."""

    realtime = False

    def __init__(self) -> None:
        self.overruns = 0
        self.skipped = 0
        self._period = -1

    def start(self) -> None:
        self._period = -1

    def wait(self) -> None:
        pass

    def period_index(self, device_time: float) -> int:
        """Period index of this tick."""
        self._period += 1
        return self._period


class WallClock:
    """The loop paces itself to the wall clock: the tick of period k starts at t0 + k period.

    Args:
        period: control period [s].
        now: monotonic clock [s].
        sleep: sleeps for a duration [s].
    """

    realtime = True

    def __init__(
        self,
        period: float,
        now: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.period = period
        self._now = now
        self._sleep = sleep
        self.overruns = 0
        self.skipped = 0
        self._t0 = 0.0
        self._period = -1

    def start(self) -> None:
        self._t0 = self._now()
        self._period = -1

    def period_index(self, device_time: float) -> int:
        return self._period

    def wait(self) -> None:
        """Sleep until the next period starts. If the previous tick ended after its own
        period was over, that is an overrun: the period in progress is skipped too, and the
        tick starts at the next boundary."""
        due = self._period + 1
        now = self._now()
        if now > self._t0 + due * self.period and self._period >= 0:
            self.overruns += 1
            late = math.floor((now - self._t0) / self.period) + 1
            self.skipped += late - due
            due = late
        remaining = self._t0 + due * self.period - self._now()
        if remaining > 0:
            self._sleep(remaining)
        self._period = due


class DeviceClock:
    """The robot paces the loop: its `write()` returns when its period is over (the MuJoCo
    backend in realtime pacing; a device that blocks on its cycle). The period index comes
    from the device time of the reading; a jump means the device ran periods on its own
    with the previous command while the loop was late.

    Args:
        period: control period [s].
    """

    realtime = True

    def __init__(self, period: float) -> None:
        self.period = period
        self.overruns = 0
        self.skipped = 0
        self._t0: float | None = None
        self._period = -1

    def start(self) -> None:
        self._t0 = None
        self._period = -1

    def wait(self) -> None:
        pass

    def period_index(self, device_time: float) -> int:
        if self._t0 is None:
            self._t0 = device_time
        index = round((device_time - self._t0) / self.period)
        if index > self._period + 1:
            self.overruns += 1
            self.skipped += index - self._period - 1
        self._period = max(index, self._period + 1)
        return self._period
