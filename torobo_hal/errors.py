"""Typed errors of the hardware-abstraction layer. Messages say what is wrong and what to do."""

from torobo.errors import ToroboError


class HalError(ToroboError):
    """Base of every error raised by torobo.hal."""


class ConfigError(HalError):
    """A robot YAML that cannot be used; the message names the file, key path and problem."""


class LifecycleError(HalError):
    """A call that the robot's lifecycle state does not allow (e.g. write() before activate())."""


class RenderingUnavailableError(HalError):
    """Offscreen rendering needs OpenGL (EGL or OSMesa); the message says how to get it."""


class ExperimenterError(HalError):
    """A bad setting or call of the simulated experimenter (impedance, path, trajectory)."""


class CommandError(HalError, ValueError):
    """A command that does not fit the robot (wrong number of values)."""


class SimulationRequestError(HalError, ValueError):
    """A request the simulation cannot carry out: an unknown joint, site, body or camera, a
    non-finite or misplaced wrench, a frame larger than the model's offscreen buffer."""
