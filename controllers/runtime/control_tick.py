"""One control tick, as the paper's loop reads: read, estimate, plan, fuse and control,
check, write, record. The loop (`loop.py`) decides how many ticks run and in which phase;
this is what each one does."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from torobo.controllers.errors import NonFiniteTargetError
from torobo.controllers.law import ControlLaw, LawOutput
from torobo.controllers.law.feedforward import ModelFeedforward
from torobo.controllers.planners.planner import PlannerStep
from torobo.controllers.recording.planner_steps import AppliedStep, PlannerTable
from torobo.controllers.recording.ticks import Tick, TickHook, TickTable
from torobo.controllers.runtime.clock import Clock
from torobo.controllers.runtime.fault_latch import FaultLatch
from torobo.controllers.runtime.planner_runner import PlannerSchedule
from torobo.controllers.runtime.reference import PlannerReference
from torobo.controllers.runtime.statistics import LoopStats, RunCounters
from torobo.controllers.runtime.watchdog import Watchdog
from torobo.estimators.estimator import ExcessTorqueEstimator
from torobo.hal.robot import Command, CommandMode, JointState, Robot


class ControlTick:
    """The parts of a run, ticked together.

    Args:
        robot: the active robot.
        estimator: the excess-torque estimator over all joints.
        schedule: when planner steps are asked for, and the steps that finished.
        reference: the planner reference (held, or along a cubic).
        law: the control law (reset to the robot's posture).
        feedforward: the model torque the PID feeds forward, or None.
        mode: TORQUE (the PID's torque is sent) or POSITION (the safe target is sent).
        watchdog: the loop's watchdogs.
        clock: paces the ticks.
        hooks: per-tick hooks (see TickHook).
        ticks: the tick table to record into, or None.
        planner_table: the planner-step table to record into, or None.
        latch: the run's stop and fault record.
        hold_target: the posture [rad, config order] a stop holds (set by the loop).
    """

    def __init__(
        self,
        robot: Robot,
        estimator: ExcessTorqueEstimator,
        schedule: PlannerSchedule,
        reference: PlannerReference,
        law: ControlLaw,
        feedforward: ModelFeedforward | None,
        mode: CommandMode,
        watchdog: Watchdog,
        clock: Clock,
        hooks: Sequence[TickHook],
        ticks: TickTable | None,
        planner_table: PlannerTable | None,
        latch: FaultLatch,
        hold_target: np.ndarray,
    ) -> None:
        self.robot = robot
        self.estimator = estimator
        self.schedule = schedule
        self.reference = reference
        self.law = law
        self.feedforward = feedforward
        self.mode = mode
        self.watchdog = watchdog
        self.clock = clock
        self.hooks = tuple(hooks)
        self.ticks = ticks
        self.planner_table = planner_table
        self.latch = latch
        self.hold_target = hold_target
        self.theta_bar = reference.position
        self.planner_diagnostics: dict = {}
        self.counters = RunCounters()
        self._overruns = 0  # the clock's overruns at the last tick

    def __call__(self, phase: str) -> str | None:
        """One control tick; returns a fault reason (the robot is then in its safe stop)."""
        robot, latch, counters = self.robot, self.latch, self.counters
        self.clock.wait()
        t0 = time.perf_counter()
        state = robot.read()
        t_read = time.perf_counter()
        period = self.clock.period_index(state.time)
        now = float(state.time)
        latch.device_time, latch.run_time = now, period * self.law.params.dt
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
            fault = self.watchdog.update(counters.n, period, state.velocity, torque, overran)
        tick = Tick(
            counters.n,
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
        extras = [hook(tick) for hook in self.hooks]
        if fault is not None:
            fault = latch.safe_stop(fault)
        t_write = time.perf_counter()
        robot.write(command)
        t_end = time.perf_counter()
        if fault is None and phase != "fault" and robot.fault is not None:
            fault = latch.safe_stop(
                f"the robot reported a fault: {robot.fault.reason}", robot.fault.time
            )
        tick.tick_s, tick.io_s = t_end - t0, (t_read - t0) + (t_end - t_write)
        if self.ticks is not None:
            self.ticks.write(tick, extras)
        inline = step is not None and not self.clock.realtime  # the step ran in this tick
        counters.durations.add(tick.tick_s, tick.io_s, step.compute_s if inline else 0.0)
        counters.n += 1
        counters.period = period
        return fault

    def stats(self) -> LoopStats:
        """The loop's statistics so far."""
        return self.counters.stats(self.law.params.dt, self.clock, self.schedule, self.law.stats)

    def _control(self, phase: str, state: JointState, raw: np.ndarray) -> tuple[LawOutput, Command]:
        """The law's step and the command it gives. In the stop phase the hold target
        replaces the target law; in the fault phase the command is a position hold that the
        faulted robot drops."""
        q, dq = state.position, state.velocity
        torque = self.mode is CommandMode.TORQUE and phase != "fault"
        hold = None if phase == "run" else self.hold_target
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
        step = self.schedule.update(period, q, self.counters.n)
        if step is None:
            return None
        if step.error is None:
            self.reference.apply(step.theta_bar)
            self.planner_diagnostics = step.diagnostics
        if self.planner_table is not None:
            self.planner_table.write(AppliedStep(self.counters.n, t, step))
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
        if j is not None and j in self.schedule.indices:
            return f"the target of {names[j]} is not finite (planner output {self.theta_bar})"
        return str(exc)
