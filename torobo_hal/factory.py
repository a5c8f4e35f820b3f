"""Choose the backend a robot config asks for, and the simulation behind the virtual Torobo:
the one place that knows every backend (the backends do not know each other)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from torobo.hal.config import HalConfig
from torobo.hal.errors import HalError
from torobo.hal.robot import Robot

if TYPE_CHECKING:
    from torobo.hal.can import VirtualTorobo


def make_robot(config: HalConfig) -> Robot:
    """The robot of `config.backend.type`, not yet connected (call `connect()`).

    Raises:
        HalError: the backend is not available in this installation.
    """
    if config.backend.type == "mujoco":
        from torobo.hal.mujoco import MujocoRobot  # deferred: only the chosen backend loads

        return MujocoRobot(config)
    if config.backend.type == "can":
        from torobo.hal.can import CanRobot

        device = make_virtual_torobo(config) if config.backend.can.device == "virtual" else None
        return CanRobot(config, device=device)
    raise HalError(
        f"{config.path or 'robot config'}: backend.type: the `{config.backend.type}` backend is "
        "not available in this version of torobo.hal"
    )


def make_virtual_torobo(config: HalConfig, **options: Any) -> VirtualTorobo:
    """The virtual Torobo on the buses of a CAN config, simulated by the MuJoCo backend in
    lockstep (the device paces the simulation itself). `options` go to `VirtualTorobo`
    (`open_bus`, `codec`)."""
    from torobo.hal.can import VirtualTorobo
    from torobo.hal.mujoco import MujocoRobot

    backend = config.backend
    mujoco = backend.mujoco.model_copy(update={"pacing": "lockstep"})
    simulation = config.model_copy(
        update={"backend": backend.model_copy(update={"type": "mujoco", "mujoco": mujoco})}
    )
    return VirtualTorobo(config, lambda: MujocoRobot(simulation), **options)
