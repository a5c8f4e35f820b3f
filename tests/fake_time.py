"""A clock for `WallClock` in tests: time moves only when the loop sleeps or a hook says, so
real-time logic (deadlines, overruns) is tested at any machine's pace."""

from __future__ import annotations


class FakeTime:
    """`now()` and `sleep()` for WallClock: sleeping advances the time; a hook makes a tick
    take long by adding to `t`."""

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += max(seconds, 0.0)
