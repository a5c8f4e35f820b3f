"""Inverse-dynamics (RNEA) residual: tau_ext = rnea(q, dq, ddq) - tau."""

from __future__ import annotations

import numpy as np

from torobo.estimators.dynamics import RigidBodyDynamics
from torobo.estimators.estimator import ExcessTorqueEstimator
from torobo.estimators.filters import SecondOrderLowpass


class RneaResidual(ExcessTorqueEstimator):
    """The model torque of the measured motion minus the measured torque.

    Without a supplied acceleration, the acceleration is the derivative of the velocity after
    a two-pole Butterworth low-pass (`SecondOrderLowpass`). Position and measured torque pass
    the same filter, so the model torque and the measured torque stay in phase: the estimate
    is then the true external torque low-passed by that filter (delay sqrt(2) / (2 pi cutoff)
    at low frequency), with the noise of differentiation cut by 1/f^2 above the cutoff.

    The filter starts from the assumption of no external torque (its torque channel starts at
    the model torque of the first reading, not at its measured torque), as the momentum
    observer does: a first reading taken with the motors still off does not show as a push.

    With a supplied acceleration (e.g. from an accelerometer, or a simulation's truth), the
    residual is computed from the raw readings, unfiltered. Use one way or the other for a
    whole run.

    Args:
        dynamics: the robot's rigid-body model (joint order of the readings).
        dt: sample period [s].
        acceleration_cutoff_hz: cutoff of the filter [Hz].
        fast: the filter's compiled update (same numbers).
    """

    def __init__(
        self,
        dynamics: RigidBodyDynamics,
        dt: float,
        acceleration_cutoff_hz: float,
        *,
        fast: bool = True,
    ) -> None:
        super().__init__(dynamics.n, dt)
        self.dynamics = dynamics
        self._filter = SecondOrderLowpass(acceleration_cutoff_hz, dt, fast=fast)
        self._x = np.empty((3, dynamics.n))  # rows: q, dq, tau

    @property
    def delay_s(self) -> float:
        return self._filter.delay_s

    def reset(self) -> None:
        self._filter.reset()

    def update(self, q, dq, tau, ddq=None):
        if ddq is not None:
            return self.dynamics.residual(q, dq, ddq, tau)
        x = self._x
        x[0], x[1] = q, dq
        if self._filter.y is None:  # start from "no external torque", as the observer does
            x[2] = self.dynamics.inverse_dynamics(q, dq, np.zeros_like(dq))
        else:
            x[2] = tau
        y, rate = self._filter.update(x)
        return self.dynamics.residual(y[0], y[1], rate[1], y[2])
