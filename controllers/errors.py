"""Typed errors of the controller layer. Messages say what is wrong and what to do.

Inside the running loop these never escape: a fault becomes the loop's safe state
(`loop.py`). They reach the user only from setup (a bad trajectory file, an unknown planner).
"""

from torobo.errors import ToroboError


class ControllerError(ToroboError):
    """Base of every error raised by `torobo.controllers`."""


class PlannerError(ControllerError):
    """A planner that cannot be built or used: unknown name, bad trajectory, wrong shape."""


class ControlSettingError(ControllerError, ValueError):
    """A setting of the control law that cannot work (a negative deadband, an alpha outside
    [0, 1), a safety margin wider than a joint's range, gains for the wrong joints)."""


class RecordingError(ControllerError):
    """A run folder that cannot be recorded into (it holds a run already), or signals that
    cannot be recorded (duplicate columns, a hook's undeclared signal)."""


class NonFiniteTargetError(ControllerError):
    """A joint target the limiter refuses to pass on (non-finite): the loop holds safely.

    Args:
        reason: plain-words description.
        joint: index of the first offending joint (config order), when there is one.
    """

    def __init__(self, reason: str, joint: int | None = None) -> None:
        super().__init__(reason)
        self.joint = joint
        self.excess = None  # the loop attaches the tick's excess torque and raw target
        self.target_raw = None
