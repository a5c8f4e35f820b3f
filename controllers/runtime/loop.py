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
from collections.abc import Callable, Sequence

import numpy as np

from torobo.controllers.errors import ControllerError
from torobo.controllers.law import ControlLaw, FastLaw, LawParams, ReferenceLaw
from torobo.controllers.law.feedforward import ModelFeedforward
from torobo.controllers.planners.planner import Planner
from torobo.controllers.recording.levels import FULL, Recording
from torobo.controllers.recording.planner_steps import PlannerTable
from torobo.controllers.recording.recorder import Recorder
from torobo.controllers.recording.ticks import TickHook, TickTable, tick_schema
from torobo.controllers.runtime.clock import Clock, Lockstep
from torobo.controllers.runtime.control_tick import ControlTick
from torobo.controllers.runtime.fault_latch import FaultLatch, failure
from torobo.controllers.runtime.instrumentation import instrument
from torobo.controllers.runtime.phases import RunPhases
from torobo.controllers.runtime.planner_runner import (
    InlineRunner,
    PlannerSchedule,
    Runner,
    ThreadedRunner,
)
from torobo.controllers.runtime.process import run_settings
from torobo.controllers.runtime.reference import Interpolation, PlannerReference
from torobo.controllers.runtime.statistics import LoopStats, RunResult
from torobo.controllers.runtime.watchdog import Watchdog, WatchdogLimits
from torobo.estimators.estimator import ExcessTorqueEstimator
from torobo.hal.robot import CommandMode, LifecycleState, Robot


class ControlLoop:
    """Runs robot, estimator, planner and control law at the control rate.

    Built from parts with one concern each: what a tick does (`ControlTick`), how a run stops
    (`FaultLatch`), and the clock, planner schedule, watchdog and recording tables it is
    given. What stays here is the run: its setup, its phases (run, stop, fault) and its end.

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
        self.planner_every = planner_every
        self.watchdog_limits = watchdog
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
        self._latch = FaultLatch(robot)
        self._ran = False
        self._tick: ControlTick | None = None  # the run's parts, built when it starts
        self._phases: RunPhases | None = None
        self._wrap: Callable[[Callable, str], Callable] | None = None

    # -- public ----------------------------------------------------------------------------
    @property
    def period(self) -> float:
        """The control period [s]."""
        return self.params.dt

    @property
    def planner_indices(self) -> np.ndarray:
        """Config-order index of each planner joint."""
        return self.params.planner_indices

    @property
    def law(self) -> ControlLaw | None:
        """The control law of the run (None before it starts)."""
        return self._tick.law if self._tick is not None else None

    @property
    def theta_bar(self) -> np.ndarray | None:
        """The planner reference of the last tick [rad, planner joints]."""
        return self._tick.theta_bar if self._tick is not None else None

    @property
    def planner_diagnostics(self) -> dict:
        """The last planner step's diagnostics."""
        return self._tick.planner_diagnostics if self._tick is not None else {}

    @property
    def planner_runner(self) -> Runner:
        """How the planner runs in this run (`InlineRunner` in lockstep, `ThreadedRunner` in
        real time); set when the run starts."""
        return self._tick.schedule.runner

    def instrument(self, wrap: Callable[[Callable, str], Callable]) -> None:
        """Time the tick's parts: `wrap(fn, part)` returns `fn` timed as `part` (a
        benchmark's clock, `torobo bench session`). Applied when the run starts, to what it
        builds: `estimator`, `law_and_reference` (the law, the planner reference, the
        feedforward, the watchdog), `recording`, `hooks`, `planner_step`."""
        self._wrap = wrap

    def request_stop(self, reason: str = "stop requested") -> None:
        """Ask the loop to hold and stop at the next tick (thread-safe; from hooks too)."""
        self._latch.request_stop(reason)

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
                    status="fault", reason=f"the run could not start: {failure(exc, 'the setup')}"
                )
            raise
        status, reason, fault_time = "fault", "the control loop ended before its run did", None
        try:
            with run_settings(self.clock.realtime, self.request_stop):
                self.clock.start()  # after run_settings' garbage collection, not before it
                self._tick.counters.start()
                status, reason, fault_time = self._phases.run(periods, progress, progress_every_s)
        except KeyboardInterrupt:  # outside the phases (they catch their own): recorded, raised
            status, reason = "interrupted", "stopped by the user (Ctrl-C)"
            raise
        except BaseException as exc:  # recorded below, then raised to the caller
            self._latch.keep_traceback()
            reason = f"the control loop ended early: {failure(exc, 'the control loop')}"
            raise
        finally:
            failed = self._phases.release()
            if failed is not None:
                reason = failed if status != "fault" else f"{reason}; then {failed}"
                status = "fault"
                fault_time = fault_time if fault_time is not None else self._latch.device_time
            stats = self.stats()
            if self.recorder is not None:
                self.recorder.close(
                    status=status,
                    reason=reason,
                    fault_time=fault_time,
                    stats=stats.__dict__,
                    traceback=self._latch.traceback,
                )
        if self.recorder is not None and self.recorder.error and status != "fault":
            status, reason = "fault", f"recording failed: {self.recorder.error}"
        folder = self.recorder.folder if self.recorder is not None else None
        return RunResult(status, reason, stats, folder, fault_time)

    def stats(self) -> LoopStats:
        """Statistics so far."""
        return self._tick.stats()

    # -- setup -----------------------------------------------------------------------------
    def _prepare(self) -> None:
        robot = self.robot
        law, watchdog = _law_and_watchdog(self)  # before the robot is activated
        if robot.state is LifecycleState.INACTIVE:
            robot.activate()
        state = robot.read()
        q = np.array(state.position, dtype=float)
        theta = q[self.planner_indices]
        self.estimator.reset()
        law.reset(q)
        self.planner.reset(theta.copy())
        self.reference.reset(theta)
        runner = ThreadedRunner(self.planner) if self.clock.realtime else InlineRunner(self.planner)
        schedule = PlannerSchedule(runner, self.planner_every, self.planner_indices)
        self._latch.start(float(state.time))
        ticks = planner_table = None
        if self.recorder is not None:
            names = robot.joint_names
            planner_names = tuple(names[i] for i in self.planner_indices)
            unit = "N m" if self.mode is CommandMode.TORQUE else "rad"
            schema = tick_schema(names, planner_names, unit)
            rate = 1.0 / self.period
            ticks = TickTable(
                self.recorder, schema, self.hooks, self.recording, rate, fast=self.fast
            )
            signals = getattr(self.planner, "diagnostic_signals", None)
            planner_table = PlannerTable(self.recorder, planner_names, signals)
        if self._wrap is not None:
            law_parts = [(law, "step"), (self.reference, "advance"), (watchdog, "update")]
            if self.feedforward is not None:
                law_parts.append((self.feedforward, "torque"))
            parts = {
                "estimator": [(self.estimator, "update")],
                "law_and_reference": law_parts,
                "recording": [(t, "write") for t in (ticks, planner_table) if t is not None],
                "planner_step": [(self.planner, "step")],
            }
            self.hooks = instrument(self._wrap, parts, self.hooks)
        self._tick = ControlTick(
            robot,
            self.estimator,
            schedule,
            self.reference,
            law,
            self.feedforward,
            self.mode,
            watchdog,
            self.clock,
            self.hooks,
            ticks,
            planner_table,
            self._latch,
            q.copy(),
        )
        hold = round(self.stop_hold_s / self.period)
        # no part refers back to the loop: one let go of is freed at once, with its hooks
        self._phases = RunPhases(robot, self._tick, self._latch, self.recorder, hold)


def _law_and_watchdog(loop: ControlLoop) -> tuple[ControlLaw, Watchdog]:
    """The run's control law and watchdog, built when the run starts (`fast` and `clock` may
    change until then) and before the robot is activated: their kernels' compilation (or
    cache load) keeps no robot waiting."""
    law = (FastLaw if loop.fast else ReferenceLaw)(loop.params)
    watchdog = Watchdog(
        loop.watchdog_limits,
        loop.params.torque_limit,
        loop.period,
        loop.robot.joint_names,
        loop.clock.realtime,
    )
    return law, watchdog
