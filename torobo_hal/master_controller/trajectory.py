"""Via-point trajectories of one joint, as a master controller runs them in trajectory mode:
via-points are appended (absolute or relative time), then started, cancelled or cleared.

The interpolation of each kind, from the state where the segment begins (p0, v0, a0) to the
via-point (p1, v1, a1) in time T (angles in rad, times in s):

- linear spline: straight in time, constant velocity;
- trapezoidal: constant acceleration up, cruise, constant deceleration down, the acceleration
  the joint's maximum (raised to 4 |p1 - p0| / T^2 if that is too little to arrive in T);
- double-S: the quintic with zero velocity and acceleration at both ends (the vendor's
  jerk-limited profile has the same end conditions; its shape in between is not published);
- PVT: the cubic through (p0, v0) and (p1, v1); PVAT: the quintic through (p0, v0, a0) and
  (p1, v1, a1);
- double-S, position only: the double-S in the shortest T that keeps the peak speed
  (1.875 |d| / T) and acceleration (5.77 |d| / T^2) within the joint's maxima.
"""

from __future__ import annotations

import math
from typing import NamedTuple

IDLE, RUNNING, FINISHED = 0, 1, 2  # trajectory status codes (ours; unverified)


class Via(NamedTuple):
    """A via-point: kind, position [rad], velocity [rad/s], acceleration [rad/s^2], time [s]
    and whether the time is from the trajectory's start (absolute) or the previous point."""

    kind: str
    position: float
    velocity: float = 0.0
    acceleration: float = 0.0
    time: float | None = None
    absolute: bool = False


def _quintic(p0, v0, a0, p1, v1, a1, T):
    """Coefficients c0..c5 of the quintic with the given end states."""
    d = p1 - p0 - v0 * T - 0.5 * a0 * T * T
    e = v1 - v0 - a0 * T
    f = a1 - a0
    c3 = (10 * d - 4 * e * T + 0.5 * f * T * T) / T**3
    c4 = (-15 * d + 7 * e * T - f * T * T) / T**4
    c5 = (6 * d - 3 * e * T + 0.5 * f * T * T) / T**5
    return p0, v0, 0.5 * a0, c3, c4, c5


class _Segment:
    def __init__(self, via: Via, p0: float, v0: float, a0: float, T: float, a_max: float):
        self.T = max(T, 1e-9)
        self.kind, self.p0, self.p1 = via.kind, p0, via.position
        T = self.T
        if via.kind == "linear":
            self.c = (p0, (via.position - p0) / T, 0.0, 0.0, 0.0, 0.0)
        elif via.kind == "trapezoidal":
            d = via.position - p0
            a = max(a_max, 4 * abs(d) / T**2)
            self.tb = T / 2 - math.sqrt(max(a * a * T * T - 4 * a * abs(d), 0.0)) / (2 * a)
            self.a = math.copysign(a, d)
        elif via.kind == "pvt":
            d, e = via.position - p0 - v0 * T, via.velocity - v0
            self.c = (p0, v0, (3 * d - e * T) / T**2, (e * T - 2 * d) / T**3, 0.0, 0.0)
        elif via.kind == "pvat":
            self.c = _quintic(p0, v0, a0, via.position, via.velocity, via.acceleration, T)
        else:  # double_s
            self.c = _quintic(p0, 0.0, 0.0, via.position, 0.0, 0.0, T)

    def at(self, t: float) -> tuple[float, float, float]:
        t = min(max(t, 0.0), self.T)
        if self.kind == "trapezoidal":
            a, tb, T = self.a, self.tb, self.T
            if t < tb:
                return self.p0 + 0.5 * a * t * t, a * t, a
            if t <= T - tb:
                return self.p0 + a * tb * (t - 0.5 * tb), a * tb, 0.0
            r = T - t
            return self.p1 - 0.5 * a * r * r, a * r, -a
        c = self.c
        p = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))))
        v = c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5])))
        a = 2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5]))
        return p, v, a


class Trajectory:
    """The via-point queue of one joint and the trajectory it runs."""

    def __init__(self) -> None:
        self.queue: list[Via] = []
        self._segments: list[_Segment] = []
        self._start = 0.0
        self._end: float | None = None  # where a finished trajectory rests [rad]
        self.status = IDLE

    @property
    def remaining(self) -> int:
        """Via-points not yet reached (queued and running)."""
        return len(self.queue) + len(self._segments)

    def append(self, via: Via) -> None:
        self.queue.append(via)

    def clear(self) -> None:
        self.queue.clear()

    def cancel(self) -> None:
        self._segments.clear()
        self._end = None
        self.status = IDLE

    def start(self, now: float, p0: float, max_velocity: float, max_acceleration: float) -> None:
        """Plan the queued via-points from position `p0` [rad] at time `now` [s] and run."""
        p, v, a, elapsed = p0, 0.0, 0.0, 0.0
        self._segments, self._start, self._end = [], now, None
        for via in self.queue:
            if via.time is None:  # position only: the shortest double-S within the maxima
                d = abs(via.position - p)
                T = max(1.875 * d / max_velocity, math.sqrt(5.7735 * d / max_acceleration), 1e-3)
            else:
                T = via.time - elapsed if via.absolute else via.time
            segment = _Segment(via, p, v, a, T, max_acceleration)
            self._segments.append(segment)
            elapsed += segment.T
            p, v, a = segment.at(segment.T)
        self.queue = []
        self._end = p0 if not self._segments else None
        self.status = RUNNING if self._segments else FINISHED

    def at(self, now: float) -> tuple[float, float, float] | None:
        """(position, velocity, acceleration) at `now` [s], or None when none was started."""
        t = now - self._start
        while self._segments and t >= self._segments[0].T:
            segment = self._segments.pop(0)
            t -= segment.T
            self._start += segment.T
            if not self._segments:
                self._end, self.status = segment.p1, FINISHED
        if self._segments:
            return self._segments[0].at(t)
        return None if self._end is None else (self._end, 0.0, 0.0)
