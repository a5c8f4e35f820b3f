"""PID joint control, vectorized over joints."""

from __future__ import annotations

import numpy as np

from torobo.estimators.filters import FirstOrderLowpass


class Pid:
    """tau = kp (target - q) + I - kd LPF(dq) + feedforward, clipped to +-torque_limit.

    - Derivative on measurement: the damping acts on the measured velocity (low-passed), not
      on the error, so a step of the target does not kick the joint.
    - Integral as a torque, I += ki (target - q) dt, bounded to +-i_limit and frozen while the
      output saturates in the direction the error pushes (anti-windup).
    - Feedforward (gravity torque from the model) is added before the clip.

    All arrays are per joint, one order (config order).

    Args:
        kp: proportional gains [N m/rad].
        ki: integral gains [N m/(rad s)].
        kd: derivative gains on measured velocity [N m s/rad].
        i_limit: bound of the integral torque [N m].
        torque_limit: output bound [N m].
        dt: control period [s].
        derivative_cutoff_hz: corner frequency of the velocity low-pass [Hz].
    """

    def __init__(
        self,
        kp: np.ndarray,
        ki: np.ndarray,
        kd: np.ndarray,
        i_limit: np.ndarray,
        torque_limit: np.ndarray,
        dt: float,
        derivative_cutoff_hz: float,
    ) -> None:
        self.kp, self.ki, self.kd = (np.asarray(g, dtype=float) for g in (kp, ki, kd))
        self.i_limit = np.asarray(i_limit, dtype=float)
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        self._negative_limit = -self.torque_limit
        self.dt = dt
        self.velocity_filter = FirstOrderLowpass(derivative_cutoff_hz, dt)
        self.integral = np.zeros_like(self.kp)
        self._ki_dt = self.ki * dt
        self._integrates = bool(np.any(self.ki > 0))

    def reset(self) -> None:
        self.velocity_filter.reset()
        self.integral[:] = 0.0

    def update(
        self,
        target: np.ndarray,
        q: np.ndarray,
        dq: np.ndarray,
        feedforward: np.ndarray | None = None,
    ) -> np.ndarray:
        """Torque command [N m] for targets [rad] at position [rad] and velocity [rad/s];
        `feedforward` [N m] is added before the clip. Returns a new array."""
        error = target - q
        u = self.kp * error
        u -= self.kd * self.velocity_filter.update(dq)
        if feedforward is not None:
            u += feedforward
        if self._integrates:
            integral = self.integral + self._ki_dt * error
            integral = np.clip(integral, -self.i_limit, self.i_limit, out=integral)
            unclipped = u + integral
            winding = (np.abs(unclipped) > self.torque_limit) & (error * unclipped > 0)
            self.integral = np.where(winding, self.integral, integral)  # anti-windup
            u += self.integral
        np.minimum(u, self.torque_limit, out=u)
        return np.maximum(u, self._negative_limit, out=u)
