"""The model torque the joint controller feeds forward: gravity, and the inertia of the
planner reference's own acceleration."""

from __future__ import annotations

import numpy as np

from torobo.estimators.dynamics import RigidBodyDynamics


class ModelFeedforward:
    """tau_ff = g(q) + M(q) a, a = k_r * (the reference's acceleration) on the planner joints.

    The second term is the torque that moves the arm along the reference by itself (one
    inverse-dynamics call, `RigidBodyDynamics.inverse_dynamics(q, 0, a)`), so a planner joint
    tracks its reference with low gains; k_r weighs it like the rest of the planner's term.
    Velocity-dependent (Coriolis) torques of the reference are left out: at the patterns'
    speeds they are small against the PID's own correction.

    Args:
        dynamics: the robot's rigid-body model (config joint order).
        planner_indices: config-order index of each planner joint.
        k_r: the target law's gain per planner joint [1], planner order.
        inertia: add M(q) a (else gravity only).
    """

    def __init__(
        self,
        dynamics: RigidBodyDynamics,
        planner_indices: np.ndarray,
        k_r: np.ndarray,
        inertia: bool,
    ) -> None:
        self.dynamics = dynamics
        self.indices = np.asarray(planner_indices, dtype=np.int64)
        self.k_r = np.asarray(k_r, dtype=float)
        self.inertia = inertia
        self._zero = np.zeros(dynamics.n)
        self._acceleration = np.zeros(dynamics.n)

    def torque(self, q: np.ndarray, acceleration: np.ndarray | None = None) -> np.ndarray:
        """tau_ff [N m, config order] at position q [rad] for the reference's acceleration
        [rad/s^2, planner order; None: gravity only]."""
        if not self.inertia or acceleration is None:
            return self.dynamics.gravity(q)
        self._acceleration[self.indices] = self.k_r * acceleration
        return self.dynamics.inverse_dynamics(q, self._zero, self._acceleration)
