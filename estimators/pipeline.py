"""Estimate, threshold and filter: the excess torque the controller uses, in one call."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from torobo.estimators.errors import EstimatorSettingError
from torobo.estimators.estimator import ExcessTorqueEstimator
from torobo.estimators.excess_filter import ExcessFilter


class ExcessTorque(NamedTuple):
    """One sample of the excess torque at each stage [N m], joint order.

    Args:
        raw: the estimator's output tau^exc.
        thresholded: e_t, after the deadband.
        filtered: e~_t, after the time filter and saturation (what the target law uses).
    """

    raw: np.ndarray
    thresholded: np.ndarray
    filtered: np.ndarray


class ExcessTorquePipeline:
    """The paper's Eq. ExcessTorque end to end: an estimator, then `ExcessFilter`.

    Args:
        estimator: any `ExcessTorqueEstimator`.
        excess_filter: deadband and time filter over the same joints.
    """

    def __init__(self, estimator: ExcessTorqueEstimator, excess_filter: ExcessFilter) -> None:
        if np.ndim(excess_filter.threshold) and np.size(excess_filter.threshold) != estimator.n:
            raise EstimatorSettingError(
                f"deadband has {np.size(excess_filter.threshold)} thresholds for "
                f"{estimator.n} joints"
            )
        self.estimator = estimator
        self.excess_filter = excess_filter

    def reset(self) -> None:
        self.estimator.reset()
        self.excess_filter.reset()

    def update(
        self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, ddq: np.ndarray | None = None
    ) -> ExcessTorque:
        """One reading (rad, rad/s, N m, optional rad/s^2; joint order) in, all stages out."""
        raw = self.estimator.update(q, dq, tau, ddq)
        thresholded, filtered = self.excess_filter.update(raw)
        return ExcessTorque(raw, thresholded, filtered)
