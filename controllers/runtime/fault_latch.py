"""How a run stops: a stop request, or the first fault, latched with when it happened (the
run time and the device time) and the traceback of an error, and the robot put into its safe
stop. Failure is a state: this is where the loop turns a reason into that state."""

from __future__ import annotations

import traceback

from torobo.errors import ToroboError
from torobo.hal.robot import LifecycleState, Robot


class FaultLatch:
    """The run's stop request and first fault.

    Args:
        robot: the robot whose safe stop a fault calls.
    """

    def __init__(self, robot: Robot) -> None:
        self._robot = robot
        self.stop_reason: str | None = None  # a stop was requested, why
        self.start(0.0)

    def start(self, device_time: float) -> None:
        """A run begins at `device_time` [s]: no fault yet."""
        self.device_time = device_time  # of the last reading [s]
        self.run_time = 0.0  # control periods since the start, in s
        self.fault_time: float | None = None  # device time of the first fault [s]
        self.traceback: str | None = None  # of the error that ended the run, if one did

    def request_stop(self, reason: str) -> None:
        """Ask for a stop (the first reason stays)."""
        if self.stop_reason is None:
            self.stop_reason = reason

    def keep_traceback(self) -> None:
        """Keep the traceback of the exception being handled, for the run's record."""
        self.traceback = traceback.format_exc()

    def safe_stop(self, reason: str, device_time: float | None = None) -> str:
        """The robot's safe stop for `reason`; returns the reason with when it happened: the
        run time (control periods since the start) and the device time (of the last reading,
        or `device_time`, the time the robot gave its own fault)."""
        device_time = float(self.device_time if device_time is None else device_time)
        if self.fault_time is None:
            self.fault_time = device_time
        reason = (
            f"{reason} (at {self.run_time:.3f} s into the run, device time {device_time:.3f} s)"
        )
        if self._robot.state is LifecycleState.ACTIVE:
            self._robot.raise_fault(reason)
        return reason


def failure(exc: BaseException, where: str) -> str:
    """An exception in plain words: a torobo error's own message (it says what failed and
    what to do, e.g. the controller whose link dropped), any other as an internal error."""
    if isinstance(exc, ToroboError):
        return str(exc)
    return f"internal error in {where}: {type(exc).__name__}: {exc}"
