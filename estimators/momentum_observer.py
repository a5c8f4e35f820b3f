"""Generalized-momentum observer: tau_ext without joint acceleration."""

from __future__ import annotations

import numpy as np

from torobo.estimators.dynamics import RigidBodyDynamics
from torobo.estimators.errors import EstimatorSettingError
from torobo.estimators.estimator import ExcessTorqueEstimator
from torobo.estimators.filters import SecondOrderLowpass


class MomentumObserver(ExcessTorqueEstimator):
    """The residual r of the generalized momentum p = M(q) dq:

        r_t = K_O [p_t - p_0 - sum_k dt (tau_k + C(q_k, dq_k)^T dq_k - g(q_k) + r_{k-1})],

    which follows tau_ext as a first-order lag of bandwidth K_O (since dp/dt = tau + tau_ext
    + C^T dq - g), without differentiating the velocity. Velocity noise enters as K_O M dq
    noise, flat up to K_O, so an optional two-pole Butterworth low-pass after the observer
    (`SecondOrderLowpass`) trades a little delay for much less noise. The observer assumes no
    external torque when it starts (r_0 = 0).

    Args:
        dynamics: the robot's rigid-body model (joint order of the readings).
        dt: sample period [s]; K_O dt must be below 1.
        gain: observer gain K_O [1/s], its bandwidth.
        output_cutoff_hz: cutoff of the output low-pass [Hz]; None for none.
        fast: the output low-pass's compiled update (same numbers).
    """

    def __init__(
        self,
        dynamics: RigidBodyDynamics,
        dt: float,
        gain: float,
        output_cutoff_hz: float | None = None,
        *,
        fast: bool = True,
    ) -> None:
        super().__init__(dynamics.n, dt)
        if not 0 < gain * dt < 1:
            raise EstimatorSettingError(
                f"observer gain {gain} 1/s with period {dt} s: K_O dt must lie in (0, 1) for a "
                "stable discrete observer; lower the gain"
            )
        self.dynamics = dynamics
        self.gain = gain
        self._output = (
            SecondOrderLowpass(output_cutoff_hz, dt, fast=fast) if output_cutoff_hz else None
        )
        self._zero = np.zeros(dynamics.n)
        self.reset()

    @property
    def delay_s(self) -> float:
        return 1.0 / self.gain + (self._output.delay_s if self._output else 0.0)

    def reset(self) -> None:
        self._p0: np.ndarray | None = None
        self._integral = np.zeros(self.n)
        self._r = np.zeros(self.n)
        if self._output is not None:
            self._output.reset()

    def update(self, q, dq, tau, ddq=None):
        d = self.dynamics
        g = d.gravity(q)
        p = d.inverse_dynamics(q, self._zero, dq) - g  # M(q) dq, without forming M
        if self._p0 is None:
            self._p0 = p
        else:
            beta = d.coriolis_matrix(q, dq).T @ dq - g
            self._integral += self.dt * (tau + beta + self._r)
            self._r = self.gain * (p - self._p0 - self._integral)
        if self._output is None:
            return self._r.copy()
        return self._output.update(self._r)[0].copy()
