"""The order of events in a guided transition (the paper's time-development figure): when the
excess torque, the prediction error and the KL divergence rise, and when the prediction
shifts to the induced pattern, each in planner steps from the start of the guidance.

A rise ("onset") is the first planner step from the guidance's start at which a signal stays,
for `HOLD_STEPS` steps, above its level in the cycle before the guidance by three standard
deviations of that cycle, and by at least `FLOOR` of its own unit (the excess torque's floor
is the deadband, 0.5 N m: below it the robot does not react). The prediction has shifted when
the predicted planner-joint angles of a whole cycle are closer to the induced pattern than to
the one the robot played, phase-aligned as the experimenter guides (`follow_cycles` counts
the guided cycles until then).
"""

from __future__ import annotations

import numpy as np

HOLD_STEPS = 2
FLOOR = {"excess_torque": 0.5, "prediction_error": 0.01, "kl_layer1": 0.05}
"""The smallest rise that counts as an onset, in each signal's unit (N m, nats, nats)."""


def onset(signal: np.ndarray, start: int, end: int, cycle: int, floor: float) -> int | None:
    """The first step in [start, end) from which `signal` (one value per planner step) stays
    above its baseline (the `cycle` steps before `start`) by 3 standard deviations and by
    `floor` for `HOLD_STEPS` steps, relative to `start`; None if it never does."""
    base = signal[max(0, start - cycle) : start]
    if len(base) == 0:
        return None
    threshold = float(np.mean(base) + max(3.0 * np.std(base), floor))
    above = signal[start:end] > threshold
    for k in range(len(above) - HOLD_STEPS + 1):
        if above[k : k + HOLD_STEPS].all():
            return k
    return None


def follow_cycles(
    prediction: np.ndarray,
    source: np.ndarray,
    target: np.ndarray,
    start: int,
    end: int,
) -> int | None:
    """The number of guided cycles until a whole cycle of `prediction` (the planner's
    prediction made at step k, for step k + 1, row k) is closer to the `target` pattern than
    to the `source` pattern (both (cycle, J), cycle 0 beginning at `start`); None if no cycle
    before `end` is."""
    n = len(target)
    for c, k in enumerate(range(start, end - n + 1, n), start=1):
        predicted = prediction[k - 1 : k - 1 + n]
        if len(predicted) < n:
            return None
        if _rms(predicted - target) < _rms(predicted - source):
            return c
    return None


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))
