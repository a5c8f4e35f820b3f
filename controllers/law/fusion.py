"""The gain-fusion target law (paper Eq. target joint angle)."""

from __future__ import annotations

import numpy as np

from torobo.controllers.errors import ControlSettingError


def check_gains(k_r: np.ndarray, k_p: np.ndarray, indices: np.ndarray) -> None:
    """Refuse gains that are not one per planner joint.

    Raises:
        ControlSettingError: k_r, k_p and the planner indices differ in shape.
    """
    if not k_r.shape == k_p.shape == indices.shape:
        raise ControlSettingError(
            f"k_r {k_r.shape}, k_p {k_p.shape} and planner indices {indices.shape} must have "
            "one entry per planner joint"
        )


class GainFusion:
    """Joint targets from the planner's intended move and the person's excess torque.

    For the planner joints, every control tick,

        theta*_{t+1} = k_r (theta_bar_t - theta_t) + k_p e~_t + theta_t,

    with theta_bar the latest planner output (held between planner steps), theta the measured
    angles and e~ the filtered excess torque. k_r = 1, k_p = 0 follows the planner; k_r = 0,
    k_p > 0 yields to the push (the target moves k_p rad per N m ahead of the joint in the
    push's direction). Every other joint targets its home posture.

    Args:
        k_r: gain on the intended move per planner joint [1], planner order.
        k_p: gain on the excess torque per planner joint [rad/(N m)], planner order.
        indices: config-order index of each planner joint.
        home: home posture of every joint [rad], config order.
    """

    def __init__(
        self, k_r: np.ndarray, k_p: np.ndarray, indices: np.ndarray, home: np.ndarray
    ) -> None:
        self.k_r = np.asarray(k_r, dtype=float)
        self.k_p = np.asarray(k_p, dtype=float)
        self.indices = np.asarray(indices, dtype=np.int64)
        self.home = np.asarray(home, dtype=float)
        check_gains(self.k_r, self.k_p, self.indices)

    def target(self, q: np.ndarray, theta_bar: np.ndarray, e_filtered: np.ndarray) -> np.ndarray:
        """Targets [rad] of all joints (config order) from the measured angles `q` [rad, config
        order], the planner output `theta_bar` [rad, planner order] and the filtered excess
        torque `e_filtered` [N m, config order]. Returns a new array."""
        i = self.indices
        theta = q[i]
        target = self.home.copy()
        # Eq. target joint angle
        target[i] = self.k_r * (theta_bar - theta) + self.k_p * e_filtered[i] + theta
        return target
