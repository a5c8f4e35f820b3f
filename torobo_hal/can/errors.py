"""Typed errors of the CAN backend and the virtual device. Messages say what is wrong and what
to do. Faults while the robot runs are states (`Robot.fault`), not these exceptions: these are
raised where a call cannot do its job (opening a bus, a protocol description that does not fit,
joint controllers that do not answer or refuse to enable)."""

from torobo.hal.errors import HalError


class CanError(HalError):
    """Base of every error of the CAN backend."""


class ProtocolError(CanError, ValueError):
    """The protocol description cannot be used, or a frame does not fit it."""


class BusError(CanError):
    """A CAN bus cannot be opened, or refuses a frame (bus off, interface down)."""


class DeviceNotReadyError(CanError):
    """The joint controllers do not answer, or refuse a request (enable, clear fault)."""
