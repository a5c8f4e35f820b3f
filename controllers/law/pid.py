"""PID joint control, vectorized over joints."""

from __future__ import annotations

import numpy as np

from torobo.estimators.filters import FirstOrderLowpass


class Pid:
    """tau = kp (target - q) + I + kd s (v_ref - LPF(dq)) - b LPF(dq) + feedforward, clipped to
    +-torque_limit.

    - Derivative of the target law's planner term: the target of a joint the planner drives
      moves at (1 - k_r) dq + k_r v_ref (v_ref the planner reference's velocity), so the
      error's derivative without the excess-torque term is k_r (v_ref - dq); the damping acts
      on that, with the measured velocity low-passed. It never differentiates the excess
      torque's noise, and a step of the target does not kick the joint. For every other joint
      s = 1 and v_ref = 0: derivative on measurement. So k_r scales a planner joint's damping
      as it scales its stiffness toward the planner's target; in compliant mode (k_r = 0) only
      b damps it. Holding a fixed posture instead of the target law (`hold=True`: the stop
      and fault holds) every joint gets its full damping kd + b.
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
        derivative_scale: s per joint [1] (default 1).
        damping: b per joint [N m s/rad] (default 0).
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
        derivative_scale: np.ndarray | None = None,
        damping: np.ndarray | None = None,
    ) -> None:
        self.kp, self.ki, self.kd = (np.asarray(g, dtype=float) for g in (kp, ki, kd))
        ones, zeros = np.ones_like(self.kp), np.zeros_like(self.kp)
        self.derivative_scale = ones if derivative_scale is None else np.asarray(derivative_scale)
        self.damping = zeros if damping is None else np.asarray(damping, dtype=float)
        self._kd_scaled = self.kd * self.derivative_scale
        self._damping_law = self._kd_scaled + self.damping
        self._damping_hold = self.kd + self.damping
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
        reference_velocity: np.ndarray | None = None,
        *,
        hold: bool = False,
    ) -> np.ndarray:
        """Torque command [N m] for targets [rad] at position [rad] and velocity [rad/s];
        `feedforward` [N m] is added before the clip; `reference_velocity` is v_ref [rad/s]
        of every joint (None: zero); `hold`: the targets are a fixed posture, not the target
        law's. Returns a new array."""
        error = target - q
        u = self.kp * error
        damping = self._damping_hold if hold else self._damping_law
        u -= damping * self.velocity_filter.update(dq)
        if reference_velocity is not None and not hold:
            u += self._kd_scaled * reference_velocity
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
