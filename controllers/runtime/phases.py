"""The phases of a run, tick after tick: run, then hold after a stop request (stop), or hold
safely after a fault (fault); and the end of the run, which must not fail to record how it
ended: the planner's worker stopped and the motors switched off."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from torobo.controllers.recording.recorder import Recorder
from torobo.controllers.runtime.control_tick import ControlTick
from torobo.controllers.runtime.fault_latch import FaultLatch, failure
from torobo.controllers.runtime.statistics import LoopStats
from torobo.hal.robot import LifecycleState, Robot

Progress = Callable[[LoopStats], None]


class RunPhases:
    """Ticks a run through its phases.

    Args:
        robot: the active robot.
        tick: one control tick.
        latch: the run's stop and fault record.
        recorder: the run's recorder (a recording error stops the run), or None.
        hold_periods: control periods to hold after a stop request or a fault.
    """

    def __init__(
        self,
        robot: Robot,
        tick: ControlTick,
        latch: FaultLatch,
        recorder: Recorder | None,
        hold_periods: int,
    ) -> None:
        self._robot = robot
        self._tick = tick
        self._latch = latch
        self._recorder = recorder
        self._hold_periods = hold_periods

    def run(
        self,
        periods: int,
        progress: Progress | None,
        progress_every_s: float,
    ) -> tuple[str, str | None, float | None]:
        """Run, then hold after a stop request, or hold safely after a fault: the run's
        (status, reason, fault time)."""
        status, reason, fault_time = "completed", None, None
        try:
            fault = self._phase("run", periods, progress, progress_every_s)
            if fault is None and self._latch.stop_reason is not None:
                status, reason = "interrupted", self._latch.stop_reason
                fault = self._phase("stop", self._hold_periods, progress, progress_every_s)
                if fault is not None:  # the hold after the stop failed: a fault after all
                    fault = f"while holding after the stop ({reason}): {fault}"
            if fault is not None:
                status, reason, fault_time = "fault", fault, self._latch.fault_time
                self._phase("fault", self._hold_periods, progress, progress_every_s)
        except KeyboardInterrupt:  # second Ctrl-C: stop holding, deactivate now
            if status == "completed":
                status, reason = "interrupted", "stopped by the user (Ctrl-C twice)"
        except Exception as exc:  # outside the tick's own guard, e.g. the progress callback
            self._latch.keep_traceback()
            status = "fault"
            reason = self._latch.safe_stop(failure(exc, "the control loop"))
            fault_time = self._latch.fault_time
        return status, reason, fault_time

    def _phase(
        self,
        phase: str,
        periods: int,
        progress: Progress | None,
        progress_every_s: float,
    ) -> str | None:
        """Tick until `periods` more control periods have passed, a stop is requested (run
        phase) or a fault happens. Returns the fault's reason, or None."""
        end = self._tick.counters.period + periods
        next_progress = time.perf_counter() + progress_every_s
        if phase == "stop":
            self._tick.hold_target = np.array(self._robot.read().position, dtype=float)
        while self._tick.counters.period < end:
            if phase == "run" and self._latch.stop_reason is not None:
                return None
            try:
                fault = self._tick(phase)
            except Exception as exc:  # failure is a state: anything in the tick stops safely
                if phase == "fault":
                    return None  # the robot is already in its safe hold; stop observing it
                self._latch.keep_traceback()
                fault = self._latch.safe_stop(failure(exc, "the control tick"))
            if fault is not None and phase != "fault":
                return fault
            if progress is not None and time.perf_counter() >= next_progress:
                progress(self._tick.stats())
                next_progress += progress_every_s
            if self._recorder is not None and self._recorder.error and phase != "fault":
                return self._latch.safe_stop(f"recording failed: {self._recorder.error}")
        return None

    def release(self) -> str | None:
        """Stop the planner's worker and the motors at the end of the run; what failed, in
        plain words (None: both did). A failure here (a link that dropped, a robot that
        does not deactivate) must not keep the run's status from being recorded."""
        failed = []
        steps = (
            ("stopping the planner", self._tick.schedule.runner.close),
            ("deactivating the robot", self._deactivate),
        )
        for what, step in steps:
            try:
                step()
            except Exception as exc:
                failed.append(f"{what} at the end of the run failed: {failure(exc, what)}")
        return "; ".join(failed) or None

    def _deactivate(self) -> None:
        """Switch the motors off; a robot that cannot is put into its safe stop instead."""
        if self._robot.state in (LifecycleState.ACTIVE, LifecycleState.FAULT):
            try:
                self._robot.deactivate()
            except Exception as exc:
                self._robot.raise_fault(f"deactivating failed: {failure(exc, 'deactivate')}")
                raise
