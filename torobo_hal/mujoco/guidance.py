"""The experimenter's guidance schedule: follow, guide along a path, release, in sim time.

Kept apart from the forces: the schedule only says, for a physics step's time, which
behaviour holds and how firm the grip is (Eq. GripBlend); both grips (compiled and reference)
ask it the same way.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class TimedPath(Protocol):
    """What the schedule and the grips need of a path (`experimenter.CartesianPath`; named
    here, not imported, so that the schedule does not depend on the experimenter)."""

    start_time: float
    orientations: np.ndarray | None

    @property
    def end_time(self) -> float: ...

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]: ...

    def turn_at(self, t: float) -> tuple[np.ndarray, np.ndarray]: ...


class Mode(enum.IntEnum):
    """What the experimenter does (the int is the recorded code)."""

    FOLLOW = 0  # hands go along with the robot's: no force
    GUIDE = 1  # guiding: grip ramping up or firm, along or holding the path (or awaiting its start)
    RELEASE = 2  # letting go: grip ramping down to follow


@dataclass(frozen=True)
class Ramp:
    """The grip weight w(t): from `w_from` at `start` to `w_to` over `duration` [s]."""

    start: float
    duration: float
    w_from: float
    w_to: float

    @property
    def end(self) -> float:
        return self.start + self.duration

    def at(self, t: float) -> float:
        if t >= self.end:
            return self.w_to
        if t <= self.start:
            return self.w_from
        u = (t - self.start) / self.duration
        return self.w_from + (self.w_to - self.w_from) * u * u * (3.0 - 2.0 * u)  # Eq. GripBlend


class Guidance:
    """The schedule of one experimenter; `path` is the path guided along or released from
    (None: following).

    Args:
        blend_time: duration [s] of the grip ramps at the start and the release.
    """

    def __init__(self, blend_time: float) -> None:
        self.blend_time = blend_time
        self.path: TimedPath | None = None
        self._ramp: Ramp | None = None
        self._release_at_end = False

    def guide(self, path: TimedPath, now: float, release_at_end: bool) -> None:
        """Guide along `path` from sim time `now`, the grip ramping up from max(now, its start)."""
        self.path = path
        self._ramp = Ramp(max(now, path.start_time), self.blend_time, 0.0, 1.0)
        self._release_at_end = bool(release_at_end)

    def release(self, t: float) -> None:
        """Start letting go at sim time `t`: the grip ramps down from its value then."""
        w = self._ramp.at(t)
        self._ramp = Ramp(t, self.blend_time, w, 0.0)
        self._release_at_end = False

    def stop(self) -> None:
        """Follow from now on, at once."""
        self.path, self._ramp = None, None

    def update(self, t: float) -> Mode:
        """Apply the time-driven transitions due by sim time `t`; return the mode at `t`."""
        if self.path is None:
            return Mode.FOLLOW
        if self._ramp.w_to == 1.0:
            if self._release_at_end and t >= self.path.end_time:
                self.release(max(self.path.end_time, self._ramp.start))
                return self.update(t)
            return Mode.GUIDE
        if t >= self._ramp.end or self._ramp.w_from == 0.0:
            self.stop()
            return Mode.FOLLOW
        return Mode.RELEASE

    def grip_at(self, t: float) -> float:
        """The grip weight w at sim time `t` (after `update(t)`)."""
        return self._ramp.at(t) if self.path is not None else 0.0
