"""Damping of the arm's resonance with a stiff partner: velocity feedback through a band-pass,
so it damps the few-Hz oscillation an arm held by a stiff hand can fall into, and not the
slower guided motion."""

from __future__ import annotations

import math

import numpy as np

from torobo.controllers.errors import ControlSettingError


def band_pass(frequency_hz: float, q: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the discrete two-pole band-pass (bilinear transform, pre-warped at the centre)
    of H(s) = (w0 / Q) s / (s^2 + (w0 / Q) s + w0^2): unit gain at the centre frequency, -20 dB
    per decade on either side, a[0] = 1.

    Raises:
        ControlSettingError: a centre at or above the Nyquist frequency, or Q <= 0.
    """
    if not (0 < frequency_hz < 0.5 / dt and math.isfinite(frequency_hz)):
        raise ControlSettingError(
            f"resonance frequency {frequency_hz:g} Hz must lie between 0 and half the control "
            f"rate ({0.5 / dt:g} Hz)"
        )
    if not (q > 0 and math.isfinite(q)):
        raise ControlSettingError(f"resonance quality factor must be > 0, got {q:g}")
    w0 = 2.0 * math.pi * frequency_hz
    k = w0 / math.tan(w0 * dt / 2.0)  # pre-warped bilinear constant
    bw = w0 / q
    norm = k * k + bw * k + w0 * w0
    b = np.array([bw * k, 0.0, -bw * k]) / norm
    a = np.array([1.0, (2.0 * w0 * w0 - 2.0 * k * k) / norm, (k * k - bw * k + w0 * w0) / norm])
    return b, a


class ResonanceDamper:
    """tau_r = -g BP(dq) on the planner joints, BP the band-pass of `band_pass`.

    Args:
        gain: g per planner joint [N m s/rad], planner order (0: off).
        frequency_hz: centre of the band [Hz]; q: its quality factor [1].
        dt: control period [s].
        indices: config-order index of each planner joint.
        n_joints: joints in config order.
    """

    def __init__(
        self,
        gain: np.ndarray,
        frequency_hz: float,
        q: float,
        dt: float,
        indices: np.ndarray,
        n_joints: int,
    ) -> None:
        self.gain = np.asarray(gain, dtype=float)
        if not (np.all(np.isfinite(self.gain)) and np.all(self.gain >= 0)):
            raise ControlSettingError(
                f"resonance damping must be finite and >= 0 N m s/rad, got {self.gain}"
            )
        self.b, self.a = band_pass(frequency_hz, q, dt)
        self.indices = np.asarray(indices, dtype=np.int64)
        self._torque = np.zeros(n_joints)
        self.reset()

    def reset(self) -> None:
        n = len(self.indices)
        self._x = np.zeros((2, n))  # the last two inputs and outputs of the band-pass
        self._y = np.zeros((2, n))

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """tau_r [N m] of every joint (config order) for the measured velocities dq [rad/s,
        config order]; advances the filter by one sample. Returns a new array."""
        b, a, x, y = self.b, self.a, self._x, self._y
        v = dq[self.indices]
        out = b[0] * v + b[1] * x[0] + b[2] * x[1] - a[1] * y[0] - a[2] * y[1]
        x[1] = x[0]
        x[0] = v
        y[1] = y[0]
        y[0] = out
        torque = self._torque.copy()
        torque[self.indices] = -self.gain * out
        return torque
