"""The control loop's parts, each alone: the fault latch (a stop request, the first fault
with when it happened, the robot's safe stop), the run's counters and statistics, and the
timing of the tick's parts for a benchmark."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.errors import ControllerError
from torobo.controllers.runtime.fault_latch import FaultLatch, failure
from torobo.controllers.runtime.instrumentation import instrument
from torobo.controllers.runtime.statistics import RunCounters
from torobo.hal.robot import LifecycleState
from torobo.hal.testing import NullRobot


@pytest.fixture
def robot():
    robot = NullRobot(load_robot_config(DEFAULT_ROBOT, check_model=False))
    robot.connect()
    robot.activate()
    return robot


def test_fault_latch_keeps_the_first_stop_reason_and_fault_time(robot):
    """The first stop reason stays; a safe stop says when it happened, faults the robot, and
    the first fault's device time is kept."""
    latch = FaultLatch(robot)
    latch.request_stop("first")
    latch.request_stop("second")
    assert latch.stop_reason == "first"
    latch.start(2.0)
    latch.device_time, latch.run_time = 2.5, 0.5
    reason = latch.safe_stop("a joint too fast")
    assert reason == "a joint too fast (at 0.500 s into the run, device time 2.500 s)"
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.reason == reason
    latch.safe_stop("later", device_time=9.0)
    assert latch.fault_time == 2.5


def test_failure_in_plain_words():
    """Our errors say what to do in their own words; anything else is an internal error."""
    assert failure(ControllerError("the planner stopped"), "x") == "the planner stopped"
    assert failure(ValueError("bad"), "the tick") == "internal error in the tick: ValueError: bad"


class _Clock:
    overruns, skipped = 3, 1


class _Runner:
    misses = 1


class _Schedule:
    steps, compute_s, runner = 2, [0.01, 0.02], _Runner()


class _Limiter:
    speed = tracking = range = np.array([1, 2])


def test_run_counters_make_the_loop_statistics():
    """Ticks, periods and robot time from the counters, the rest from the clock, the
    schedule and the limiter."""
    counters = RunCounters()
    for k in range(4):
        counters.durations.add(0.002, 0.001)
        counters.n, counters.period = k + 1, k
    stats = counters.stats(0.001, _Clock(), _Schedule(), _Limiter())
    assert (stats.ticks, stats.periods, stats.overruns, stats.skipped_periods) == (4, 4, 3, 1)
    assert (stats.planner_steps, stats.planner_misses) == (2, 1)
    assert stats.sim_time_s == pytest.approx(0.004)
    assert stats.tick_s["n"] == 4
    assert stats.limiter == {"speed": 3, "tracking": 3, "range": 3}
    assert stats.wall_time_s == 0.0


def test_instrument_wraps_each_part_under_its_name():
    """Every listed call is replaced by the wrapped one, named by its part; hooks too."""

    class Part:
        def update(self):
            return "updated"

    seen = []

    def wrap(fn, part):
        def timed(*args):
            seen.append(part)
            return fn(*args)

        return timed

    part = Part()
    hooks = instrument(wrap, {"estimator": [(part, "update")]}, [lambda tick: None])
    assert part.update() == "updated"
    hooks[0](None)
    assert seen == ["estimator", "hooks"]


def test_a_finished_loop_is_freed_without_the_cycle_collector(tmp_path):
    """No part of a run refers back to its loop: dropped after its run, the loop and its
    hooks are freed at once (a live stream's file is complete when the command returns)."""
    import gc
    import weakref

    from torobo.build import build_loop
    from torobo.controllers.planners.hold import HoldPlanner

    config = load_robot_config(DEFAULT_ROBOT)
    robot = NullRobot(config)
    robot.connect()

    class Hook:
        signals = ()

        def __call__(self, tick):
            return None

    hook = Hook()
    loop = build_loop(config, robot, HoldPlanner(), folder=tmp_path / "run", hooks=[hook])
    assert loop.run(0.05).status in ("completed", "fault")
    freed = weakref.ref(loop), weakref.ref(hook)
    gc.disable()
    try:
        del loop, hook
        assert [ref() for ref in freed] == [None, None]
    finally:
        gc.enable()
