"""How much of a run to record: `full` (every signal of every control tick, float64) or
`compact` (every signal at a lower rate in float32, and at the control rate only the columns
that must stay exact).

A compact run folder holds the same `run.json` and `planner.npy` (every planner step, as in a
full one), `decimated.npy` (every signal of every `every`-th tick, float32: the 1 kHz loop at
100 Hz) and `ticks.npy` with only the `control_rate` columns, float64, one row per tick.
Code that reads a signal by name and label (`Run.signal(name, labels=...)`) gets the same
numbers from either level for the columns a compact run keeps at the control rate.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from torobo.controllers.errors import RecordingError
from torobo.controllers.recording.recorder import Signal

LEVELS = ("full", "compact")
ALWAYS = ("time",)
"""Signals a compact run keeps at the control rate whatever it is asked: the rows' time (the
tick number is the row; the other index signals are in the decimated table)."""


@dataclass(frozen=True)
class Recording:
    """A recording level.

    Args:
        level: `full` or `compact`.
        decimated_hz: compact: the rate of the decimated table [Hz] (a whole divisor of the
            control rate).
        control_rate: compact: the signals kept at the control rate where the run records
            them, each with the labels to keep (None: all of its columns), besides `ALWAYS`.
    """

    level: str = "full"
    decimated_hz: float = 100.0
    control_rate: Mapping[str, Sequence[str] | None] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise RecordingError(f"recording level `{self.level}`: use one of {', '.join(LEVELS)}")

    @property
    def compact(self) -> bool:
        return self.level == "compact"

    def every(self, control_rate_hz: float) -> int:
        """Ticks per row of the decimated table.

        Raises:
            RecordingError: a rate that does not divide the control rate.
        """
        every = round(control_rate_hz / self.decimated_hz)
        if every < 1 or abs(every * self.decimated_hz - control_rate_hz) > 1e-6:
            raise RecordingError(
                f"a compact recording at {self.decimated_hz:g} Hz needs a control rate that is "
                f"a whole multiple of it, got {control_rate_hz:g} Hz"
            )
        return every

    def kept(self, signals: Sequence[Signal]) -> list[tuple[Signal, list[int]]]:
        """The control-rate signals of `signals` (in their order) with their columns' indices
        within each signal.

        Raises:
            RecordingError: a label to keep that the signal does not have.
        """
        out = []
        for s in signals:
            if s.name in ALWAYS:
                out.append((s, list(range(len(s.columns)))))
            elif s.name in self.control_rate:
                labels = self.control_rate[s.name]
                if labels is None or s.labels is None:
                    out.append((s, list(range(len(s.columns)))))
                    continue
                missing = [x for x in labels if x not in s.labels]
                if missing:
                    raise RecordingError(f"compact recording: `{s.name}` has no {missing}")
                out.append((s._replace(labels=tuple(labels)), [s.labels.index(x) for x in labels]))
        return out


FULL = Recording()
