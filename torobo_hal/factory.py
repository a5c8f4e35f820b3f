"""Choose the backend a robot config asks for."""

from __future__ import annotations

from torobo.hal.config import RobotConfig
from torobo.hal.errors import HalError
from torobo.hal.robot import Robot


def make_robot(config: RobotConfig) -> Robot:
    """The robot of `config.backend.type`, not yet connected (call `connect()`).

    Raises:
        HalError: the backend is not available in this installation.
    """
    if config.backend.type == "mujoco":
        from torobo.hal.mujoco import MujocoRobot  # deferred: only the chosen backend loads

        return MujocoRobot(config)
    if config.backend.type == "can":
        from torobo.hal.can import CanRobot, VirtualTorobo

        device = VirtualTorobo(config) if config.backend.can.device == "virtual" else None
        return CanRobot(config, device=device)
    raise HalError(
        f"{config.path or 'robot config'}: backend.type: the `{config.backend.type}` backend is "
        "not available in this version of torobo_hal"
    )
