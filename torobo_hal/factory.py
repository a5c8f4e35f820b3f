"""Choose the backend a robot config asks for, and the simulation behind the virtual Torobo:
the one place that knows every backend (the backends do not know each other)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from torobo.hal.config import HalConfig
from torobo.hal.errors import HalError
from torobo.hal.robot import Robot

if TYPE_CHECKING:
    from torobo.hal.can import VirtualTorobo
    from torobo.hal.master_controller import ForceFollowing, VirtualMasterControllers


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

        assert config.backend.can is not None  # the config requires the section of its type
        device = make_virtual_torobo(config) if config.backend.can.device == "virtual" else None
        return CanRobot(config, device=device)
    if config.backend.type == "master_controller":
        from torobo.hal.master_controller import MasterControllerRobot

        assert config.backend.master_controller is not None  # required with its type
        virtual = config.backend.master_controller.device == "virtual"
        if virtual and config.backend.device_compliance:
            raise HalError(
                f"{config.path or 'robot config'}: backend.master_controller: device-side "
                "compliance needs the virtual controllers' law, which the HAL does not build: "
                "run them in another process (`torobo device`, device: external) or build them "
                "with torobo.build.build_virtual_master_controllers"
            )
        return MasterControllerRobot(
            config, device=make_virtual_master_controllers(config) if virtual else None
        )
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

    return VirtualTorobo(config, lambda: MujocoRobot(simulation_config(config)), **options)


def make_virtual_master_controllers(
    config: HalConfig, follower: Callable[[], ForceFollowing] | None = None, **options: Any
) -> VirtualMasterControllers:
    """The virtual master controllers of a master-controller config, simulated by the MuJoCo
    backend in lockstep at `device_rate_hz`. `follower` makes the external-force-following
    law (`torobo.build.build_virtual_master_controllers` gives the stack's; None: that mode
    holds). `options` go to `VirtualMasterControllers` (`wrap_link`)."""
    from torobo.hal.master_controller import VirtualMasterControllers
    from torobo.hal.mujoco import MujocoRobot

    assert config.backend.master_controller is not None  # required with its type
    rate = config.backend.master_controller.device_rate_hz
    control = config.control.model_copy(update={"rate_hz": rate, "planner_rate_hz": rate})
    simulation = simulation_config(config).model_copy(update={"control": control})
    return VirtualMasterControllers(config, lambda: MujocoRobot(simulation), follower, **options)


def simulation_config(config: HalConfig) -> HalConfig:
    """`config` as a MuJoCo robot in lockstep: the simulation behind a virtual device."""
    backend = config.backend
    mujoco = backend.mujoco.model_copy(update={"pacing": "lockstep"})
    return config.model_copy(
        update={"backend": backend.model_copy(update={"type": "mujoco", "mujoco": mujoco})}
    )
