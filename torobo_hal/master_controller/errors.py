"""Typed errors of the master-controller backend and the virtual controllers. Faults while the
robot runs are states (`Robot.fault`); these are raised where a call cannot do its job
(a link that does not open, a packet that does not decode, controllers that do not confirm)."""

from torobo.hal.errors import HalError


class MasterControllerError(HalError):
    """Base of every error of the master-controller backend."""


class PacketError(MasterControllerError, ValueError):
    """A packet that does not decode. `kind`: `length` (truncated or too long), `header`,
    `crc`, or `content` (an unknown command code, a joint id out of place)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class LinkError(MasterControllerError):
    """A link (UDP, TCP, serial) that cannot be opened, or fails while in use."""


class NotConfirmedError(MasterControllerError):
    """Controllers that do not answer, or do not confirm a command after every resend."""
