"""The torque feed-forward of the excess torque: the motors add a multiple of the person's
own torque, so the arm feels lighter to move."""

from __future__ import annotations

import numpy as np

from torobo.controllers.errors import ControlSettingError


def check_assist(gain: np.ndarray, limit: np.ndarray) -> None:
    """Refuse gains or bounds that are negative or not finite.

    Raises:
        ControlSettingError: naming the value.
    """
    for what, values in (("assist gain", gain), ("assist limit", limit)):
        if not (np.all(np.isfinite(values)) and np.all(values >= 0)):
            raise ControlSettingError(f"{what} must be finite and >= 0, got {values}")


class TorqueAssist:
    """tau_a = clip(c e~, -tau_max, tau_max) on the planner joints.

    The motors push along with the filtered excess torque e~: under a person's torque tau the
    joint moves as if its inertia and damping were divided by 1 + c (while the estimate
    follows tau), and a target it is held from is felt with the stiffness divided by 1 + c
    (the PID's, plus k_p's). The bound keeps what the motors add for the person finite
    whatever the estimate does.

    Args:
        gain: c per planner joint [1], planner order.
        limit: tau_max per planner joint [N m], planner order.
        indices: config-order index of each planner joint.
        n_joints: joints in config order.
    """

    def __init__(
        self, gain: np.ndarray, limit: np.ndarray, indices: np.ndarray, n_joints: int
    ) -> None:
        self.gain = np.asarray(gain, dtype=float)
        self.limit = np.asarray(limit, dtype=float)
        check_assist(self.gain, self.limit)
        self.indices = np.asarray(indices, dtype=np.int64)
        self._torque = np.zeros(n_joints)

    def torque(self, e_filtered: np.ndarray) -> np.ndarray:
        """tau_a [N m] of every joint (config order; zero off the planner joints) for the
        filtered excess torque e~ [N m, config order]. Returns a new array."""
        out = self._torque.copy()
        a = self.gain * e_filtered[self.indices]
        out[self.indices] = np.clip(a, -self.limit, self.limit)
        return out
