"""The loop's watchdogs: a run that is unstable or cannot keep its pace is a fault, not a run
that "completed". Three guards, each one small class with a per-tick `update` that returns a
fault reason or None:

- `TorqueChatter`: a joint's torque command reversing between its limits (+limit to -limit
  and back) more often than a bound within a window: a controller chattering at its limit;
- `Overspeed`: a joint's measured speed beyond its velocity limit for more than a number of
  consecutive ticks: an oscillation or a runaway;
- `OverrunShare`: more than a share of the ticks of the last window overran their period: a
  real-time host that cannot keep its rate (lockstep has no overruns).

`Watchdog` runs the three in the tick. The common tick (no joint at a limit, none too fast)
costs a few numpy calls on the joint arrays; per-joint Python work happens only for the
joints at a limit.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WatchdogLimits:
    """The bounds of the loop's watchdogs (the robot YAML's `safety` section).

    Args:
        velocity_limit: each joint's speed bound, config order [rad/s].
        max_overspeed_ticks: consecutive ticks a joint may be faster than its bound.
        max_torque_reversals: reversals of a joint's torque command between its limits allowed
            within `chatter_window_s`.
        chatter_window_s: the window of the reversal count [s].
        max_overrun_share: share of the ticks in `overrun_window_s` that may overrun [1].
        overrun_window_s: the window of the overrun share [s].
    """

    velocity_limit: np.ndarray
    max_overspeed_ticks: int
    max_torque_reversals: int
    chatter_window_s: float
    max_overrun_share: float
    overrun_window_s: float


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
        self._last = np.zeros(len(self.limit))  # sign of each joint's last command at a limit
        self._count = np.zeros(len(self.limit), dtype=np.int64)
        self._events: deque[tuple[int, int]] = deque()  # (tick, joint) of each reversal

    def update(self, tick: int, torque: np.ndarray) -> str | None:
        """Tick number `tick`'s torque command [N m]: the fault reason, or None."""
        events = self._events
        while events and events[0][0] <= tick - self.window:
            self._count[events.popleft()[1]] -= 1
        at_limit = np.abs(torque) >= self.limit
        if not at_limit.any():
            return None
        sign = np.where(at_limit, np.sign(torque), 0.0)
        reversed_ = np.flatnonzero(sign * self._last < 0)
        np.copyto(self._last, sign, where=at_limit)
        for j in reversed_:
            events.append((tick, int(j)))
        self._count[reversed_] += 1
        if reversed_.size == 0 or self._count[reversed_].max() <= self.max_reversals:
            return None
        j = int(reversed_[np.argmax(self._count[reversed_])])
        return (
            f"{self.joint_names[j]} chatters at its torque limit: the command reversed between "
            f"+{self.limit[j]:g} and -{self.limit[j]:g} N m {self._count[j]} times within "
            f"{self.window * self.dt:g} s (more than safety.max_torque_reversals = "
            f"{self.max_reversals}); lower the joint's gains"
        )


class Overspeed:
    """Counts, per joint, the consecutive ticks whose measured speed is beyond the joint's
    velocity limit; more than `max_ticks` is a fault.

    Args:
        velocity_limit: each joint's bound [rad/s], config order.
        max_ticks: consecutive ticks allowed beyond the bound.
        joint_names: config order.
    """

    def __init__(
        self, velocity_limit: np.ndarray, max_ticks: int, joint_names: tuple[str, ...]
    ) -> None:
        self.limit = np.asarray(velocity_limit, dtype=float)
        self.max_ticks = max_ticks
        self.joint_names = joint_names
        self._run = np.zeros(len(self.limit), dtype=np.int64)
        self._peak = np.zeros(len(self.limit))  # fastest speed of the present run [rad/s]

    def update(self, velocity: np.ndarray) -> str | None:
        """A tick's measured velocity [rad/s]: the fault reason, or None."""
        speed = np.abs(velocity)
        over = speed > self.limit
        if not over.any():
            if self._run.any():
                self._run[:] = 0
                self._peak[:] = 0.0
            return None
        self._run += 1
        self._run[~over] = 0
        np.maximum(self._peak, speed, out=self._peak)
        self._peak[~over] = 0.0
        if self._run.max() <= self.max_ticks:
            return None
        j = int(np.argmax(self._run))
        return (
            f"{self.joint_names[j]} moved faster than its velocity_limit "
            f"{self.limit[j]:g} rad/s for {self._run[j]} ticks in a row (more than "
            f"safety.max_overspeed_ticks = {self.max_ticks}), at up to {self._peak[j]:.3g} "
            f"rad/s ({self._peak[j] / self.limit[j]:.2g} x the limit)"
        )


class OverrunShare:
    """The share of overrun ticks among the ticks of the last `window` control periods; more
    than `max_share` is a fault. It is judged from the end of the run's first window on (a
    share of the first few ticks says nothing).

    Args:
        max_share: share allowed [1].
        window: the window [control periods]; dt: control period [s] (for messages).
    """

    def __init__(self, max_share: float, window: int, dt: float) -> None:
        self.max_share = max_share
        self.window = window
        self.dt = dt
        self._ticks: deque[tuple[int, bool]] = deque()  # (period, overran) of each tick
        self._overruns = 0

    def update(self, period: int, overran: bool) -> str | None:
        """The tick of control period `period`, and whether it overran: the reason, or None."""
        ticks = self._ticks
        ticks.append((period, overran))
        self._overruns += overran
        while ticks[0][0] <= period - self.window:
            self._overruns -= ticks.popleft()[1]
        if period + 1 < self.window or self._overruns <= self.max_share * len(ticks):
            return None
        return (
            f"the loop cannot keep its rate: {self._overruns} of the {len(ticks)} ticks of the "
            f"last {self.window * self.dt:g} s overran their period (more than "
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
        self.chatter = TorqueChatter(
            torque_limit,
            limits.max_torque_reversals,
            max(1, round(limits.chatter_window_s / dt)),
            dt,
            joint_names,
        )
        self.overspeed = Overspeed(limits.velocity_limit, limits.max_overspeed_ticks, joint_names)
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
