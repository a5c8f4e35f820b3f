"""Threshold and time filter of Eq. ExcessTorque: the properties the paper relies on."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.controllers.law import ExcessFilter


def test_zero_inside_deadband():
    """Excess torque within +-tau_th gives e = 0 (the threshold stops noise)."""
    f = ExcessFilter(threshold=np.array([0.5, 1.0]), alpha=0.0, e_max=30.0)
    x = np.array([[0.49, -0.99], [-0.5, 1.0], [0.0, 0.0]])
    for row in x:
        e, filtered = f.update(row)
        np.testing.assert_array_equal(e, 0.0)
        np.testing.assert_array_equal(filtered, 0.0)


def test_deadband_shrinks_and_keeps_sign():
    """Outside the deadband e = tau - tau_th (positive) or tau + tau_th (negative)."""
    f = ExcessFilter(threshold=0.5, alpha=0.0, e_max=30.0)
    np.testing.assert_allclose(f.deadband(np.array([2.0, -2.0, 0.7, -0.7])), [1.5, -1.5, 0.2, -0.2])


def test_saturation_at_e_max_both_signs():
    """The filtered value never leaves [-e_max, e_max], from the first sample on."""
    f = ExcessFilter(threshold=0.0, alpha=0.9, e_max=5.0)
    _, first = f.update(np.array([50.0, -50.0]))
    np.testing.assert_array_equal(first, [5.0, -5.0])
    for _ in range(100):
        _, filtered = f.update(np.array([3.0, -3.0]))
    np.testing.assert_array_equal(filtered, [5.0, -5.0])


def test_decay_after_release():
    """After the push stops, e~ decays geometrically by alpha per sample."""
    f = ExcessFilter(threshold=0.5, alpha=0.8, e_max=30.0)
    f.update(np.array([1.5]))  # e = 1.0
    values = [f.update(np.array([0.2]))[1][0] for _ in range(5)]  # inside the deadband
    np.testing.assert_allclose(values, 0.8 ** np.arange(1, 6))


def test_steady_state_gain():
    """A constant e settles at e / (1 - alpha) when below e_max."""
    f = ExcessFilter(threshold=0.0, alpha=0.5, e_max=30.0)
    for _ in range(60):
        _, filtered = f.update(np.array([2.0]))
    assert filtered[0] == pytest.approx(4.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"threshold": -0.1, "alpha": 0.0, "e_max": 1.0}, "threshold must be finite and >= 0"),
        ({"threshold": 0.1, "alpha": 1.0, "e_max": 1.0}, r"alpha must lie in \[0, 1\)"),
        ({"threshold": 0.1, "alpha": 0.0, "e_max": 0.0}, "e_max must be > 0"),
    ],
)
def test_bad_filter_settings_are_refused(kwargs, message):
    """Negative thresholds, alpha outside [0, 1) and e_max <= 0 are refused."""
    with pytest.raises(ValueError, match=message):
        ExcessFilter(**kwargs)
