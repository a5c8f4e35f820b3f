"""Errors of the interaction experiments: settings or inputs the user has to fix."""

from torobo.errors import ToroboError


class InteractionError(ToroboError):
    """A session, schedule or experiment that cannot run as asked; the message says why."""
