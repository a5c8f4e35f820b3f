"""Progress bars on stderr (rich): how far a long command is, what it measures on the way, and
how long it still takes. Only in a terminal, where they redraw in place: a log file or a pipe
gets the commands' own lines, and no flood of progress lines."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

if TYPE_CHECKING:
    from torobo.controllers.runtime.statistics import LoopStats

STDERR = Console(stderr=True)


def bars(quiet: bool = False, counts: bool = True) -> Progress:
    """A set of bars: description, bar, done/total (`counts`), a free `info` field, elapsed
    and remaining time. Use as a context manager; `quiet` shows nothing."""
    columns = [SpinnerColumn(), TextColumn("{task.description}"), BarColumn(bar_width=20)]
    if counts:
        columns.append(MofNCompleteColumn())
    columns += [
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    ]
    return Progress(*columns, console=STDERR, disable=quiet or not STDERR.is_terminal)


class LoopBar:
    """A control loop's `progress(stats)` callback drawn as a bar of robot time [s], with the
    real-time factor, the median tick and the overrun and planner-miss counts.

    Args:
        progress: the bars to draw in; description: the bar's label; duration: the run's
            robot time [s].
    """

    def __init__(self, progress: Progress, description: str, duration: float) -> None:
        self.progress = progress
        self.task: TaskID = progress.add_task(description, total=duration, info="")

    def __call__(self, s: LoopStats) -> None:
        median = s.tick_s.get("median_s", float("nan")) * 1e6
        info = f"s, {s.realtime_factor:4.1f}x real time, tick {median:4.0f} us"
        if s.overruns:
            info += f", {s.overruns} overruns"
        if s.planner_misses:
            info += f", {s.planner_misses} planner misses"
        self.progress.update(self.task, completed=s.sim_time_s, info=info)

    def finish(self) -> None:
        task = self.progress.tasks[self.task]
        self.progress.update(self.task, completed=task.total)
