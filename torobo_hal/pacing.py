"""Pacing of simulated time against the wall clock, for the MuJoCo backend and the virtual
Torobo's simulation.

`lockstep`: simulated time advances only when the caller steps, as fast as it can; results are
deterministic whatever the machine's speed. `realtime`: simulated time tracks the wall clock
from an anchor (the first paced step after `reset()`): a step never returns before its end
time has passed on the wall clock, and a caller that comes late finds the device has kept
running with its previous command for the periods it missed, as real hardware would.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable


class Pacer:
    """Maps simulated time to wall time.

    Args:
        realtime: pace to the wall clock (False: lockstep, never wait).
        period: control period [s].
        clock: wall clock [s] (monotonic).
        sleep: sleeps for a duration [s].
    """

    def __init__(
        self,
        realtime: bool,
        period: float,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.realtime = realtime
        self.period = period
        self._clock = clock
        self._sleep = sleep
        self._offset: float | None = None  # wall time minus simulated time

    def reset(self) -> None:
        """Forget the anchor: the next paced step re-anchors simulated time to the wall clock
        (after activation, or a pause while the motors were off)."""
        self._offset = None

    def missed_periods(self, sim_time: float) -> int:
        """Whole control periods the simulation is behind the wall clock at `sim_time` [s]
        (0 in lockstep, and on the first call after a reset, which anchors the clock)."""
        if not self.realtime:
            return 0
        now = self._clock()
        if self._offset is None:
            self._offset = now - sim_time
            return 0
        behind = now - (sim_time + self._offset)
        return max(0, math.floor(behind / self.period + 1e-9))

    def wait_until(self, sim_time: float) -> None:
        """Sleep until the wall clock reaches simulated time `sim_time` [s] (realtime only)."""
        if not self.realtime or self._offset is None:
            return
        remaining = sim_time + self._offset - self._clock()
        if remaining > 0:
            self._sleep(remaining)
