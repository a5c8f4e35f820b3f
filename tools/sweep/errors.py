"""Errors of sweeps: a sweep file, an output folder or a cluster the user has to fix."""

from torobo.errors import ToroboError


class SweepError(ToroboError):
    """A sweep that cannot run as asked; the message says why and what to do."""


class SessionFaultError(SweepError):
    """A session whose run ended in a fault (the robot's safe stop): not a result; the message
    says which session, when and why."""


class TaskInterruptedError(SweepError):
    """A task stopped by a signal before it finished: not a result, run it again."""
