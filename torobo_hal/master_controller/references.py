"""The per-tick references a command becomes: positions clipped to `position_limits`, or
currents: torques clipped to `torque_limit` over the torque constant. No reference outside
the joint limits leaves the host."""

from __future__ import annotations

import numpy as np

from torobo.hal.config import HalConfig, MasterControllerBackend
from torobo.hal.master_controller.messages import JointOrder
from torobo.hal.robot import Command, CommandMode


class References:
    """Turns a HAL command into the controllers' reference per joint (config order).

    Args:
        config: the validated robot config (limits, `backend.master_controller`'s
            `torque_constant` [N m/A]).
    """

    def __init__(self, config: HalConfig) -> None:
        mc = config.backend.section_as(MasterControllerBackend)
        self._kt = config.per_joint(mc.torque_constant, config.joint_names)
        self._torque_limit = config.joint_array("torque_limit")
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._lo, self._hi = limits[:, 0], limits[:, 1]

    def of(self, command: Command) -> tuple[JointOrder, np.ndarray, np.ndarray]:
        """(the joint order, the references [A or rad], which joints were outside their
        limits and clipped)."""
        value = command.value
        scale: np.ndarray | float
        if command.mode is CommandMode.TORQUE:
            lo, hi, order, scale = (
                -self._torque_limit,
                self._torque_limit,
                JointOrder.CURRENT,
                self._kt,
            )
        else:
            lo, hi, order, scale = self._lo, self._hi, JointOrder.POSITION, 1.0
        outside = (value < lo) | (value > hi)
        return order, np.clip(value, lo, hi) / scale, outside
