"""The joint limits a command is clipped to before it is encoded, so that no command outside
them leaves the host."""

from __future__ import annotations

import numpy as np

from torobo.hal.can.codec import Codec
from torobo.hal.config import HalConfig
from torobo.hal.robot import Command, CommandMode


class CommandLimits:
    """Per mode, the joint limits (`torque_limit` [N m], `position_limits` [rad], config order)
    and the largest range inside them the frame's scaled integers carry exactly.

    Args:
        config: the validated robot config.
        codec: the protocol codec, for each command's resolution.
    """

    def __init__(self, config: HalConfig, codec: Codec) -> None:
        torque = config.joint_array("torque_limit")
        position = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._limits = {  # mode -> (limits, limits on the frame's grid) per joint
            CommandMode.TORQUE: _on_grid(-torque, torque, codec, CommandMode.TORQUE),
            CommandMode.POSITION: _on_grid(
                position[:, 0], position[:, 1], codec, CommandMode.POSITION
            ),
        }

    def clip(self, command: Command) -> tuple[np.ndarray, np.ndarray]:
        """(the values to send, which joints were outside their limits)."""
        lo, hi, grid_lo, grid_hi = self._limits[command.mode]
        value = command.value
        outside = (value < lo) | (value > hi)
        return np.clip(value, grid_lo, grid_hi), outside


def _on_grid(
    lo: np.ndarray, hi: np.ndarray, codec: Codec, mode: CommandMode
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The limits and the largest range inside them that the frame's scaled integers carry
    exactly, so that rounding in the encoder never puts a command past a limit."""
    step = codec.command_resolution(mode)
    return lo, hi, np.ceil(lo / step - 1e-6) * step, np.floor(hi / step + 1e-6) * step
