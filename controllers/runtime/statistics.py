"""What a run did, nothing hidden: robust statistics of measured durations (shared with the
benchmarks), the tick durations of a run, the loop's statistics and how the run ended."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


def summarize_durations(seconds: np.ndarray | list[float]) -> dict[str, float]:
    """Count, median, p99, min and max of a set of durations in s; empty for no durations."""
    x = np.asarray(seconds, dtype=float)
    if x.size == 0:
        return {}
    return {
        "n": int(x.size),
        "median_s": float(np.median(x)),
        "p99_s": float(np.percentile(x, 99)),
        "min_s": float(x.min()),
        "max_s": float(x.max()),
    }


class TickDurations:
    """Wall time [s] of every tick: whole, without the robot's `read()`/`write()` (the
    stack's own share), and without a planner step run inside the tick (lockstep: the
    control work alone), in arrays that grow by doubling so that a tick never allocates."""

    def __init__(self) -> None:
        self.count = 0
        self._rows = np.zeros((3, 1 << 14))  # whole, stack, control
        self._whole, self._stack, self._control = self._rows

    def add(self, tick_s: float, io_s: float, planner_s: float = 0.0) -> None:
        n = self.count
        if n == self._rows.shape[1]:
            self._rows = np.concatenate([self._rows, np.zeros_like(self._rows)], axis=1)
            self._whole, self._stack, self._control = self._rows
        # three scalar stores: a fraction of a column's assignment from a tuple
        self._whole[n] = tick_s
        self._stack[n] = tick_s - io_s
        self._control[n] = tick_s - planner_s
        self.count = n + 1

    def summaries(self) -> tuple[dict, dict, dict]:
        """`summarize_durations` of the whole ticks, of the stack's share and of the control
        work without the planner step."""
        n = self.count
        whole, stack, control = (summarize_durations(r[:n]) for r in self._rows)
        return whole, stack, control


@dataclass
class LoopStats:
    """What the loop did, nothing hidden. `sim_time_s` is the robot time the run covered
    (periods times the control period). Durations are wall time [s]; `tick_s` is the whole
    tick, `stack_s` the tick without `robot.read()`/`write()` (the stack's own cost),
    `control_s` the tick without a planner step run inside it (lockstep; in real time the
    planner runs in its own thread and `control_s` is `tick_s`); summaries hold median, p99,
    min, max."""

    ticks: int = 0
    periods: int = 0
    overruns: int = 0
    skipped_periods: int = 0
    planner_steps: int = 0
    planner_misses: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    realtime_factor: float = math.nan
    tick_s: dict = field(default_factory=dict)
    stack_s: dict = field(default_factory=dict)
    control_s: dict = field(default_factory=dict)
    planner_s: dict = field(default_factory=dict)
    limiter: dict = field(default_factory=dict)


class RunCounters:
    """What the ticks of a run did so far: ticks run, the index of the last tick's control
    period, the ticks' durations, and the wall time since the run began."""

    def __init__(self) -> None:
        self.n = 0  # ticks run
        self.period = -1  # index of the last tick's control period
        self.durations = TickDurations()
        self.wall0: float | None = None  # wall time the run began [s]

    def start(self) -> None:
        """The run begins now (wall time)."""
        self.wall0 = time.perf_counter()

    def stats(self, period_s: float, clock, schedule, limiter) -> LoopStats:
        """The loop's statistics: these counters with the clock's (overruns, skipped
        periods), the planner schedule's (steps, misses, compute times) and the limiter's
        (ticks it changed a target, per rule), at control period `period_s` [s]."""
        wall = (time.perf_counter() - self.wall0) if self.wall0 is not None else 0.0
        sim = (self.period + 1) * period_s
        tick_s, stack_s, control_s = self.durations.summaries()
        return LoopStats(
            ticks=self.n,
            periods=self.period + 1,
            overruns=clock.overruns,
            skipped_periods=clock.skipped,
            planner_steps=schedule.steps,
            planner_misses=schedule.runner.misses,
            sim_time_s=sim,
            wall_time_s=wall,
            realtime_factor=sim / wall if wall > 0 else math.nan,
            tick_s=tick_s,
            stack_s=stack_s,
            control_s=control_s,
            planner_s=summarize_durations(schedule.compute_s),
            limiter={
                "speed": int(limiter.speed.sum()),
                "tracking": int(limiter.tracking.sum()),
                "range": int(limiter.range.sum()),
            },
        )


@dataclass
class RunResult:
    """How a run ended.

    Args:
        status: `completed`, `interrupted` (stop requested) or `fault`.
        reason: plain words for why it stopped early (None when completed).
        stats: loop statistics.
        folder: the run folder, when recorded.
        fault_time: device time of the fault [s], when there was one.
    """

    status: str
    reason: str | None
    stats: LoopStats
    folder: Path | None
    fault_time: float | None = None

    def summary(self) -> str:
        """A short plain-words report for the user."""
        s = self.stats
        lines = []
        if self.status == "completed":
            lines.append("run completed")
        elif self.status == "interrupted":
            lines.append(f"run stopped: {self.reason}; the posture was held, then the motors off")
        else:
            at = f" at t={self.fault_time:.3f} s" if self.fault_time is not None else ""
            lines.append(
                f"run stopped by a fault{at}: {self.reason}. The robot went to its safe hold."
            )
        lines.append(
            f"  {s.sim_time_s:.3f} s of robot time in {s.wall_time_s:.3f} s wall "
            f"({s.realtime_factor:.1f}x real time), {s.ticks} ticks"
        )
        if s.tick_s:
            lines.append(
                f"  tick: median {_us(s.tick_s['median_s'])}, p99 {_us(s.tick_s['p99_s'])}, "
                f"max {_us(s.tick_s['max_s'])} (stack alone: median "
                f"{_us(s.stack_s['median_s'])}, p99 {_us(s.stack_s['p99_s'])})"
            )
        lines.append(
            f"  overruns {s.overruns} ({s.skipped_periods} periods skipped); planner "
            f"{s.planner_steps} steps, {s.planner_misses} missed deadlines"
            + (f", median {_us(s.planner_s['median_s'])}" if s.planner_s else "")
        )
        changed = {rule: n for rule, n in s.limiter.items() if n}
        if changed:
            lines.append(
                "  limiter changed targets: "
                + ", ".join(f"{rule} {n} times" for rule, n in changed.items())
            )
        if self.folder is not None:
            lines.append(f"  recorded in {self.folder} (ticks.npy, planner.npy, run.json)")
        return "\n".join(lines)


def _us(seconds: float) -> str:
    return f"{seconds * 1e6:.0f} us" if seconds < 1e-3 else f"{seconds * 1e3:.2f} ms"
