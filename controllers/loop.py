"""The fixed-rate control loop: the one place where robot, estimator, planner and controller
meet. One tick reads like the paper:

    state  = robot.read()                                  q, dq, tau        [rad, rad/s, N m]
    excess = estimate(q, dq, tau)                          Eq. ExcessTorque
    theta_bar = planner.step(q[planner joints])            every N ticks (held in between)
    target = fuse(q, theta_bar, excess.filtered)           Eq. target joint angle
    target = limit(target, q)                              range, speed, tracking; NaN: fault
    u      = pid(target, q, dq) + g(q)                     (or the target, in position mode)
    robot.write(u); record(...)

Modes (`clock.py`): lockstep (the simulation advances one period per write and waits for the
planner: deterministic for a seed) and real time (paced to the wall clock or by the device;
the planner runs in a worker thread and a late step leaves the last safe target in place).

Failure is a state: a robot fault, a planner that raises or returns a non-finite target, a
non-finite reading, or any error inside the tick puts the robot into its safe stop
(`Robot.raise_fault`), keeps reading and recording while the robot holds for
`stop_hold_s`, stores the reason and ends the run. A stop request (Ctrl-C, `request_stop()`)
holds the posture under the controller for `stop_hold_s`, then deactivates the motors.
Everything recorded up to that moment stays on disk.

Extension points: `hooks` (called every tick with the `Tick`, before the command is written;
they may return extra named signals to record, e.g. a simulated experimenter's forces or a
simulation's ground truth), `planner_diagnostics` (the last planner step's diagnostics, also
recorded per step in planner.npy), and `request_stop()`.
"""

from __future__ import annotations

import gc
import math
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from torobo.controllers.clock import Clock, Lockstep
from torobo.controllers.durations import summarize_durations
from torobo.controllers.errors import ControllerError, NonFiniteTargetError, RecordingError
from torobo.controllers.fast_control import (
    OUT_E,
    OUT_E_FILTERED,
    OUT_TARGET,
    OUT_TARGET_RAW,
    OUT_TORQUE,
    FastControl,
)
from torobo.controllers.fusion import GainFusion
from torobo.controllers.limiter import SafetyLimiter
from torobo.controllers.pid import Pid
from torobo.controllers.planner import Planner
from torobo.controllers.planner_runner import InlineRunner, PlannerStep, ThreadedRunner
from torobo.controllers.recorder import Recorder, Signal, Table
from torobo.estimators.pipeline import ExcessTorque, ExcessTorquePipeline
from torobo.hal.robot import Command, CommandMode, JointState, LifecycleState, Robot

PHASES = {"run": 0, "stop": 1, "fault": 2}
"""Codes of the `phase` column: run (normal control), stop (holding after a stop request),
fault (the robot's own safe hold after a fault; commands are not applied)."""

REALTIME_SWITCH_INTERVAL_S = 2e-4
"""Python's GIL switch interval during a real-time run (default 5 ms): a planner thread
running Python code then delays a control tick by at most about this much."""


@dataclass
class Controller:
    """The joint-control half of the tick.

    Args:
        fusion: the target law.
        limiter: the safety limiter.
        pid: the joint PID (unused in position mode).
        gravity: gravity torque g(q) [N m] of a position [rad] for the PID's feedforward,
            or None for none.
        mode: TORQUE (the PID's torque is sent) or POSITION (the safe target is sent).
    """

    fusion: GainFusion
    limiter: SafetyLimiter
    pid: Pid
    gravity: Callable[[np.ndarray], np.ndarray] | None = None
    mode: CommandMode = CommandMode.TORQUE


@dataclass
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


class TickHook(Protocol):
    """Called every tick, after the command is computed and before it is written.

    `signals` declares the extra columns the hook fills (fixed for the run); the call returns
    their values for this tick by signal name (missing ones are recorded as NaN), or None.
    A hook may call `loop.request_stop()`. An exception in a hook faults the run.
    """

    signals: Sequence[Signal]

    def __call__(self, tick: Tick) -> Mapping[str, float | np.ndarray] | None: ...


@dataclass
class LoopStats:
    """What the loop did, nothing hidden. `sim_time_s` is the robot time the run covered
    (periods times the control period). Durations are wall time [s]; `tick_s` is the whole
    tick, `stack_s` the tick without `robot.read()`/`write()` (the stack's own cost);
    summaries hold median, p99, min, max."""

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
    planner_s: dict = field(default_factory=dict)
    limiter: dict = field(default_factory=dict)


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


class ControlLoop:
    """Runs robot, estimator, planner and controller at the control rate.

    Args:
        robot: a connected robot (INACTIVE or ACTIVE); the loop activates it and deactivates
            it at the end.
        planner: the planner of the planner joints.
        estimator: the excess-torque pipeline over all joints.
        controller: fusion, limiter, PID.
        period: control period [s].
        planner_every: ticks per planner step.
        planner_indices: config-order index of each planner joint.
        clock: `Lockstep()` (default), `WallClock(period)` or `DeviceClock(period)`; a real-time
            clock runs the planner in a worker thread.
        recorder: where to record the run, or None.
        hooks: per-tick hooks (see TickHook).
        stop_hold_s: how long to hold after a stop request or a fault [s].
        fast: run the control half of the tick through its compiled kernel
            (`fast_control.py`) instead of the reference objects; both compute the same.
    """

    def __init__(
        self,
        robot: Robot,
        planner: Planner,
        estimator: ExcessTorquePipeline,
        controller: Controller,
        *,
        period: float,
        planner_every: int,
        planner_indices: np.ndarray,
        clock: Clock | None = None,
        recorder: Recorder | None = None,
        hooks: Sequence[TickHook] = (),
        stop_hold_s: float = 0.5,
        fast: bool = True,
    ) -> None:
        self.robot = robot
        self.planner = planner
        self.estimator = estimator
        self.controller = controller
        self.period = period
        self.planner_every = planner_every
        self.planner_indices = np.asarray(planner_indices, dtype=np.int64)
        self.clock = clock if clock is not None else Lockstep()
        self.recorder = recorder
        self.hooks = tuple(hooks)
        self.stop_hold_s = stop_hold_s
        self.fast = fast
        self._fast: FastControl | None = None
        self.planner_diagnostics: dict = {}
        self.theta_bar: np.ndarray | None = None
        self._stop_reason: str | None = None
        self._ran = False
        self._ticks: Table | None = None
        self._planner_table: Table | None = None

    # -- public ----------------------------------------------------------------------------
    @property
    def planner_runner(self):
        """How the planner runs in this run (`InlineRunner` in lockstep, `ThreadedRunner` in
        real time); set when the run starts."""
        return self._runner

    def request_stop(self, reason: str = "stop requested") -> None:
        """Ask the loop to hold and stop at the next tick (thread-safe; from hooks too)."""
        if self._stop_reason is None:
            self._stop_reason = reason

    def run(
        self,
        duration_s: float,
        progress: Callable[[LoopStats], None] | None = None,
        progress_every_s: float = 0.5,
    ) -> RunResult:
        """Run for `duration_s` [s] of control periods (robot time), then deactivate.

        `progress(stats)` is called about every `progress_every_s` of wall time. Ctrl-C
        (SIGINT) requests a stop; a second Ctrl-C deactivates at once.
        """
        if self._ran:
            raise ControllerError("a ControlLoop runs once; build a new one for the next run")
        self._ran = True
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ControllerError(f"run duration {duration_s} s: must be a positive time")
        periods = max(1, round(duration_s / self.period))
        self._prepare()
        status, reason, fault_time = "completed", None, None
        restore = _catch_sigint(self.request_stop)
        switch = sys.getswitchinterval()
        if self.clock.realtime:  # let the control thread take the GIL back from the planner soon
            sys.setswitchinterval(REALTIME_SWITCH_INTERVAL_S)
            gc.collect()
            gc.freeze()  # objects alive now never slow a collection during the run
        try:
            fault = self._run_phase("run", periods, progress, progress_every_s)
            if fault is None and self._stop_reason is not None:
                status, reason = "interrupted", self._stop_reason
                fault = self._run_phase("stop", self._hold_periods(), progress, progress_every_s)
                if fault is not None:  # the hold after the stop failed: a fault after all
                    fault = f"while holding after the stop ({reason}): {fault}"
            if fault is not None:
                status, reason, fault_time = "fault", fault, self._fault_time
                self._run_phase("fault", self._hold_periods(), progress, progress_every_s)
        except KeyboardInterrupt:  # second Ctrl-C: stop holding, deactivate now
            if status == "completed":
                status, reason = "interrupted", "stopped by the user (Ctrl-C twice)"
        except Exception as exc:  # outside the tick's own guard, e.g. the progress callback
            self._traceback = traceback.format_exc()
            status = "fault"
            reason = f"internal error in the control loop: {type(exc).__name__}: {exc}"
            self._safe_stop(reason)
            fault_time = self._fault_time
        finally:
            restore()
            sys.setswitchinterval(switch)
            if self.clock.realtime:
                gc.unfreeze()
            self._runner.close()
            if (
                self.robot.state is LifecycleState.ACTIVE
                or self.robot.state is LifecycleState.FAULT
            ):
                self.robot.deactivate()
            stats = self.stats()
            if self.recorder is not None:
                self.recorder.close(
                    status=status,
                    reason=reason,
                    fault_time=fault_time,
                    stats=stats.__dict__,
                    traceback=self._traceback,
                )
                if self.recorder.error and status != "fault":
                    status, reason = "fault", f"recording failed: {self.recorder.error}"
        folder = self.recorder.folder if self.recorder is not None else None
        return RunResult(status, reason, stats, folder, fault_time)

    def stats(self) -> LoopStats:
        """Statistics so far."""
        n = self._n
        tick, stack = self._tick_s[:n], self._stack_s[:n]
        planner = np.asarray(self._planner_s)
        wall = (time.perf_counter() - self._wall0) if self._wall0 is not None else 0.0
        sim = (self._period + 1) * self.period
        limiter = self.controller.limiter.stats
        return LoopStats(
            ticks=n,
            periods=self._period + 1,
            overruns=self.clock.overruns,
            skipped_periods=self.clock.skipped,
            planner_steps=self._planner_steps,
            planner_misses=self._runner.misses,
            sim_time_s=sim,
            wall_time_s=wall,
            realtime_factor=sim / wall if wall > 0 else math.nan,
            tick_s=summarize_durations(tick),
            stack_s=summarize_durations(stack),
            planner_s=summarize_durations(planner),
            limiter={
                "speed": int(limiter.speed.sum()),
                "tracking": int(limiter.tracking.sum()),
                "range": int(limiter.range.sum()),
            },
        )

    # -- setup -----------------------------------------------------------------------------
    def _prepare(self) -> None:
        robot = self.robot
        if robot.state is LifecycleState.INACTIVE:
            robot.activate()
        state = robot.read()
        q = np.array(state.position, dtype=float)
        theta = q[self.planner_indices]
        self.estimator.reset()
        ctl = self.controller
        ctl.pid.reset()
        ctl.limiter.reset(q)
        if self.fast:
            feedforward = ctl.gravity is not None and ctl.mode is CommandMode.TORQUE
            self._fast = FastControl(
                self.estimator.excess_filter, ctl.fusion, ctl.limiter, ctl.pid, feedforward
            )
            self._fast.reset(q)
        self.planner.reset(theta.copy())
        self.theta_bar = theta.copy()
        self._hold_target = q.copy()
        self._runner = (
            ThreadedRunner(self.planner) if self.clock.realtime else InlineRunner(self.planner)
        )
        self._next_plan = 0
        self._planner_steps = 0
        self._planner_s: list[float] = []
        self._n = 0
        self._period = -1
        self._tick_s = np.zeros(1 << 14)
        self._stack_s = np.zeros(1 << 14)
        self._last_time = float(state.time)
        self._wall0: float | None = None
        self._fault_time: float | None = None
        self._traceback: str | None = None
        self._open_ticks_table()
        self.clock.start()
        self._wall0 = time.perf_counter()

    def _open_ticks_table(self) -> None:
        if self.recorder is None:
            return
        names = self.robot.joint_names
        planner_names = tuple(names[i] for i in self.planner_indices)
        command_unit = "N m" if self.controller.mode is CommandMode.TORQUE else "rad"
        signals = [
            Signal("tick", "1"),
            Signal("period", "1"),
            Signal("time", "s"),
            Signal("phase", "code: 0 run, 1 stop, 2 fault"),
            Signal("planner_step", "1 if a planner output was applied in this tick"),
            Signal("q", "rad", names),
            Signal("dq", "rad/s", names),
            Signal("tau", "N m", names),
            Signal("tau_ext", "N m", names),
            Signal("e", "N m", names),
            Signal("e_filtered", "N m", names),
            Signal("theta_bar", "rad", planner_names),
            Signal("target_raw", "rad", names),
            Signal("target", "rad", names),
            Signal("command", command_unit, names),
            Signal("tick_s", "s"),
            Signal("io_s", "s"),
        ]
        for hook in self.hooks:
            signals += list(hook.signals)
        self._hook_signals = [{s.name for s in hook.signals} for hook in self.hooks]
        self._ticks = self.recorder.table("ticks", signals)
        sl = self._ticks.slices
        self._slices = tuple(
            sl[s]
            for s in (
                "tick",
                "period",
                "time",
                "phase",
                "planner_step",
                "q",
                "dq",
                "tau",
                "tau_ext",
                "e",
                "e_filtered",
                "theta_bar",
                "target_raw",
                "target",
                "command",
                "tick_s",
                "io_s",
            )
        )

    def _hold_periods(self) -> int:
        return round(self.stop_hold_s / self.period)

    # -- the loop --------------------------------------------------------------------------
    def _run_phase(
        self,
        phase: str,
        periods: int,
        progress: Callable[[LoopStats], None] | None,
        progress_every_s: float,
    ) -> str | None:
        """Tick until `periods` more control periods have passed, a stop is requested (run
        phase) or a fault happens. Returns the fault's reason, or None."""
        end = self._period + periods
        next_progress = time.perf_counter() + progress_every_s
        if phase == "stop":
            self._hold_target = np.array(self.robot.read().position, dtype=float)
        while self._period < end:
            if phase == "run" and self._stop_reason is not None:
                return None
            try:
                fault = self._tick(phase)
            except Exception as exc:  # failure is a state: anything in the tick stops safely
                if phase == "fault":
                    return None  # the robot is already in its safe hold; stop observing it
                self._traceback = traceback.format_exc()
                fault = f"internal error in the control tick: {type(exc).__name__}: {exc}"
                self._safe_stop(fault)
            if fault is not None and phase != "fault":
                return fault
            if progress is not None and time.perf_counter() >= next_progress:
                progress(self.stats())
                next_progress += progress_every_s
            if self.recorder is not None and self.recorder.error and phase != "fault":
                reason = f"recording failed: {self.recorder.error}"
                self._safe_stop(reason)
                return reason
        return None

    def _tick(self, phase: str) -> str | None:
        """One control tick; returns a fault reason (the robot is then in its safe stop)."""
        robot = self.robot
        self.clock.wait()
        t0 = time.perf_counter()
        state = robot.read()
        t_read = time.perf_counter()
        period = self.clock.period_index(state.time)
        q = state.position
        raw = self.estimator.estimator.update(q, state.velocity, state.torque)
        step = self._plan(period, q, float(state.time)) if phase == "run" else None
        fault = step.error if step is not None else None
        try:
            excess, target_raw, target, command = self._control(phase, state, raw)
            if not math.isfinite(command.value.sum()):  # e.g. a NaN velocity in the PID
                raise NonFiniteTargetError(f"the {command.mode.value} command is not finite")
        except NonFiniteTargetError as exc:
            fault = fault or self._explain(exc, state, raw)
            if exc.excess is None:
                exc.excess, exc.target_raw = excess, target_raw
            excess, target_raw, target = exc.excess, exc.target_raw, np.array(q, dtype=float)
            command = Command(CommandMode.POSITION, target)
        tick = Tick(
            self._n,
            period,
            phase,
            state,
            excess,
            self.theta_bar,
            step,
            target_raw,
            target,
            command,
        )
        extras = [(hook, hook(tick)) for hook in self.hooks]
        if fault is not None:
            self._safe_stop(fault)
        t_write = time.perf_counter()
        robot.write(command)
        t_end = time.perf_counter()
        if fault is None and phase != "fault" and robot.fault is not None:
            fault = f"the robot reported a fault: {robot.fault.reason}"
            self._fault_time = robot.fault.time
        io = (t_read - t0) + (t_end - t_write)
        if self._ticks is not None:
            self._record(tick, extras, t_end - t0, io)
        self._count(t_end - t0, io, float(state.time), period)
        return fault

    def _control(self, phase: str, state: JointState, raw: np.ndarray):
        """Threshold and filter the estimate, fuse, limit, control: (excess, target_raw,
        target, command). In the stop phase the hold target replaces the target law; in the
        fault phase the command is a position hold that the faulted robot drops. Raises
        NonFiniteTargetError (carrying `excess` and `target_raw`)."""
        ctl = self.controller
        q, dq = state.position, state.velocity
        torque = ctl.mode is CommandMode.TORQUE and phase != "fault"
        gravity = ctl.gravity(q) if torque and ctl.gravity is not None else None
        hold = None if phase == "run" else self._hold_target
        if self._fast is not None:
            try:
                out = self._fast.step(raw, q, dq, self.theta_bar, gravity, not torque, hold)
            except NonFiniteTargetError as exc:
                out = self._fast.out.copy()
                exc.excess = ExcessTorque(raw, out[OUT_E], out[OUT_E_FILTERED])
                exc.target_raw = out[OUT_TARGET_RAW]
                raise
            out = out.copy()
            excess = ExcessTorque(raw, out[OUT_E], out[OUT_E_FILTERED])
            target_raw, target, u = out[OUT_TARGET_RAW], out[OUT_TARGET], out[OUT_TORQUE]
        else:  # the reference path: one object per equation
            excess = ExcessTorque(raw, *self.estimator.excess_filter.update(raw))
            if hold is None:
                target_raw = ctl.fusion.target(q, self.theta_bar, excess.filtered)
            else:
                target_raw = hold
            try:
                target = ctl.limiter.limit(target_raw, q)
            except NonFiniteTargetError as exc:
                exc.excess, exc.target_raw = excess, target_raw
                raise
            u = ctl.pid.update(target, q, dq, gravity) if torque else None
        if torque:
            return excess, target_raw, target, Command(CommandMode.TORQUE, u)
        return excess, target_raw, target, Command(CommandMode.POSITION, target)

    def _plan(self, period: int, q: np.ndarray, t: float) -> PlannerStep | None:
        """Ask for a planner step when one is due; apply the step that finished, if any."""
        if period >= self._next_plan:
            self._runner.request(q[self.planner_indices].copy(), self._n)
            self._next_plan = (period // self.planner_every + 1) * self.planner_every
        step = self._runner.poll()
        if step is None:
            return None
        if step.error is None:
            self.theta_bar = step.theta_bar
            self.planner_diagnostics = step.diagnostics
        self._planner_steps += 1
        self._planner_s.append(step.compute_s)
        if self.recorder is not None:
            self._record_planner(step, t)
        return step

    def _explain(self, exc: NonFiniteTargetError, state: JointState, raw: np.ndarray) -> str:
        """Say which input made a target or command non-finite."""
        names = self.robot.joint_names
        j = exc.joint
        for what, values in (
            ("position", state.position),
            ("velocity", state.velocity),
            ("torque", state.torque),
            ("excess-torque estimate", raw),
        ):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                return f"the robot reported a non-finite {what} for {names[bad[0]]}"
        if j is not None and j in self.planner_indices:
            return f"the target of {names[j]} is not finite (planner output {self.theta_bar})"
        return str(exc)

    def _safe_stop(self, reason: str) -> None:
        if self._fault_time is None:
            self._fault_time = float(self._last_time)
        if self.robot.state is LifecycleState.ACTIVE:
            self.robot.raise_fault(reason)

    # -- bookkeeping -----------------------------------------------------------------------
    def _record(self, tick: Tick, extras, tick_s: float, io_s: float) -> None:
        row = self._ticks.row()
        (
            s_tick,
            s_period,
            s_time,
            s_phase,
            s_step,
            s_q,
            s_dq,
            s_tau,
            s_ext,
            s_e,
            s_ef,
            s_tb,
            s_tr,
            s_t,
            s_cmd,
            s_ticks,
            s_io,
        ) = self._slices
        state, excess = tick.state, tick.excess
        row[s_tick] = tick.index
        row[s_period] = tick.period
        row[s_time] = state.time
        row[s_phase] = PHASES[tick.phase]
        row[s_step] = tick.planner_step is not None
        row[s_q] = state.position
        row[s_dq] = state.velocity
        row[s_tau] = state.torque
        row[s_ext] = excess.raw
        row[s_e] = excess.thresholded
        row[s_ef] = excess.filtered
        row[s_tb] = tick.theta_bar
        row[s_tr] = tick.target_raw
        row[s_t] = tick.target
        row[s_cmd] = tick.command.value
        row[s_ticks] = tick_s
        row[s_io] = io_s
        for (hook, values), declared in zip(extras, self._hook_signals, strict=True):
            if values:
                for name, value in values.items():
                    if name not in declared:
                        raise RecordingError(f"hook {hook!r} returned undeclared signal `{name}`")
                    row[self._ticks.slices[name]] = value

    def _record_planner(self, step: PlannerStep, t: float) -> None:
        if self._planner_table is None:
            names = self.robot.joint_names
            planner_names = tuple(names[i] for i in self.planner_indices)
            signals = [
                Signal("tick", "1"),
                Signal("requested_tick", "1"),
                Signal("time", "s"),
                Signal("compute_s", "s"),
                Signal("theta", "rad", planner_names),
                Signal("theta_bar", "rad", planner_names),
            ]
            own = {s.name for s in signals}
            self._diagnostic_names = {}
            for key, value in step.diagnostics.items():
                size = np.size(value)
                labels = None if np.ndim(value) == 0 else tuple(str(i) for i in range(size))
                name = f"diagnostic.{key}" if key in own else key  # never shadow our columns
                self._diagnostic_names[key] = name
                signals.append(Signal(name, "planner diagnostic", labels))
            self._planner_table = self.recorder.table("planner", signals, block_rows=64)
        table = self._planner_table
        row, sl = table.row(), table.slices
        row[sl["tick"]] = self._n
        row[sl["requested_tick"]] = step.requested_tick
        row[sl["time"]] = t
        row[sl["compute_s"]] = step.compute_s
        row[sl["theta"]] = step.theta
        if step.theta_bar is not None:
            row[sl["theta_bar"]] = step.theta_bar
        for key, value in step.diagnostics.items():
            name = self._diagnostic_names.get(key)
            if name is not None and np.size(value) == np.size(row[sl[name]]):
                row[sl[name]] = np.ravel(value) if np.ndim(value) else value

    def _count(self, tick_s: float, io_s: float, t: float, period: int) -> None:
        n = self._n
        if n == len(self._tick_s):
            self._tick_s = np.concatenate([self._tick_s, np.zeros(n)])
            self._stack_s = np.concatenate([self._stack_s, np.zeros(n)])
        self._tick_s[n] = tick_s
        self._stack_s[n] = tick_s - io_s
        self._n = n + 1
        self._last_time = t
        self._period = period


def _catch_sigint(request_stop: Callable[[str], None]) -> Callable[[], None]:
    """While the loop runs (main thread only): the first Ctrl-C requests a stop, a second one
    raises KeyboardInterrupt. Returns the function that restores the previous handler."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.getsignal(signal.SIGINT)
    pressed = []

    def handler(signum, frame):
        if pressed:
            raise KeyboardInterrupt
        pressed.append(True)
        request_stop("stopped by the user (Ctrl-C)")

    signal.signal(signal.SIGINT, handler)
    return lambda: signal.signal(signal.SIGINT, previous)
