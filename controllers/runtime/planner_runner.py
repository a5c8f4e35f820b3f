"""Running the planner beside the control loop: in the tick (lockstep) or in a worker thread
(real time), with a deadline of one planner period and a plain-words failure when the planner
raises or returns something unusable; and when the loop asks for a step."""

from __future__ import annotations

import threading
import time
from typing import Protocol

import numpy as np

from torobo.controllers.planners.planner import Planner, PlannerStep


def run_step(planner: Planner, theta: np.ndarray, tick: int) -> PlannerStep:
    """Call the planner once; a raise, a wrong shape or a non-finite target becomes an error."""
    t0 = time.perf_counter()
    try:
        out = np.array(planner.step(theta.copy()), dtype=float)
        diagnostics = dict(planner.diagnostics())
    except Exception as exc:  # a planner bug must stop the robot safely, not crash the loop
        return PlannerStep(
            theta,
            None,
            {},
            tick,
            time.perf_counter() - t0,
            f"the planner raised {type(exc).__name__}: {exc}",
        )
    dt = time.perf_counter() - t0
    error = None
    if out.shape != theta.shape:
        error = f"the planner returned shape {out.shape}, expected {theta.shape}"
    elif not np.all(np.isfinite(out)):
        j = int(np.argmin(np.isfinite(out)))
        error = f"the planner returned a non-finite target ({out[j]}) for planner joint {j}"
    if error is not None:
        return PlannerStep(theta, None, diagnostics, tick, dt, error)
    return PlannerStep(theta, out, diagnostics, tick, dt)


class Runner(Protocol):
    """How the planner runs: `InlineRunner` (lockstep) or `ThreadedRunner` (real time)."""

    misses: int  # requests made while the previous step was still running

    def request(self, theta: np.ndarray, tick: int) -> bool:
        """Ask for a step from the observed angles `theta` [rad] at tick `tick`."""

    def poll(self) -> PlannerStep | None:
        """The step finished since the last poll, if any."""

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until no step is running; False on timeout."""

    def close(self) -> None:
        """Stop running steps."""


class PlannerSchedule:
    """When the loop asks for planner steps: at the first tick of every planner period, by
    period index, so that periods skipped by a late tick do not shift the schedule; and the
    steps that finished, with their compute times.

    Args:
        runner: runs the planner.
        every: control periods per planner step.
        indices: config-order index of each planner joint.
    """

    def __init__(self, runner: Runner, every: int, indices: np.ndarray) -> None:
        self.runner = runner
        self.every = every
        self.indices = indices
        self.steps = 0
        self.compute_s: list[float] = []
        self._next = 0

    def update(self, period: int, q: np.ndarray, tick: int) -> PlannerStep | None:
        """In the tick of period `period` (tick number `tick`) with measured angles `q` [rad,
        config order]: ask for a step when one is due; the step that finished, if any."""
        if period >= self._next:
            self.runner.request(q[self.indices].copy(), tick)
            self._next = (period // self.every + 1) * self.every
        step = self.runner.poll()
        if step is not None:
            self.steps += 1
            self.compute_s.append(step.compute_s)
        return step


class InlineRunner:
    """Lockstep: the step runs inside the tick; the simulation waits for it."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner
        self.misses = 0
        self._done: PlannerStep | None = None

    def request(self, theta: np.ndarray, tick: int) -> bool:
        self._done = run_step(self.planner, theta, tick)
        return True

    def poll(self) -> PlannerStep | None:
        done, self._done = self._done, None
        return done

    def wait_idle(self, timeout: float | None = None) -> bool:
        return True

    def close(self) -> None:
        pass


class ThreadedRunner:
    """Real time: steps run in a worker thread; the loop never waits. A request while the
    previous step is still running is a missed deadline: it is counted, not queued, and the
    last safe target stays in place until the running step delivers."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner
        self.misses = 0
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._request: tuple[np.ndarray, int] | None = None
        self._busy = False
        self._done: PlannerStep | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="planner", daemon=True)
        self._thread.start()

    def request(self, theta: np.ndarray, tick: int) -> bool:
        """Ask for a step; False (and a miss counted) when the worker is still busy."""
        with self._lock:
            if self._busy:
                self.misses += 1
                return False
            self._busy = True
            self._request = (theta.copy(), tick)
            self._wake.notify_all()
        return True

    def poll(self) -> PlannerStep | None:
        """The step finished since the last poll, if any."""
        with self._lock:
            done, self._done = self._done, None
        return done

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until no step is running (its result is then ready for `poll`); False on
        timeout."""
        with self._lock:
            return self._wake.wait_for(lambda: not self._busy, timeout)

    def close(self, timeout: float = 5.0) -> None:
        with self._lock:
            self._closed = True
            self._wake.notify_all()
        self._thread.join(timeout)

    def _work(self) -> None:
        while True:
            with self._lock:
                while self._request is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    return
                assert self._request is not None  # the wait ends on a request or on close
                theta, tick = self._request
                self._request = None
            step = run_step(self.planner, theta, tick)
            with self._lock:
                self._done = step
                self._busy = False
                self._wake.notify_all()
