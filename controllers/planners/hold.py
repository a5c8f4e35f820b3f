"""Hold planner: keep the planner joints where the run started."""

from __future__ import annotations

import numpy as np


class HoldPlanner:
    """Returns, at every step, the planner-joint angles it was reset with [rad]: with
    k_r = 1 the joints hold still; with k_r = 0 and k_p > 0 they go where they are pushed."""

    def __init__(self) -> None:
        self._target: np.ndarray | None = None

    def reset(self, theta: np.ndarray) -> None:
        self._target = np.array(theta, dtype=float)

    def step(self, theta: np.ndarray) -> np.ndarray:
        if self._target is None:
            self.reset(theta)
        assert self._target is not None  # set by reset
        return self._target.copy()

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        return {}
