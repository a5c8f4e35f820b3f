"""The planner reference between planner steps: what the control law is given as theta_bar
in each control tick.

The planner predicts the planner joints' angles at its next step (paper: "the PV-RNN predicts
the next time-step joint angles"), one prediction per planner period. `hold` keeps the latest
prediction until the next one, the paper's law taken literally: the target jumps once per
planner period and the joints' PID (or the limiter's speed bound) smooths the step. `smooth`
moves the reference from where it is to the prediction over one planner period, arriving when
the prediction is due (the next observation), along a quintic that starts with the
reference's own position, velocity and acceleration and ends at rest in acceleration with the
velocity of the last two predictions: position, velocity and acceleration are continuous, so
the arm can follow with low gains and a feed-forward of the reference's inertia, and no torque
step at the planner rate shakes a stiff partner. A prediction farther than the joints' speed
bound allows in one planner period (the PV-RNN changing its mind mid-cycle) is reached later,
along a quintic stretched until it respects the bound (and, where the reference is already
speeding up too fast to stay within it, restarting its acceleration from zero): the
reference plans only motions the limiter would let through.

The fast path (`fast=True`) evaluates a segment once, when it is applied, for every tick along
it, in one compiled kernel (`_samples`), and checks its speed in another (`_search`): each
tick then takes its row of that table instead of some thirty numpy calls. The kernels do the
reference's arithmetic operation for operation (no fast-math reassociation or contraction), so
both paths give the same float64 numbers (tests/controllers/test_reference.py).
"""

from __future__ import annotations

from typing import Literal

import numba
import numpy as np

from torobo.compiling import announced
from torobo.controllers.errors import ControllerError

Interpolation = Literal["hold", "smooth"]
INTERPOLATIONS: tuple[str, ...] = ("hold", "smooth")
STRETCHES = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)
"""The durations, in planner periods, a segment may take to respect the speed bound (the
longest is taken when none does)."""
CHECKS = 16
"""Points per segment at which its speed is checked against the bound."""


class PlannerReference:
    """The reference of the planner joints, advanced once per control tick.

    Args:
        interpolation: `hold` or `smooth`.
        every: control ticks per planner step.
        dt: the control period [s].
        max_speed: the speed bound of each planner joint [rad/s] (smooth), None for none.
        fast: evaluate segments through the compiled kernels (same numbers).
    """

    def __init__(
        self,
        interpolation: Interpolation,
        every: int,
        dt: float,
        max_speed: np.ndarray | None = None,
        *,
        fast: bool = True,
    ) -> None:
        if interpolation not in INTERPOLATIONS:
            raise ControllerError(
                f"unknown planner interpolation `{interpolation}`; use one of "
                f"{', '.join(INTERPOLATIONS)}"
            )
        self.interpolation = interpolation
        self.every = every
        self.dt = dt
        self.period = every * dt
        self.max_speed = None if max_speed is None else np.asarray(max_speed, dtype=float)
        self.fast = fast
        # the stretches' lengths [ticks], their powers of T (s^1..s^5) and check points [s]
        self._stretch_ticks = np.array([round(every * x) for x in STRETCHES], dtype=np.int64)
        durations = [int(k) * dt for k in self._stretch_ticks]
        self._powers = np.array([[T, T**2, T**3, T**4, T**5] for T in durations])
        self._checks = np.array([np.linspace(0.0, T, CHECKS + 1) for T in durations])
        if fast:  # compile (or load from the cache) now, not in the loop's first planner step
            z = np.zeros(1)
            with announced("the planner reference's kernels"):
                _search(z, z, z, z, z, z, False, self._powers, self._checks)
                _samples(np.zeros((6, 1)), dt, 1)

    def reset(self, theta: np.ndarray) -> None:
        """Start at rest at the measured planner-joint angles `theta` [rad]."""
        self.position = np.array(theta, dtype=float)
        self.velocity = np.zeros_like(self.position)
        self.acceleration = np.zeros_like(self.position)
        self._goal = self.position.copy()
        self._segment: np.ndarray | None = None  # (6, J) polynomial coefficients, s^0 first
        self._ticks = 0  # control ticks along the current segment
        self._span = self.every  # and its length in ticks
        self._zero = np.zeros_like(self.position)

    def apply(self, prediction: np.ndarray) -> None:
        """A new planner output [rad]: the reference heads for it from now on."""
        prediction = np.array(prediction, dtype=float)
        if self.interpolation == "hold":
            self.position = prediction
            self._goal = prediction
            return
        end_velocity = (prediction - self._goal) / self.period
        if self.max_speed is not None:
            end_velocity = np.clip(end_velocity, -self.max_speed, self.max_speed)
        if self.fast:
            segment, k = _search(
                self.position,
                self.velocity,
                self.acceleration,
                prediction,
                end_velocity,
                self._zero if self.max_speed is None else self.max_speed,
                self.max_speed is not None,
                self._powers,
                self._checks,
            )
            ticks = int(self._stretch_ticks[k])
            self._table = _samples(segment, self.dt, ticks)  # new each segment: rows handed
            # out stay as they were
        else:
            segment, ticks = self._search(prediction, end_velocity)
        self._segment = segment
        self._span = ticks
        self._goal = prediction
        self._ticks = 0

    def _search(self, prediction: np.ndarray, end_velocity: np.ndarray) -> tuple[np.ndarray, int]:
        """The segment to `prediction` and its length [ticks]: the shortest stretch within the
        speed bound."""
        # continuous acceleration if the bound allows it; else the acceleration restarts from
        # zero here (the reference cannot otherwise stop speeding up in time)
        for acceleration in (self.acceleration, np.zeros_like(self.acceleration)):
            start = (self.position, self.velocity, acceleration)
            for stretch in STRETCHES:
                ticks = round(self.every * stretch)
                segment = quintic(*start, prediction, end_velocity, ticks * self.dt)
                if self.max_speed is None or np.all(
                    peak_speed(segment, ticks * self.dt) <= self.max_speed
                ):
                    break
            else:
                continue
            break
        return segment, ticks

    def advance(self) -> None:
        """One control period on: position [rad], velocity [rad/s] and acceleration
        [rad/s^2] of this tick. A reference that reached its prediction and got no new one
        (a planner step late in real time) rests there."""
        if self._segment is None:
            return
        if self._ticks == self._span:
            self.velocity = np.zeros_like(self.position)
            self.acceleration = np.zeros_like(self.position)
            self._segment = None
            return
        self._ticks += 1
        if self.fast:  # the rows by index: a third of the cost of unpacking the array
            row = self._table[self._ticks]
            self.position, self.velocity, self.acceleration = row[0], row[1], row[2]
            return
        self.position, self.velocity, self.acceleration = evaluate(
            self._segment, self._ticks * self.dt
        )


def quintic(p0, v0, a0, p1, v1, T: float) -> np.ndarray:
    """The coefficients (6, J), s^0 first, of the quintic with position p0, velocity v0 and
    acceleration a0 at s = 0 and p1, v1 and zero acceleration at s = T."""
    d = p1 - p0 - v0 * T - 0.5 * a0 * T**2
    e = v1 - v0 - a0 * T
    f = -a0
    c3 = (10 * d - 4 * e * T + 0.5 * f * T**2) / T**3
    c4 = (-15 * d + 7 * e * T - f * T**2) / T**4
    c5 = (6 * d - 3 * e * T + 0.5 * f * T**2) / T**5
    return np.stack([p0, v0, 0.5 * a0, c3, c4, c5])


def evaluate(segment: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration of a segment at s [s]."""
    c = segment
    position = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
    velocity = c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))
    acceleration = 2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))
    return position, velocity, acceleration


def peak_speed(segment: np.ndarray, T: float) -> np.ndarray:
    """The largest |velocity| of each joint over `CHECKS` + 1 points of [0, T]."""
    speeds = [np.abs(evaluate(segment, s)[1]) for s in np.linspace(0.0, T, CHECKS + 1)]
    return np.max(speeds, axis=0)


@numba.njit(cache=True, nogil=True)
def _samples(segment: np.ndarray, dt: float, ticks: int) -> np.ndarray:
    """Position, velocity and acceleration of a segment at s = k dt, k = 0..ticks, shape
    (ticks + 1, 3, J): `evaluate` at every tick, operation for operation."""
    c = segment
    out = np.empty((ticks + 1, 3, c.shape[1]))
    for k in range(ticks + 1):
        s = k * dt
        for j in range(c.shape[1]):
            out[k, 0, j] = c[0, j] + s * (
                c[1, j] + s * (c[2, j] + s * (c[3, j] + s * (c[4, j] + s * c[5, j])))
            )
            out[k, 1, j] = c[1, j] + s * (
                2 * c[2, j] + s * (3 * c[3, j] + s * (4 * c[4, j] + s * 5 * c[5, j]))
            )
            out[k, 2, j] = 2 * c[2, j] + s * (6 * c[3, j] + s * (12 * c[4, j] + s * 20 * c[5, j]))
    return out


@numba.njit(cache=True, nogil=True)
def _search(p0, v0, a0, p1, v1, max_speed, bounded, powers, checks):
    """`PlannerReference._search` in one call: the segment (6, J) and the index of its stretch,
    with the stretches' powers of T (S, 5) and check points (S, CHECKS + 1) [s]. A speed
    checked at every point is within the bound where their maximum is (NaN: not)."""
    n = p0.shape[0]
    segment = np.empty((6, n))
    k = 0
    for restart in range(2):
        for k in range(powers.shape[0]):
            T, T2, T3, T4, T5 = powers[k, 0], powers[k, 1], powers[k, 2], powers[k, 3], powers[k, 4]
            within = True
            for j in range(n):
                a = 0.0 if restart else a0[j]
                d = p1[j] - p0[j] - v0[j] * T - 0.5 * a * T2
                e = v1[j] - v0[j] - a * T
                f = -a
                segment[0, j] = p0[j]
                segment[1, j] = v0[j]
                segment[2, j] = 0.5 * a
                segment[3, j] = (10 * d - 4 * e * T + 0.5 * f * T2) / T3
                segment[4, j] = (-15 * d + 7 * e * T - f * T2) / T4
                segment[5, j] = (6 * d - 3 * e * T + 0.5 * f * T2) / T5
                if bounded:
                    c = segment[:, j]
                    for s in checks[k]:
                        v = c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))
                        if not abs(v) <= max_speed[j]:
                            within = False
            if within:
                return segment, k
    return segment, k
