"""The low-pass filters under the estimators and the PID: unit gain, their stated delay, the
derivative they give, a start at the first input, and settings they refuse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from torobo.estimators.filters import FirstOrderLowpass, SecondOrderLowpass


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


def test_fast_second_order_lowpass_equals_the_reference_bit_for_bit():
    """The compiled update gives the numpy code's float64 output and derivative on a seeded
    (3, n) signal."""
    rng = np.random.default_rng(3)
    fast, reference = (SecondOrderLowpass(70.0, 1e-3, fast=f) for f in (True, False))
    for _ in range(500):
        x = rng.normal(size=(3, 20))
        (y_fast, v_fast), (y_ref, v_ref) = fast.update(x), reference.update(x)
        np.testing.assert_array_equal(y_fast, y_ref)
        np.testing.assert_array_equal(v_fast, v_ref)
