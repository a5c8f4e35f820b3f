"""The fixed-rate control loop: the one place where robot, estimator, planner and control law
meet. One tick reads like the paper:

    state  = robot.read()                                  q, dq, tau        [rad, rad/s, N m]
    raw    = estimate(q, dq, tau)                          Eq. ExcessTorque, first line
    theta_bar = planner.step(q[planner joints])            every N ticks; the reference goes
                                                           there (held, or along a cubic)
    excess, target, u = law.step(raw, q, dq, theta_bar)    deadband and time filter, target
                                                           law, limiter (NaN: fault), PID with
                                                           the assist and g(q) (+ M(q) a)
    robot.write(u); record(...)                            (the target, in position mode)

Modes (`clock.py`): lockstep (the simulation advances one period per write and waits for the
planner: deterministic for a seed) and real time (paced to the wall clock or by the device;
the planner runs in a worker thread and a late step leaves the last safe target in place).

Failure is a state: a robot fault, a planner that raises or returns a non-finite target, a
non-finite reading, a watchdog (`watchdog.py`: a joint chattering at its torque limit, a joint
too fast for too long, a real-time loop that overruns too often), or any error inside the tick
puts the robot into its safe stop (`Robot.raise_fault`), keeps reading and recording while the
robot holds for `stop_hold_s`, stores the reason (with the run time and the device time it
happened at) and ends the run. A stop request (Ctrl-C, `request_stop()`) holds the posture
under the controller for `stop_hold_s`, then deactivates the motors.
Everything recorded up to that moment stays on disk.

Extension points: `hooks` (called every tick with the `Tick`, before the command is written;
they may return extra named signals to record, e.g. a simulated experimenter's forces or a
simulation's ground truth), `planner_diagnostics` (the last planner step's diagnostics, also
recorded per step in planner.npy), and `request_stop()`.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable, Sequence

import numpy as np

from torobo.controllers.errors import ControllerError, NonFiniteTargetError
from torobo.controllers.law import ControlLaw, FastLaw, LawOutput, LawParams, ReferenceLaw
from torobo.controllers.law.feedforward import ModelFeedforward
from torobo.controllers.planners.planner import Planner, PlannerStep
from torobo.controllers.recording.levels import FULL, Recording
from torobo.controllers.recording.planner_steps import AppliedStep, PlannerTable
from torobo.controllers.recording.recorder import Recorder
from torobo.controllers.recording.ticks import Tick, TickHook, TickTable, tick_schema
from torobo.controllers.runtime.clock import Clock, Lockstep
from torobo.controllers.runtime.planner_runner import (
    InlineRunner,
    PlannerSchedule,
    Runner,
    ThreadedRunner,
)
from torobo.controllers.runtime.process import run_settings
from torobo.controllers.runtime.reference import Interpolation, PlannerReference
from torobo.controllers.runtime.statistics import (
    LoopStats,
    RunResult,
    TickDurations,
    summarize_durations,
)
from torobo.controllers.runtime.watchdog import Watchdog, WatchdogLimits
from torobo.errors import ToroboError
from torobo.estimators.estimator import ExcessTorqueEstimator
from torobo.hal.robot import Command, CommandMode, JointState, LifecycleState, Robot


class ControlLoop:
    """Runs robot, estimator, planner and control law at the control rate.

    Args:
        robot: a connected robot (INACTIVE or ACTIVE); the loop activates it and deactivates
            it at the end.
        planner: the planner of the planner joints.
        estimator: the excess-torque estimator over all joints.
        law: the control law's parameters (the control period and the planner joints too).
        planner_every: ticks per planner step.
        watchdog: the bounds of the loop's watchdogs (chatter at the torque limits, speed
            beyond the velocity limits, overruns); the torque limits are the law's.
        mode: TORQUE (the PID's torque is sent) or POSITION (the safe target is sent).
        feedforward: the model torque the PID feeds forward (gravity, and the reference's
            inertia), or None for none.
        interpolation: how the planner reference moves between planner steps (`hold` or
            `cubic`, `PlannerReference`).
        clock: `Lockstep()` (default), `WallClock(period)` or `DeviceClock(period)`; a real-time
            clock runs the planner in a worker thread.
        recorder: where to record the run, or None; recording: how much of it (`full` or
            `compact`, `torobo.controllers.recording.levels`).
        hooks: per-tick hooks (see TickHook).
        stop_hold_s: how long to hold after a stop request or a fault [s].
        fast: run the control law through its compiled kernel (`FastLaw`) instead of the
            reference classes (`ReferenceLaw`), and the planner reference and the tick
            recording through their fast paths; both compute and record the same.
    """

    def __init__(
        self,
        robot: Robot,
        planner: Planner,
        estimator: ExcessTorqueEstimator,
        law: LawParams,
        *,
        planner_every: int,
        watchdog: WatchdogLimits,
        mode: CommandMode = CommandMode.TORQUE,
        feedforward: ModelFeedforward | None = None,
        interpolation: Interpolation = "hold",
        clock: Clock | None = None,
        recorder: Recorder | None = None,
        recording: Recording = FULL,
        hooks: Sequence[TickHook] = (),
        stop_hold_s: float = 0.5,
        fast: bool = True,
    ) -> None:
        self.robot = robot
        self.planner = planner
        self.estimator = estimator
        self.params = law
        self.period = law.dt
        self.planner_every = planner_every
        self.watchdog_limits = watchdog
        self.planner_indices = law.planner_indices
        self.mode = mode
        self.feedforward = feedforward
        # the reference keeps a tenth below the limiter's speed bound: the target adds the
        # excess-torque term to it
        self.reference = PlannerReference(
            interpolation,
            planner_every,
            law.dt,
            0.9 * law.max_speed[law.planner_indices],
            fast=fast,
        )
        self.clock = clock if clock is not None else Lockstep()
        self.recorder = recorder
        self.recording = recording
        self.hooks = tuple(hooks)
        self.stop_hold_s = stop_hold_s
        self.fast = fast
        self.law: ControlLaw | None = None
        self.planner_diagnostics: dict = {}
        self.theta_bar: np.ndarray | None = None
        self._stop_reason: str | None = None
        self._ran = False
        self._ticks: TickTable | None = None
        self._planner_table: PlannerTable | None = None
        self._wrap: Callable[[Callable, str], Callable] | None = None

    # -- public ----------------------------------------------------------------------------
    @property
    def planner_runner(self) -> Runner:
        """How the planner runs in this run (`InlineRunner` in lockstep, `ThreadedRunner` in
        real time); set when the run starts."""
        return self._schedule.runner

    def instrument(self, wrap: Callable[[Callable, str], Callable]) -> None:
        """Time the tick's parts: `wrap(fn, part)` returns `fn` timed as `part` (a
        benchmark's clock, `torobo bench session`). Applied when the run starts, to what it
        builds: `estimator`, `law_and_reference` (the law, the planner reference, the
        feedforward, the watchdog), `recording`, `hooks`, `planner_step`."""
        self._wrap = wrap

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
        (SIGINT) or SIGTERM requests a stop; a second one deactivates at once.
        """
        if self._ran:
            raise ControllerError("a ControlLoop runs once; build a new one for the next run")
        self._ran = True
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ControllerError(f"run duration {duration_s} s: must be a positive time")
        periods = max(1, round(duration_s / self.period))
        try:
            self._prepare()
        except BaseException as exc:
            if self.recorder is not None:
                self.recorder.close(
                    status="fault", reason=f"the run could not start: {_failure(exc, 'the setup')}"
                )
            raise
        status, reason, fault_time = "fault", "the control loop ended before its run did", None
        try:
            with run_settings(self.clock.realtime, self.request_stop):
                self.clock.start()  # after run_settings' garbage collection, not before it
                self._wall0 = time.perf_counter()
                status, reason, fault_time = self._run_phases(periods, progress, progress_every_s)
        except KeyboardInterrupt:  # outside the phases (they catch their own): recorded, raised
            status, reason = "interrupted", "stopped by the user (Ctrl-C)"
            raise
        except BaseException as exc:  # recorded below, then raised to the caller
            self._traceback = traceback.format_exc()
            reason = f"the control loop ended early: {_failure(exc, 'the control loop')}"
            raise
        finally:
            failed = self._release()
            if failed is not None:
                reason = failed if status != "fault" else f"{reason}; then {failed}"
                status = "fault"
                fault_time = fault_time if fault_time is not None else self._last_time
            stats = self.stats()
            if self.recorder is not None:
                self.recorder.close(
                    status=status,
                    reason=reason,
                    fault_time=fault_time,
                    stats=stats.__dict__,
                    traceback=self._traceback,
                )
        if self.recorder is not None and self.recorder.error and status != "fault":
            status, reason = "fault", f"recording failed: {self.recorder.error}"
        folder = self.recorder.folder if self.recorder is not None else None
        return RunResult(status, reason, stats, folder, fault_time)

    def stats(self) -> LoopStats:
        """Statistics so far."""
        wall = (time.perf_counter() - self._wall0) if self._wall0 is not None else 0.0
        sim = (self._period + 1) * self.period
        tick_s, stack_s, control_s = self._durations.summaries()
        limiter = self.law.stats
        return LoopStats(
            ticks=self._n,
            periods=self._period + 1,
            overruns=self.clock.overruns,
            skipped_periods=self.clock.skipped,
            planner_steps=self._schedule.steps,
            planner_misses=self._schedule.runner.misses,
            sim_time_s=sim,
            wall_time_s=wall,
            realtime_factor=sim / wall if wall > 0 else math.nan,
            tick_s=tick_s,
            stack_s=stack_s,
            control_s=control_s,
            planner_s=summarize_durations(self._schedule.compute_s),
            limiter={
                "speed": int(limiter.speed.sum()),
                "tracking": int(limiter.tracking.sum()),
                "range": int(limiter.range.sum()),
            },
        )

    # -- setup -----------------------------------------------------------------------------
    def _prepare(self) -> None:
        robot = self.robot
        # built when the run starts (`fast` and `clock` may change until then), before the
        # robot is activated: their kernels' compilation (or cache load) keeps no robot waiting
        self.law = (FastLaw if self.fast else ReferenceLaw)(self.params)
        self._watchdog = Watchdog(
            self.watchdog_limits,
            self.params.torque_limit,
            self.period,
            robot.joint_names,
            self.clock.realtime,
        )
        if robot.state is LifecycleState.INACTIVE:
            robot.activate()
        state = robot.read()
        q = np.array(state.position, dtype=float)
        theta = q[self.planner_indices]
        self.estimator.reset()
        self.law.reset(q)
        self.planner.reset(theta.copy())
        self.reference.reset(theta)
        self.theta_bar = self.reference.position
        self._hold_target = q.copy()
        runner = ThreadedRunner(self.planner) if self.clock.realtime else InlineRunner(self.planner)
        self._schedule = PlannerSchedule(runner, self.planner_every, self.planner_indices)
        self._overruns = 0  # the clock's overruns at the last tick
        self._n = 0
        self._period = -1
        self._durations = TickDurations()
        self._last_time = float(state.time)
        self._run_time = 0.0
        self._wall0: float | None = None
        self._fault_time: float | None = None
        self._traceback: str | None = None
        if self.recorder is not None:
            names = self.robot.joint_names
            planner_names = tuple(names[i] for i in self.planner_indices)
            unit = "N m" if self.mode is CommandMode.TORQUE else "rad"
            schema = tick_schema(names, planner_names, unit)
            self._ticks = TickTable(
                self.recorder, schema, self.hooks, self.recording, 1.0 / self.period, fast=self.fast
            )
            self._planner_table = PlannerTable(
                self.recorder, planner_names, getattr(self.planner, "diagnostic_signals", None)
            )
        if self._wrap is not None:
            self._instrument(self._wrap)

    def _instrument(self, wrap: Callable[[Callable, str], Callable]) -> None:
        """Replace the parts' calls with `wrap`'s timed ones (see `instrument`)."""
        law_parts = [(self.law, "step"), (self.reference, "advance"), (self._watchdog, "update")]
        if self.feedforward is not None:
            law_parts.append((self.feedforward, "torque"))
        tables = [t for t in (self._ticks, self._planner_table) if t is not None]
        parts = [
            (self.estimator, "update", "estimator"),
            *((obj, name, "law_and_reference") for obj, name in law_parts),
            *((table, "write", "recording") for table in tables),
            (self.planner, "step", "planner_step"),
        ]
        for obj, name, part in parts:
            setattr(obj, name, wrap(getattr(obj, name), part))
        self.hooks = tuple(wrap(hook, "hooks") for hook in self.hooks)

    def _release(self) -> str | None:
        """Stop the planner's worker and the motors at the end of the run; what failed, in
        plain words (None: both did). A failure here (a link that dropped, a robot that
        does not deactivate) must not keep the run's status from being recorded."""
        failed = []
        steps = (
            ("stopping the planner", self._schedule.runner.close),
            ("deactivating the robot", self._deactivate),
        )
        for what, step in steps:
            try:
                step()
            except Exception as exc:
                failed.append(f"{what} at the end of the run failed: {_failure(exc, what)}")
        return "; ".join(failed) or None

    def _deactivate(self) -> None:
        """Switch the motors off; a robot that cannot is put into its safe stop instead."""
        if self.robot.state in (LifecycleState.ACTIVE, LifecycleState.FAULT):
            try:
                self.robot.deactivate()
            except Exception as exc:
                self.robot.raise_fault(f"deactivating failed: {_failure(exc, 'deactivate')}")
                raise

    def _hold_periods(self) -> int:
        return round(self.stop_hold_s / self.period)

    # -- the phases ------------------------------------------------------------------------
    def _run_phases(
        self,
        periods: int,
        progress: Callable[[LoopStats], None] | None,
        progress_every_s: float,
    ) -> tuple[str, str | None, float | None]:
        """Run, then hold after a stop request, or hold safely after a fault: the run's
        (status, reason, fault time)."""
        status, reason, fault_time = "completed", None, None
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
            reason = self._safe_stop(_failure(exc, "the control loop"))
            fault_time = self._fault_time
        return status, reason, fault_time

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
                fault = self._safe_stop(_failure(exc, "the control tick"))
            if fault is not None and phase != "fault":
                return fault
            if progress is not None and time.perf_counter() >= next_progress:
                progress(self.stats())
                next_progress += progress_every_s
            if self.recorder is not None and self.recorder.error and phase != "fault":
                return self._safe_stop(f"recording failed: {self.recorder.error}")
        return None

    # -- one tick --------------------------------------------------------------------------
    def _tick(self, phase: str) -> str | None:
        """One control tick; returns a fault reason (the robot is then in its safe stop)."""
        robot = self.robot
        self.clock.wait()
        t0 = time.perf_counter()
        state = robot.read()
        t_read = time.perf_counter()
        period = self.clock.period_index(state.time)
        now = float(state.time)
        self._last_time, self._run_time = now, period * self.period
        overran, self._overruns = self.clock.overruns > self._overruns, self.clock.overruns
        q = state.position
        raw = self.estimator.update(q, state.velocity, state.torque)
        step = self._plan(period, q, now) if phase == "run" else None
        self.reference.advance()
        self.theta_bar = self.reference.position
        fault = step.error if step is not None else None
        try:
            out, command = self._control(phase, state, raw)
            value = command.value  # non-finite, e.g. from a NaN velocity in the PID: a sum
            # of finite squares (one BLAS call, cheaper than the sum) clears it at once
            if not math.isfinite(value.dot(value)) and not math.isfinite(value.sum()):
                raise NonFiniteTargetError(
                    f"the {command.mode.value} command is not finite",
                    excess=out.excess,
                    target_raw=out.target_raw,
                )
            excess, target_raw, target = out.excess, out.target_raw, out.target
        except NonFiniteTargetError as exc:
            fault = fault or self._explain(exc, state, raw)
            excess, target_raw, target = exc.excess, exc.target_raw, np.array(q, dtype=float)
            command = Command(CommandMode.POSITION, target)
        if fault is None and phase != "fault":
            torque = command.value if command.mode is CommandMode.TORQUE else None
            fault = self._watchdog.update(self._n, period, state.velocity, torque, overran)
        tick = Tick(
            self._n, period, phase, state, excess, self.theta_bar, step, target_raw, target, command
        )
        extras = [hook(tick) for hook in self.hooks]
        if fault is not None:
            fault = self._safe_stop(fault)
        t_write = time.perf_counter()
        robot.write(command)
        t_end = time.perf_counter()
        if fault is None and phase != "fault" and robot.fault is not None:
            fault = self._safe_stop(
                f"the robot reported a fault: {robot.fault.reason}", robot.fault.time
            )
        tick.tick_s, tick.io_s = t_end - t0, (t_read - t0) + (t_end - t_write)
        if self._ticks is not None:
            self._ticks.write(tick, extras)
        inline = step is not None and not self.clock.realtime  # the step ran in this tick
        self._durations.add(tick.tick_s, tick.io_s, step.compute_s if inline else 0.0)
        self._n += 1
        self._period = period
        return fault

    def _control(self, phase: str, state: JointState, raw: np.ndarray) -> tuple[LawOutput, Command]:
        """The law's step and the command it gives. In the stop phase the hold target
        replaces the target law; in the fault phase the command is a position hold that the
        faulted robot drops."""
        q, dq = state.position, state.velocity
        torque = self.mode is CommandMode.TORQUE and phase != "fault"
        hold = None if phase == "run" else self._hold_target
        feedforward = None
        if torque and self.feedforward is not None:
            reference = self.reference.acceleration if hold is None else None
            feedforward = self.feedforward.torque(q, reference)
        out = self.law.step(
            raw,
            q,
            dq,
            self.theta_bar,
            feedforward,
            theta_bar_velocity=self.reference.velocity if hold is None else None,
            limit_only=not torque,
            hold=hold,
        )
        if torque:
            return out, Command(CommandMode.TORQUE, out.torque)
        return out, Command(CommandMode.POSITION, out.target)

    def _plan(self, period: int, q: np.ndarray, t: float) -> PlannerStep | None:
        """Ask for a planner step when one is due; apply the step that finished, if any."""
        step = self._schedule.update(period, q, self._n)
        if step is None:
            return None
        if step.error is None:
            self.reference.apply(step.theta_bar)
            self.planner_diagnostics = step.diagnostics
        if self._planner_table is not None:
            self._planner_table.write(AppliedStep(self._n, t, step))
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

    def _safe_stop(self, reason: str, device_time: float | None = None) -> str:
        """The robot's safe stop for `reason`; returns the reason with when it happened: the
        run time (control periods since the start) and the device time (of the last reading,
        or `device_time`, the time the robot gave its own fault)."""
        device_time = float(self._last_time if device_time is None else device_time)
        if self._fault_time is None:
            self._fault_time = device_time
        reason = (
            f"{reason} (at {self._run_time:.3f} s into the run, device time {device_time:.3f} s)"
        )
        if self.robot.state is LifecycleState.ACTIVE:
            self.robot.raise_fault(reason)
        return reason


def _failure(exc: BaseException, where: str) -> str:
    """An exception in plain words: a torobo error's own message (it says what failed and
    what to do, e.g. the controller whose link dropped), any other as an internal error."""
    if isinstance(exc, ToroboError):
        return str(exc)
    return f"internal error in {where}: {type(exc).__name__}: {exc}"
