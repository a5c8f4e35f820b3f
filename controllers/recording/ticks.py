"""What one control tick saw and decided (`Tick`), the hooks that read it, and the schema of
the ticks table: every recorded signal declared once, with its unit and its getter. A new
recorded signal of the tick is one entry in `tick_schema`.

At the `compact` level, the fast path (`TickTable(..., fast=True)`) fills, in the ticks that
no decimated row samples (nine in ten at 100 Hz of a 1 kHz loop), only the control-rate
columns, straight into their row, and copies a sampled row's without a new array; the
reference fills a whole scratch row every tick and picks from it. Both record the same
numbers (tests/controllers/test_recording_ticks.py)."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from torobo.controllers.errors import RecordingError
from torobo.controllers.law.excess_filter import ExcessTorque
from torobo.controllers.planners.planner import PlannerStep
from torobo.controllers.recording.levels import FULL, Recording
from torobo.controllers.recording.recorder import Recorder, Signal
from torobo.hal.robot import Command, JointState

PHASES = {"run": 0, "stop": 1, "fault": 2}
"""Codes of the `phase` column: run (normal control), stop (holding after a stop request),
fault (the robot's own safe hold after a fault; commands are not applied)."""


@dataclass(slots=True)
class Tick:
    """What one tick saw and decided; hooks read it. Arrays in config order unless noted.

    Args:
        index: tick number since the run started.
        period: control periods since the start (skipped periods included).
        phase: `run`, `stop` or `fault` (see PHASES).
        state: the reading.
        excess: the excess torque at each stage.
        theta_bar: the planner output in use [rad], planner order.
        planner_step: the planner step applied in this tick, if one was.
        target_raw: the target law's output [rad].
        target: the safe target [rad].
        command: the command about to be written.
        tick_s, io_s: wall time of the whole tick and of its `read()` and `write()` [s],
            measured after the write (NaN while the hooks run).
    """

    index: int
    period: int
    phase: str
    state: JointState
    excess: ExcessTorque
    theta_bar: np.ndarray
    planner_step: PlannerStep | None
    target_raw: np.ndarray
    target: np.ndarray
    command: Command
    tick_s: float = math.nan
    io_s: float = math.nan


class TickHook(Protocol):
    """Called every tick, after the command is computed and before it is written.

    `signals` declares the extra columns the hook fills (fixed for the run); the call returns
    their values for this tick by signal name (missing ones are recorded as NaN), or None.
    A hook may call `loop.request_stop()`. An exception in a hook faults the run.
    """

    @property
    def signals(self) -> Sequence[Signal]: ...

    def __call__(self, tick: Tick) -> Mapping[str, float | np.ndarray] | None: ...


Getter = Callable[[Tick], float | np.ndarray]


def tick_schema(
    joints: tuple[str, ...], planner_joints: tuple[str, ...], command_unit: str
) -> tuple[tuple[Signal, Getter], ...]:
    """The columns of ticks.npy, in order: each signal (labelled by the joints in config order
    or the planner joints in planner order) with how to get it from a `Tick`."""
    return (
        (Signal("tick", "1"), lambda t: t.index),
        (Signal("period", "1"), lambda t: t.period),
        (Signal("time", "s"), lambda t: t.state.time),
        (Signal("phase", "code: 0 run, 1 stop, 2 fault"), lambda t: PHASES[t.phase]),
        (
            Signal("planner_step", "1 if a planner output was applied in this tick"),
            lambda t: t.planner_step is not None,
        ),
        (Signal("q", "rad", joints), lambda t: t.state.position),
        (Signal("dq", "rad/s", joints), lambda t: t.state.velocity),
        (Signal("tau", "N m", joints), lambda t: t.state.torque),
        (Signal("tau_ext", "N m", joints), lambda t: t.excess.raw),
        (Signal("e", "N m", joints), lambda t: t.excess.thresholded),
        (Signal("e_filtered", "N m", joints), lambda t: t.excess.filtered),
        (Signal("theta_bar", "rad", planner_joints), lambda t: t.theta_bar),
        (Signal("target_raw", "rad", joints), lambda t: t.target_raw),
        (Signal("target", "rad", joints), lambda t: t.target),
        (Signal("command", command_unit, joints), lambda t: t.command.value),
        (Signal("tick_s", "s"), lambda t: t.tick_s),
        (Signal("io_s", "s"), lambda t: t.io_s),
    )


class TickTable:
    """The ticks table of a run: the schema's columns, then every hook's; at the `compact`
    level the decimated table of all of them and the control-rate table of the kept ones
    (`torobo.controllers.recording.levels`).

    Args:
        recorder: the run's recorder.
        schema: the tick's signals with their getters (`tick_schema`).
        hooks: the loop's hooks, whose declared signals follow.
        recording: the level; control_rate_hz: the loop's rate [Hz] (for `compact`).
        fast: the compact level's fast path (same numbers).
    """

    def __init__(
        self,
        recorder: Recorder,
        schema: Sequence[tuple[Signal, Getter]],
        hooks: Sequence[TickHook],
        recording: Recording = FULL,
        control_rate_hz: float = 1000.0,
        *,
        fast: bool = True,
    ) -> None:
        signals = [s for s, _ in schema] + [s for hook in hooks for s in hook.signals]
        self._every = 1
        self._kept: np.ndarray | None = None
        if recording.compact:
            self._every = recording.every(control_rate_hz)
            self._table = recorder.table(
                "decimated", signals, dtype="<f4", rate_hz=control_rate_hz / self._every
            )
            kept = recording.kept(signals)
            self._ticks = recorder.table("ticks", [s for s, _ in kept], rate_hz=control_rate_hz)
            slices = self._table.slices
            self._kept = np.array(
                [_columns(slices[s.name])[i] for s, index in kept for i in index], dtype=np.intp
            )
            if fast:
                self._control, self._control_hooks = self._control_columns(schema, kept)
            else:  # the reference fills a whole row in the ticks no decimated row samples
                self._scratch = np.empty(len(self._table.columns))
        else:
            self._table = recorder.table("ticks", signals, rate_hz=control_rate_hz)
        self._columns = [(self._table.slices[s.name], get) for s, get in schema]
        self._hooks = [(hook, {s.name for s in hook.signals}) for hook in hooks]
        self._fast = fast and self._kept is not None

    def _control_columns(
        self, schema: Sequence[tuple[Signal, Getter]], kept: list[tuple[Signal, list[int]]]
    ) -> tuple[list[tuple[Getter, int | slice, np.ndarray | None]], dict]:
        """Fast: where each control-rate signal goes in a ticks row, with the indices of its
        kept columns within the signal (None: all of them); the schema's with their getters,
        the hooks' by name."""
        getters = {s.name: get for s, get in schema}
        slices = self._ticks.slices
        signals, hooks = [], {}
        for s, index in kept:
            full = index == list(range(len(_columns(self._table.slices[s.name]))))
            where = (slices[s.name], None if full else np.array(index, dtype=np.intp))
            if s.name in getters:
                signals.append((getters[s.name], *where))
            else:
                hooks[s.name] = where
        return signals, hooks

    def write(self, tick: Tick, extras: Sequence[Mapping[str, float | np.ndarray] | None]) -> None:
        """One row: the tick's signals and what each hook returned for it (in hook order).

        Raises:
            RecordingError: a hook returned a signal it did not declare.
        """
        if self._fast and tick.index % self._every != 0:
            self._write_control(tick, extras)
            return
        if self._kept is None or tick.index % self._every == 0:
            row = self._table.row()
        else:
            row = self._scratch
            row.fill(np.nan)
        for columns, get in self._columns:
            row[columns] = get(tick)
        self._check(extras)
        slices = self._table.slices
        for values in extras:
            if values:
                for name, value in values.items():
                    row[slices[name]] = value
        if self._fast:
            assert self._kept is not None  # the fast path records a compact run
            row.take(self._kept, out=self._ticks.row(), mode="clip")  # valid: no buffer
        elif self._kept is not None:
            self._ticks.row()[:] = row[self._kept]

    def _write_control(
        self, tick: Tick, extras: Sequence[Mapping[str, float | np.ndarray] | None]
    ) -> None:
        """Fast, compact, a tick no decimated row samples: its control-rate columns only."""
        row = self._ticks.row()
        for get, where, index in self._control:
            _put(row, where, get(tick), index)
        self._check(extras)
        control = self._control_hooks
        for values in extras:
            if values:
                for name, value in values.items():
                    if name in control:
                        where, index = control[name]
                        _put(row, where, value, index)

    def _check(self, extras: Sequence[Mapping[str, float | np.ndarray] | None]) -> None:
        """Each hook returned only signals it declared (one set comparison per hook).

        Raises:
            RecordingError: a hook returned a signal it did not declare (the first one).
        """
        for (hook, declared), values in zip(self._hooks, extras, strict=True):
            if values and not values.keys() <= declared:
                name = next(n for n in values if n not in declared)
                raise RecordingError(f"hook {hook!r} returned undeclared signal `{name}`")


def _put(row: np.ndarray, where: int | slice, value, index: np.ndarray | None) -> None:
    """`value` (or its columns at `index`) into `row` at `where`, as assigning the whole
    signal and picking those columns would (a scalar fills every column)."""
    if index is None:
        row[where] = value
    else:
        if not isinstance(value, np.ndarray):
            value = np.asarray(value, dtype=float)
        value.take(index, out=row[where], mode="clip")  # valid indices: no buffer


def _columns(where: int | slice) -> list[int]:
    """The column indices of a signal in a table row (`Table.slices` value)."""
    return [where] if isinstance(where, int) else list(range(where.start, where.stop))
