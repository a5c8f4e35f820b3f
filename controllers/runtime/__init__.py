"""The fixed-rate control loop and what runs it: the clocks that pace it, the planner's
runners and schedule, the process settings of a run, and its statistics. The loop
(`loop.py`) is built from one tick (`control_tick.py`), the phases of a run (`phases.py`),
its stop and fault record (`fault_latch.py`) and a benchmark's timing (`instrumentation.py`)."""

from torobo.controllers.runtime.clock import Clock, DeviceClock, Lockstep, WallClock
from torobo.controllers.runtime.loop import ControlLoop
from torobo.controllers.runtime.planner_runner import (
    InlineRunner,
    PlannerSchedule,
    Runner,
    ThreadedRunner,
)
from torobo.controllers.runtime.statistics import LoopStats, RunResult, summarize_durations

__all__ = [
    "Clock",
    "ControlLoop",
    "DeviceClock",
    "InlineRunner",
    "Lockstep",
    "LoopStats",
    "PlannerSchedule",
    "RunResult",
    "Runner",
    "ThreadedRunner",
    "WallClock",
    "summarize_durations",
]
