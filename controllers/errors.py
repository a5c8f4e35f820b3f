"""Typed errors of the controller layer. Messages say what is wrong and what to do.

Inside the running loop these never escape: a fault becomes the loop's safe state
(`runtime/loop.py`). They reach the user only from setup (a bad trajectory file, an unknown
planner).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from torobo.errors import ToroboError

if TYPE_CHECKING:
    import numpy as np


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
    """A joint target or command that is not finite: the loop holds safely.

    Args:
        reason: plain-words description.
        joint: index of the first offending joint (config order), when there is one.
        excess: the tick's excess torque at each stage (the law's `ExcessTorque`), when the
            control law got that far.
        target_raw: the tick's raw target [rad, config order], likewise.
    """

    def __init__(
        self,
        reason: str,
        joint: int | None = None,
        excess: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
        target_raw: np.ndarray | None = None,
    ) -> None:
        super().__init__(reason)
        self.joint = joint
        self.excess = excess
        self.target_raw = target_raw
