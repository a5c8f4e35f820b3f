"""Threshold and time filter of Eq. ExcessTorque, and the low-pass filters under the
estimators: the properties the paper relies on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.analytic import Pendulum
from torobo.controllers.law import ExcessFilter, LawParams, ReferenceLaw
from torobo.estimators import RigidBodyDynamics, RneaResidual
from torobo.estimators.filters import FirstOrderLowpass, SecondOrderLowpass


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


def _pendulum_law(names: tuple[str, ...], threshold) -> LawParams:
    """A control law for the pendulum with the deadband `threshold` [N m]."""
    one = [1.0]
    return LawParams(
        joint_names=names,
        dt=1e-3,
        threshold=threshold,
        alpha=0.5,
        e_max=3.0,
        planner_indices=[0],
        k_r=one,
        k_p=[0.0],
        home=[0.0],
        lower=[-3.0],
        upper=[3.0],
        margin=0.05,
        max_speed=[2.0],
        max_tracking_error=0.3,
        kp=[10.0],
        ki=[0.0],
        kd=one,
        i_limit=[0.0],
        torque_limit=[10.0],
        derivative_cutoff_hz=100.0,
    )


def test_law_runs_the_filter_on_the_estimate():
    """The control law's excess-torque stages agree with running the estimator and the filter
    by hand."""
    p = Pendulum()
    make = lambda: RneaResidual(RigidBodyDynamics(p.path, p.names), 1e-3, 20.0)  # noqa: E731
    law = ReferenceLaw(_pendulum_law(tuple(p.names), [0.2]))
    law.reset(np.zeros(1))
    pipeline_estimator, estimator, f = make(), make(), ExcessFilter(0.2, 0.5, 3.0)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q, dq, tau = rng.normal(size=(3, 1))
        out = law.step(pipeline_estimator.update(q, dq, tau), q, dq, q, None).excess
        raw = estimator.update(q, dq, tau)
        e, filtered = f.update(raw)
        np.testing.assert_array_equal(out.raw, raw)
        np.testing.assert_array_equal(out.thresholded, e)
        np.testing.assert_array_equal(out.filtered, filtered)


def test_law_refuses_wrong_threshold_count():
    """A deadband with another number of joints than the law's is refused."""
    p = Pendulum()
    with pytest.raises(ValueError, match="2 thresholds for 1 joints"):
        _pendulum_law(tuple(p.names), np.array([0.1, 0.2]))


@pytest.mark.parametrize("cls", [FirstOrderLowpass, SecondOrderLowpass])
def test_lowpass_unit_gain_and_delay(cls):
    """Both low-passes have unit DC gain, and a slow ramp comes out delayed by `delay_s`
    (within one sample: the input is taken as held over the sample period)."""
    dt, slope = 1e-3, 2.0
    f = cls(10.0, dt)
    for k in range(3000):
        out = f.update(np.array([slope * k * dt]))
        y = out[0] if isinstance(out, tuple) else out
    assert slope * 2999 * dt - y[0] == pytest.approx(slope * f.delay_s, abs=slope * dt)


def test_critical_lowpass_derivative_of_sine():
    """The rate output of the two-pole filter is the derivative of its output (a sine well
    below the cutoff comes out with amplitude w A)."""
    dt, w = 1e-3, 2 * math.pi * 1.0
    f = SecondOrderLowpass(30.0, dt)
    ys, rates = [], []
    for k in range(4000):
        y, rate = f.update(np.array([np.sin(w * k * dt)]))
        ys.append(y[0])
        rates.append(rate[0])
    ys, rates = np.array(ys), np.array(rates)
    np.testing.assert_allclose(np.gradient(ys, dt)[2000:-1], rates[2000:-1], atol=1e-2 * w)
    assert rates[2000:].max() == pytest.approx(w, rel=1e-2)


def test_filters_start_at_first_input():
    """A filter's first output is its first input (no start-up transient), rate zero."""
    y, rate = SecondOrderLowpass(5.0, 1e-3).update(np.array([3.0, -1.0]))
    np.testing.assert_array_equal(y, [3.0, -1.0])
    np.testing.assert_array_equal(rate, 0.0)
    np.testing.assert_array_equal(FirstOrderLowpass(5.0, 1e-3).update(np.array([2.0])), [2.0])


def test_bad_filter_cutoff_is_refused():
    """A cutoff <= 0 Hz is refused."""
    with pytest.raises(ValueError, match="cutoff must be a positive number of Hz"):
        SecondOrderLowpass(0.0, 1e-3)
