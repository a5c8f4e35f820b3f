"""Threshold and time filter of the excess torque (paper Eq. ExcessTorque)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from torobo.controllers.errors import ControlSettingError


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


def check_filter_settings(threshold: np.ndarray, alpha: float, e_max: float) -> None:
    """Refuse a deadband, decay or saturation the filter cannot work with.

    Raises:
        ControlSettingError: a negative or non-finite threshold, alpha outside [0, 1), or
            e_max <= 0.
    """
    if np.any(threshold < 0) or not np.all(np.isfinite(threshold)):
        raise ControlSettingError(
            f"deadband threshold must be finite and >= 0 N m, got {threshold}"
        )
    if not 0 <= alpha < 1:
        raise ControlSettingError(f"time-filter alpha must lie in [0, 1), got {alpha}")
    if not e_max > 0:
        raise ControlSettingError(f"e_max must be > 0 N m, got {e_max}")


class ExcessFilter:
    """Deadband tau_th, then a leaky accumulation saturated at e_max:

        e_t  = max(0, tau_t - tau_th) if tau_t > 0, else min(0, tau_t + tau_th)
        e~_1 = e_1,   e~_t = clip(alpha e~_{t-1} + e_t, -e_max, e_max)

    The paper writes the saturation as max(., e_max); it bounds e~ to [-e_max, e_max]
    (ARCHITECTURE.md). The first value is saturated too, so e~ never leaves the bound.
    With a constant e, e~ settles at e / (1 - alpha): alpha is a per-sample decay, so its
    meaning depends on the rate the filter runs at (the control rate).

    Args:
        threshold: deadband tau_th of each joint [N m], joint order (or one value for all).
        alpha: decay per sample, 0 <= alpha < 1 (0: no memory).
        e_max: saturation [N m], > 0.
    """

    def __init__(self, threshold: np.ndarray | float, alpha: float, e_max: float) -> None:
        threshold = np.asarray(threshold, dtype=float)
        check_filter_settings(threshold, alpha, e_max)
        self.threshold = threshold
        self._negative_threshold = -threshold
        self.alpha = float(alpha)
        self.e_max = float(e_max)
        self.filtered: np.ndarray | None = None

    def reset(self) -> None:
        self.filtered = None

    def deadband(self, tau_exc: np.ndarray) -> np.ndarray:
        """e_t: the excess torque [N m] shrunk towards zero by the threshold, sign kept:
        max(0, tau - th) for tau > 0, min(0, tau + th) otherwise, i.e. tau - clip(tau, +-th)."""
        inside = np.maximum(tau_exc, self._negative_threshold)
        np.minimum(inside, self.threshold, out=inside)
        return tau_exc - inside  # Eq. ExcessTorque: threshold

    def update(self, tau_exc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample of excess torque [N m] in; (e_t, e~_t) [N m] out, as new arrays."""
        e = self.deadband(tau_exc)
        if self.filtered is None:
            filtered = e.copy()
            self._bound = np.full_like(e, self.e_max)
        elif self.alpha:
            filtered = self.alpha * self.filtered  # Eq. ExcessTorque: time filter
            filtered += e
        else:
            filtered = e.copy()
        np.minimum(filtered, self._bound, out=filtered)  # Eq. ExcessTorque: saturation
        np.maximum(filtered, -self._bound, out=filtered)
        self.filtered = filtered
        return e, filtered.copy()
