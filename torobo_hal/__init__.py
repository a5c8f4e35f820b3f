"""Hardware abstraction: one robot interface, a MuJoCo and a CAN backend, the robot YAML."""

from torobo.hal.config import RobotConfig, load_robot_config
from torobo.hal.errors import ConfigError, HalError, LifecycleError, RenderingUnavailableError
from torobo.hal.factory import make_robot, make_virtual_torobo
from torobo.hal.robot import Command, CommandMode, Fault, JointState, LifecycleState, Robot

__all__ = [
    "Command",
    "CommandMode",
    "ConfigError",
    "Fault",
    "HalError",
    "JointState",
    "LifecycleError",
    "LifecycleState",
    "RenderingUnavailableError",
    "Robot",
    "RobotConfig",
    "load_robot_config",
    "make_robot",
    "make_virtual_torobo",
]
