"""The schema of the planner table: one row per planner step applied, every signal declared
once with its unit and its getter, then the planner's own diagnostics."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from torobo.controllers.planners.planner import PlannerStep
from torobo.controllers.recording.recorder import Recorder, Signal, Table


class AppliedStep(NamedTuple):
    """A planner step as the loop applied it: in tick `tick` at device time `time` [s]."""

    tick: int
    time: float
    step: PlannerStep


Getter = Callable[[AppliedStep], float | np.ndarray]


def planner_schema(planner_joints: tuple[str, ...]) -> tuple[tuple[Signal, Getter], ...]:
    """The columns of planner.npy before the diagnostics, in order."""
    return (
        (Signal("tick", "1"), lambda a: a.tick),
        (Signal("requested_tick", "1"), lambda a: a.step.requested_tick),
        (Signal("time", "s"), lambda a: a.time),
        (Signal("compute_s", "s"), lambda a: a.step.compute_s),
        (Signal("theta", "rad", planner_joints), lambda a: a.step.theta),
        (
            Signal("theta_bar", "rad", planner_joints),
            lambda a: math.nan if a.step.theta_bar is None else a.step.theta_bar,
        ),
    )


Described = Callable[[], Mapping[str, tuple[str, Sequence[str] | None]]]
"""A planner's `diagnostic_signals`: the unit and the column labels (None: one column) of each
diagnostic, by key."""


class PlannerTable:
    """The planner table of a run, opened at the first step: its diagnostics fix the columns
    after the schema's (one per value; a key that is one of ours gets a `diagnostic.` prefix),
    with the units and labels the planner declares (`diagnostic_signals`), else numbered
    columns of unit `planner diagnostic`.

    Args:
        recorder: the run's recorder.
        planner_joints: the planner joints, planner order.
        described: the planner's `diagnostic_signals`, or None.
    """

    def __init__(
        self,
        recorder: Recorder,
        planner_joints: tuple[str, ...],
        described: Described | None = None,
    ) -> None:
        self._recorder = recorder
        self._schema = planner_schema(planner_joints)
        self._described = described
        self._table: Table | None = None

    def write(self, applied: AppliedStep) -> None:
        """One row for a step; diagnostics of another size than the first step's are left
        NaN."""
        if self._table is None:
            self._open(applied.step.diagnostics)
        assert self._table is not None  # opened by the first step
        row = self._table.row()
        for columns, get in self._columns:
            row[columns] = get(applied)
        places = self._places
        for key, value in applied.step.diagnostics.items():
            place = places.get(key)
            if place is None:
                continue
            where, width = place
            value = np.asanyarray(value)  # what np.size, np.ndim and np.ravel make of it, once
            if value.size == width:
                row[where] = value.ravel() if value.ndim else value

    def _open(self, diagnostics: dict) -> None:
        signals = [s for s, _ in self._schema]
        own = {s.name for s in signals}
        described = self._described() if self._described is not None else {}
        names = {}
        for key, value in diagnostics.items():
            size = np.size(value)
            unit, labels = described.get(key, ("planner diagnostic", None))
            if np.ndim(value) == 0:
                labels = None
            elif labels is None or len(labels) != size:
                labels = tuple(str(i) for i in range(size))
            name = f"diagnostic.{key}" if key in own else key  # never shadow our columns
            names[key] = name
            signals.append(Signal(name, unit, None if labels is None else tuple(labels)))
        self._table = self._recorder.table("planner", signals, block_rows=64)
        self._columns = [(self._table.slices[s.name], get) for s, get in self._schema]
        slices = self._table.slices
        self._places = {}  # each diagnostic's columns in a row and their number
        for key, name in names.items():
            where = slices[name]
            self._places[key] = (where, 1 if isinstance(where, int) else where.stop - where.start)
