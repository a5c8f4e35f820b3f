"""The planner interface: anything that, given the observed planner-joint angles, returns the
next target angles runs in the loop (PV-RNN, a replayed trajectory, hold-still); and the
record of one finished planner step.

Planners are matched structurally (a `Protocol`), so `torobo.pvrnn` implements one without
importing robot code.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Planner(Protocol):
    """A planner of the planner joints (config `planner_joints`, in that order, rad)."""

    def reset(self, theta: np.ndarray) -> None:
        """Start a new run from the observed planner-joint angles `theta` [rad]."""

    def step(self, theta: np.ndarray) -> np.ndarray:
        """One planner step: observed angles `theta` [rad] in, next target angles [rad] out."""

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        """Values of the last step worth recording (e.g. prediction error, KL per layer);
        an empty dict when there are none."""


@dataclass(frozen=True)
class PlannerStep:
    """One finished planner step.

    Args:
        theta: observed planner-joint angles it was given [rad], planner order.
        theta_bar: its targets [rad], planner order; None when it failed.
        diagnostics: its `diagnostics()` after the step.
        requested_tick: tick index at which the step was asked for.
        compute_s: wall time the step took [s].
        error: why it failed, in plain words (None when it did not).
    """

    theta: np.ndarray
    theta_bar: np.ndarray | None
    diagnostics: dict
    requested_tick: int
    compute_s: float
    error: str | None = None
