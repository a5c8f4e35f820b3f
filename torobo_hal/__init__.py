"""Hardware abstraction: one robot interface, its backends (MuJoCo: `mujoco/`, CAN: `can/`,
the master controllers: `master_controller/`) registered by name in `backends.py`, and the
HAL's sections of the robot YAML (loaded with every other section by `torobo.config`)."""

from torobo.hal.backends import make_robot, make_virtual_torobo
from torobo.hal.config import HalConfig
from torobo.hal.errors import (
    CommandError,
    ConfigError,
    ExperimenterError,
    HalError,
    LifecycleError,
    RenderingUnavailableError,
    SimulationRequestError,
)
from torobo.hal.robot import Command, CommandMode, Fault, JointState, LifecycleState, Robot
from torobo.import_root import require_name

require_name(__name__, "torobo.hal")

__all__ = [
    "Command",
    "CommandError",
    "CommandMode",
    "ConfigError",
    "ExperimenterError",
    "Fault",
    "HalConfig",
    "HalError",
    "JointState",
    "LifecycleError",
    "LifecycleState",
    "RenderingUnavailableError",
    "Robot",
    "SimulationRequestError",
    "make_robot",
    "make_virtual_torobo",
]
