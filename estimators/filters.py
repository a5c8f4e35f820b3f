"""Discrete low-pass filters of vector signals, exact for a signal held over each sample
(zero-order hold), so their behaviour does not depend on the sample rate.

A filter starts at its first input (no start-up transient) and works on arrays of any shape,
element by element. The two-pole filter's fast path (`fast=True`) runs its update in one
compiled kernel, operation for operation as the numpy code beside it: the same float64
numbers (tests/estimators/test_filters.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np
import scipy.linalg

from torobo.compiling import announced
from torobo.estimators.errors import EstimatorSettingError


def _check(cutoff_hz: float, dt: float) -> None:
    if not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
        raise EstimatorSettingError(
            f"filter cutoff must be a positive number of Hz, got {cutoff_hz}"
        )
    if not (dt > 0 and math.isfinite(dt)):
        raise EstimatorSettingError(f"sample period must be a positive number of s, got {dt}")


class FirstOrderLowpass:
    """y' = w (x - y), w = 2 pi cutoff_hz: unit DC gain, delay 1/w at low frequency.

    Args:
        cutoff_hz: corner frequency [Hz].
        dt: sample period [s].
    """

    def __init__(self, cutoff_hz: float, dt: float) -> None:
        _check(cutoff_hz, dt)
        self.cutoff_hz = cutoff_hz
        self.a = self.gain(cutoff_hz, dt)
        self.y: np.ndarray | None = None

    @staticmethod
    def gain(cutoff_hz: float, dt: float) -> float:
        """The per-sample step a of y += a (x - y), exact for x held over each sample."""
        return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)

    @property
    def delay_s(self) -> float:
        """Group delay at low frequency [s]."""
        return 1.0 / (2.0 * math.pi * self.cutoff_hz)

    def reset(self) -> None:
        self.y = None

    def update(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample; returns the filter's output array (updated in place next call)."""
        if self.y is None:
            self.y = np.array(x, dtype=float)
            self._a = np.full_like(self.y, self.a)  # array * array is cheaper than * float
        else:
            self.y += self._a * (x - self.y)
        return self.y


class SecondOrderLowpass:
    """Two-pole low-pass, y'' = w^2 (x - y) - 2 zeta w y', w = 2 pi cutoff_hz, that also gives
    the derivative y' of its output: a filtered differentiator.

    Butterworth by default (zeta = 1/sqrt(2): flattest pass band, 4% overshoot on a step):
    for noise that grows with frequency, as a differentiated velocity's does, the noise
    passed grows as w^3 / zeta while the delay at low frequency is 2 zeta / w, so at equal
    delay this damping passes 30% less noise than two equal real poles (zeta = 1). Above the
    cutoff the gain falls as 1/f^2.

    Args:
        cutoff_hz: natural frequency of the poles, the -3 dB point for zeta = 1/sqrt(2) [Hz].
        dt: sample period [s].
        damping: zeta, in (0, 1].
        fast: update through the compiled kernel (same numbers).
    """

    def __init__(
        self,
        cutoff_hz: float,
        dt: float,
        damping: float = 1 / math.sqrt(2),
        *,
        fast: bool = True,
    ) -> None:
        _check(cutoff_hz, dt)
        if not 0 < damping <= 1:
            raise EstimatorSettingError(f"filter damping must lie in (0, 1], got {damping}")
        self.cutoff_hz = cutoff_hz
        self.damping = damping
        w = 2.0 * math.pi * cutoff_hz
        # zero-order-hold discretization of A = [[0, 1], [-w^2, -2 zeta w]], B = [0, w^2]
        A = np.array([[0.0, 1.0], [-w * w, -2.0 * damping * w]])
        phi = scipy.linalg.expm(A * dt)
        gamma = np.linalg.solve(A, (phi - np.eye(2)) @ np.array([0.0, w * w]))
        self._phi = phi
        self._gamma = gamma
        self.fast = fast
        (p11, p12), (p21, p22) = phi
        self._coefficients = np.array([p11, p12, gamma[0], gamma[1], p21, p22])
        self.y: np.ndarray | None = None
        self.rate: np.ndarray | None = None
        if fast:  # compile (or load from the cache) now, not at the first sample
            z = np.zeros(1)
            with announced("the estimator's filter kernel"):
                _second_order(z, z.copy(), z, self._coefficients)

    @property
    def delay_s(self) -> float:
        """Group delay at low frequency [s]."""
        return 2.0 * self.damping / (2.0 * math.pi * self.cutoff_hz)

    def reset(self) -> None:
        self.y = self.rate = None

    def update(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Filter one sample; returns (output, its time derivative [unit/s]), both arrays the
        filter updates in place on the next call."""
        if self.y is None:
            self.y = np.array(x, dtype=float)
            self.rate = np.zeros_like(self.y)
            # coefficients as arrays of the signal's shape: array * array is cheaper than * float
            (p11, p12), (p21, p22) = self._phi
            self._c = [np.full_like(self.y, c) for c in (p11, p12, *self._gamma, p21, p22)]
            self._flat = self.y.reshape(-1), self.rate.reshape(-1)
            return self.y, self.rate
        if self.fast:
            x = np.asarray(x, dtype=float)
            _second_order(*self._flat, x.reshape(-1), self._coefficients)
            assert self.rate is not None  # set with y by the first sample
            return self.y, self.rate
        p11, p12, g1, g2, p21, p22 = self._c
        y, v = self.y, self.rate
        y_new = p11 * y
        y_new += p12 * v
        y_new += g1 * x
        v *= p22
        v += p21 * y
        v += g2 * x
        y[...] = y_new
        return y, v


@numba.njit(cache=True, nogil=True)
def _second_order(y, v, x, c):
    """`SecondOrderLowpass.update` in place on flat arrays, with c = (p11, p12, g1, g2, p21,
    p22): the numpy code's operations in its order."""
    p11, p12, g1, g2, p21, p22 = c[0], c[1], c[2], c[3], c[4], c[5]
    for i in range(y.shape[0]):
        y_new = p11 * y[i] + p12 * v[i] + g1 * x[i]
        v[i] = v[i] * p22 + p21 * y[i] + g2 * x[i]
        y[i] = y_new
