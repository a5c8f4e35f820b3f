"""The safety limiter between the target law and the joint controller."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from torobo.controllers.errors import ControlSettingError, NonFiniteTargetError


@dataclass
class LimiterStats:
    """Ticks in which each joint's target was changed, per rule (config order)."""

    range: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    speed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    tracking: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def check_margin(
    lower: np.ndarray, upper: np.ndarray, margin: float, joint_names: tuple[str, ...]
) -> None:
    """Refuse a margin that leaves no room inside a joint's position limits [rad].

    Raises:
        ControlSettingError: naming the first joint whose range is not wider than 2 margin.
    """
    if np.any(upper - lower <= 2 * margin):
        j = int(np.argmax(upper - lower <= 2 * margin))
        raise ControlSettingError(
            f"safety margin {margin} rad leaves no room in the range of {joint_names[j]} "
            f"[{lower[j]}, {upper[j]}] rad"
        )


class SafetyLimiter:
    """Makes a joint target safe to track, in this order of precedence (last wins):

    1. a non-finite target raises `NonFiniteTargetError` (the loop then holds safely);
    2. speed: the target moves at most `max_speed` dt per tick from the previous safe target;
    3. tracking: the target stays within `max_tracking_error` of the measured position, so the
       controller never pulls hard towards a far-away target (a blocked arm, a jump);
    4. range: the target stays inside the position limits shrunk by `margin`.

    Changes are counted per joint and rule in `stats`. Arrays are per joint, config order.

    Args:
        lower, upper: position limits [rad].
        margin: distance kept inside the limits [rad]; less than half of each range.
        max_speed: largest target speed [rad/s] (one value or per joint).
        max_tracking_error: largest distance of the target from the measured position [rad].
        dt: control period [s].
        joint_names: names for messages, config order.
    """

    def __init__(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        margin: float,
        max_speed: np.ndarray | float,
        max_tracking_error: float,
        dt: float,
        joint_names: tuple[str, ...],
    ) -> None:
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        check_margin(lower, upper, margin, joint_names)
        self.lower = lower + margin
        self.upper = upper - margin
        self.max_step = np.broadcast_to(np.asarray(max_speed, dtype=float) * dt, lower.shape).copy()
        self.max_tracking_error = np.full(lower.shape, float(max_tracking_error))
        self.joint_names = joint_names
        n = len(lower)
        self.stats = LimiterStats(*(np.zeros(n, dtype=np.int64) for _ in range(3)))
        self.previous: np.ndarray | None = None

    def reset(self, q: np.ndarray) -> None:
        """Start from the measured position `q` [rad]: targets then ramp from where the robot
        is, at the speed limit, whatever the first target asked for."""
        self.previous = np.array(q, dtype=float)

    def limit(self, target: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The safe target [rad] for `target` [rad] at measured position `q` [rad]; a new
        array. Raises NonFiniteTargetError for a non-finite target."""
        if not np.isfinite(target).all():  # not the sum: it overflows on targets near 1e308
            j = int(np.argmin(np.isfinite(target)))
            raise NonFiniteTargetError(
                f"the target of {self.joint_names[j]} is {target[j]}", joint=j
            )
        if self.previous is None:
            self.reset(q)
        assert self.previous is not None  # set by reset
        s, previous = self.stats, self.previous
        safe = _clip(target, previous - self.max_step, previous + self.max_step)
        s.speed += safe != target
        tracked = _clip(safe, q - self.max_tracking_error, q + self.max_tracking_error)
        s.tracking += tracked != safe
        ranged = _clip(tracked, self.lower, self.upper)
        s.range += ranged != tracked
        self.previous = ranged
        return ranged.copy()


def _clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min(max(x, lo), hi) as a new array (np.clip costs several times more on short arrays)."""
    out = np.maximum(x, lo)
    return np.minimum(out, hi, out=out)
