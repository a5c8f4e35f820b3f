"""The loop's watchdogs: a run that is unstable or cannot keep its pace is a fault, not a run
that "completed". Three guards, each one small class with a per-tick `update` that returns a
fault reason or None:

- `TorqueChatter`: a joint's torque command reversing between its limits (+limit to -limit
  and back) more often than a bound within a window: a controller chattering at its limit;
- `Overspeed`: a joint's measured speed beyond its velocity limit for more than a number of
  consecutive ticks: an oscillation or a runaway;
- `OverrunShare`: more than a share of the ticks of the last window overran their period: a
  real-time host that cannot keep its rate (lockstep has no overruns).

`Watchdog` runs the three in the tick. The per-joint arithmetic is two small compiled
kernels: on the bundled robot the whole watchdog costs about a fifth of the fast law's step
(4 us against 15-20 us on the loaded 2-core machine; the same arithmetic in numpy calls cost
three times the law's step). Python work happens only for a joint's reversal.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numba
import numpy as np

from torobo.compiling import announced


@dataclass(frozen=True)
class WatchdogLimits:
    """The bounds of the loop's watchdogs (the robot YAML's `safety` section).

    Args:
        velocity_limit: each joint's velocity limit, config order [rad/s].
        overspeed_factor: the speed bound is this many times the velocity limit [1].
        max_overspeed_ticks: consecutive ticks a joint may be faster than its bound.
        max_torque_reversals: reversals of a joint's torque command between its limits allowed
            within `chatter_window_s`.
        chatter_window_s: the window of the reversal count [s].
        max_overrun_share: share of the ticks in `overrun_window_s` that may overrun [1].
        overrun_window_s: the window of the overrun share [s].
    """

    velocity_limit: np.ndarray
    overspeed_factor: float
    max_overspeed_ticks: int
    max_torque_reversals: int
    chatter_window_s: float
    max_overrun_share: float
    overrun_window_s: float


@numba.njit(cache=True)
def _reversals(torque, limit, last, reversed_):
    """Writes into `reversed_` the joints whose command is at a limit opposite to their last
    command at a limit, updates `last` (the sign of each joint's last command at a limit) and
    returns how many joints reversed."""
    m = 0
    for i in range(torque.shape[0]):
        u = torque[i]
        if abs(u) >= limit[i]:
            sign = 1.0 if u > 0 else -1.0
            if sign * last[i] < 0:
                reversed_[m] = i
                m += 1
            last[i] = sign
    return m


@numba.njit(cache=True)
def _overspeed(velocity, limit, run, peak):
    """Counts each joint's ticks in a row beyond its limit (`run`) and its fastest speed in
    them (`peak`); returns the joint with the longest run, or -1 when none is beyond."""
    longest = -1
    for i in range(velocity.shape[0]):
        speed = abs(velocity[i])
        if speed > limit[i]:
            run[i] += 1
            peak[i] = max(peak[i], speed)
            if longest < 0 or run[i] > run[longest]:
                longest = i
        else:
            run[i] = 0
            peak[i] = 0.0
    return longest


def _samples(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A writable and a read-only array of `n` zeros: the two kinds of input a kernel gets
    (a robot's readings are read-only), each compiled once."""
    frozen = np.zeros(n)
    frozen.flags.writeable = False
    return np.zeros(n), frozen


class TorqueChatter:
    """Counts, per joint, the ticks whose torque command is at one limit after the joint's
    last command at a limit was at the other (ticks between, off the limits, do not matter);
    more than `max_reversals` within the last `window` ticks is a fault.

    Args:
        torque_limit: each joint's bound [N m], config order (the PID clips to it).
        max_reversals: reversals allowed within the window.
        window: the window [ticks]; dt: control period [s] (for messages).
        joint_names: config order.
    """

    def __init__(
        self,
        torque_limit: np.ndarray,
        max_reversals: int,
        window: int,
        dt: float,
        joint_names: tuple[str, ...],
    ) -> None:
        self.limit = np.asarray(torque_limit, dtype=float)
        self.max_reversals = max_reversals
        self.window = window
        self.dt = dt
        self.joint_names = joint_names
        n = len(self.limit)
        self._last = np.zeros(n)  # sign of each joint's last command at a limit
        self._reversed = np.zeros(n, dtype=np.int64)
        self._count = np.zeros(n, dtype=np.int64)  # reversals within the window
        self._events: deque[tuple[int, int]] = deque()  # (tick, joint) of each reversal
        for torque in _samples(n):  # compile now, not in the first tick
            _reversals(torque, self.limit, self._last.copy(), self._reversed)

    def update(self, tick: int, torque: np.ndarray) -> str | None:
        """Tick number `tick`'s torque command [N m]: the fault reason, or None."""
        events = self._events
        while events and events[0][0] <= tick - self.window:
            self._count[events.popleft()[1]] -= 1
        m = _reversals(torque, self.limit, self._last, self._reversed)
        if m == 0:
            return None
        count, worst = self._count, -1
        for j in self._reversed[:m]:
            events.append((tick, int(j)))
            count[j] += 1
            if count[j] > self.max_reversals and (worst < 0 or count[j] > count[worst]):
                worst = int(j)
        if worst < 0:
            return None
        j = worst
        return (
            f"{self.joint_names[j]} chatters at its torque limit: the command reversed between "
            f"+{self.limit[j]:g} and -{self.limit[j]:g} N m {self._count[j]} times within "
            f"{self.window * self.dt:g} s (more than safety.max_torque_reversals = "
            f"{self.max_reversals}); lower the joint's gains"
        )


class Overspeed:
    """Counts, per joint, the consecutive ticks whose measured speed is beyond `factor` times
    the joint's velocity limit; more than `max_ticks` is a fault. The factor leaves room for a
    person who briefly moves the arm a little faster than the robot itself may (a guided
    session reached 1.05 x); an unstable loop swings far past it (2.3 x).

    Args:
        velocity_limit: each joint's velocity limit [rad/s], config order.
        factor: the bound is this many times the limit [1].
        max_ticks: consecutive ticks allowed beyond the bound.
        joint_names: config order.
    """

    def __init__(
        self,
        velocity_limit: np.ndarray,
        factor: float,
        max_ticks: int,
        joint_names: tuple[str, ...],
    ) -> None:
        self.velocity_limit = np.asarray(velocity_limit, dtype=float)
        self.factor = factor
        self.limit = factor * self.velocity_limit
        self.max_ticks = max_ticks
        self.joint_names = joint_names
        n = len(self.limit)
        self._run = np.zeros(n, dtype=np.int64)  # ticks in a row beyond the bound
        self._peak = np.zeros(n)  # fastest speed of the present run [rad/s]
        for velocity in _samples(n):  # compile now, not in the first tick
            _overspeed(velocity, self.limit, self._run.copy(), self._peak.copy())

    def update(self, velocity: np.ndarray) -> str | None:
        """A tick's measured velocity [rad/s]: the fault reason, or None."""
        j = _overspeed(velocity, self.limit, self._run, self._peak)
        if j < 0 or self._run[j] <= self.max_ticks:
            return None
        return (
            f"{self.joint_names[j]} moved faster than {self.factor:g} x its velocity_limit "
            f"{self.velocity_limit[j]:g} rad/s for {self._run[j]} ticks in a row (more than "
            f"safety.max_overspeed_ticks = {self.max_ticks}), at up to {self._peak[j]:.3g} "
            f"rad/s ({self._peak[j] / self.velocity_limit[j]:.2g} x the limit)"
        )


JUDGE_FROM = 10
"""The overrun share is judged from 1/JUDGE_FROM of its window on (100 ms of the default 1 s)."""
MIN_TICKS = 20
"""Until the first window is full, a share is judged over at least this many ticks (fewer say
too little: one overrun of the first four is 25 %)."""


class OverrunShare:
    """The share of overrun ticks among the ticks of the last `window` control periods; more
    than `max_share` is a fault. It is judged from a tenth of the first window on (the share
    of the first few ticks says nothing, but a run shorter than the window that overruns most
    of its ticks is as broken as a long one), over the ticks so far (at least MIN_TICKS) until
    the first window is full.

    Args:
        max_share: share allowed [1].
        window: the window [control periods]; dt: control period [s] (for messages).
    """

    def __init__(self, max_share: float, window: int, dt: float) -> None:
        self.max_share = max_share
        self.window = window
        self.dt = dt
        self._judged_from = max(1, window // JUDGE_FROM)  # periods before the first judgement
        self._ticks: deque[tuple[int, bool]] = deque()  # (period, overran) of each tick
        self._overruns = 0

    def update(self, period: int, overran: bool) -> str | None:
        """The tick of control period `period`, and whether it overran: the reason, or None."""
        ticks = self._ticks
        ticks.append((period, overran))
        self._overruns += overran
        while ticks[0][0] <= period - self.window:
            self._overruns -= ticks.popleft()[1]
        early = period + 1 < self.window  # the first window is not full yet
        if period + 1 < self._judged_from or (early and len(ticks) < MIN_TICKS):
            return None
        if self._overruns <= self.max_share * len(ticks):
            return None
        return (
            f"the loop cannot keep its rate: {self._overruns} of the {len(ticks)} ticks of the "
            f"last {min(period + 1, self.window) * self.dt:g} s overran their period (more than "
            f"safety.max_overrun_share = {self.max_share:g})"
        )


class Watchdog:
    """The three guards of one run.

    Args:
        limits: the bounds.
        torque_limit: each joint's torque bound [N m], config order.
        dt: control period [s].
        joint_names: config order.
        realtime: whether the clock can overrun (lockstep never does: no overrun guard).
    """

    def __init__(
        self,
        limits: WatchdogLimits,
        torque_limit: np.ndarray,
        dt: float,
        joint_names: tuple[str, ...],
        realtime: bool,
    ) -> None:
        with announced("the watchdog's kernels"):
            self.chatter = TorqueChatter(
                torque_limit,
                limits.max_torque_reversals,
                max(1, round(limits.chatter_window_s / dt)),
                dt,
                joint_names,
            )
            self.overspeed = Overspeed(
                limits.velocity_limit,
                limits.overspeed_factor,
                limits.max_overspeed_ticks,
                joint_names,
            )
        self.overruns = (
            OverrunShare(limits.max_overrun_share, max(1, round(limits.overrun_window_s / dt)), dt)
            if realtime
            else None
        )

    def update(
        self, tick: int, period: int, velocity: np.ndarray, torque: np.ndarray | None, overran: bool
    ) -> str | None:
        """One tick: its number and control period, the measured velocity [rad/s], the torque
        command [N m] (None when the command is not a torque) and whether the tick overran.
        Returns the first fault reason, or None."""
        reason = self.overspeed.update(velocity)
        if reason is None and torque is not None:
            reason = self.chatter.update(tick, torque)
        if reason is None and self.overruns is not None:
            reason = self.overruns.update(period, overran)
        return reason
