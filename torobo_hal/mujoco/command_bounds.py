"""The bounds a command is clipped to before it reaches the motors: torque limits in TORQUE
mode, position limits in POSITION mode, each clipped joint counted.

The fast path clips and counts in one compiled kernel (compiled by `warm_up()` at connect,
not at the first write); the reference path is the numpy code beside it, same numbers.
"""

from __future__ import annotations

import numba
import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.robot import CommandMode


class CommandBounds:
    """Command clipping of one robot, config order.

    Args:
        config: the robot config (`torque_limit` [N m], `position_limits` [rad] per joint).
        fast: clip in the compiled kernel (same numbers as numpy's clip).
    """

    def __init__(self, config: HalConfig, *, fast: bool = True) -> None:
        self.fast = fast
        self.torque_limit = config.joint_array("torque_limit")
        self.torque_lo = -self.torque_limit
        self.servo_limit = self.torque_limit * (1 - 1e-9)  # at the limit, to rounding
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self.position_lo, self.position_hi = limits[:, 0], limits[:, 1]
        self._out = np.empty(len(limits))  # fast: the clipped command

    def warm_up(self) -> None:
        """Compile (or load from the cache) the fast path's kernel now."""
        if self.fast:
            self._out.fill(0.0)
            _clip(
                self._out,
                self.torque_lo,
                self.torque_limit,
                self._out,
                np.zeros(self._out.shape, np.int64),
            )

    def clip(self, mode: CommandMode, value: np.ndarray, clamped: np.ndarray) -> np.ndarray:
        """`value` clipped to `mode`'s bounds, each clipped joint counted in `clamped` (in
        place). The fast path returns the same buffer every call."""
        if mode is CommandMode.TORQUE:
            lo, hi = self.torque_lo, self.torque_limit
        else:
            lo, hi = self.position_lo, self.position_hi
        if self.fast:
            return _clip(value, lo, hi, self._out, clamped)
        clipped = (value < lo) | (value > hi)
        if clipped.any():
            clamped += clipped
            value = np.clip(value, lo, hi)
        return value

    def hold(self, q: np.ndarray) -> np.ndarray:
        """The position `q` [rad] within the position limits: the safe hold's target."""
        return np.clip(q, self.position_lo, self.position_hi)


@numba.njit(cache=True, nogil=True)
def _clip(value, lo, hi, out, clamped):
    """`value` clipped to [lo, hi] into `out`, each clipped joint counted in `clamped`; returns
    `out`. A value past neither bound is copied as it is, as np.clip leaves it."""
    for i in range(value.shape[0]):
        x = value[i]
        if x < lo[i]:
            clamped[i] += 1
            x = lo[i]
        elif x > hi[i]:
            clamped[i] += 1
            x = hi[i]
        out[i] = x
    return out
