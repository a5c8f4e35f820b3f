"""The control loop against the Robot interface, without physics (NullRobot): schedule,
determinism, faults as a safe state, stop requests, hooks, real-time pacing and planner
deadlines (on a fake clock, so nothing here depends on the machine's speed)."""

from __future__ import annotations

import re
import threading

import numpy as np
import pytest

from tests.fake_time import FakeTime
from torobo.build import build_dynamics, build_loop
from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.planners.replay import ReplayPlanner
from torobo.controllers.recording.recorder import Signal, load_run
from torobo.controllers.recording.ticks import PHASES
from torobo.controllers.runtime.clock import WallClock
from torobo.hal.errors import HalError
from torobo.hal.robot import CommandMode, LifecycleState
from torobo.hal.testing import NullRobot


@pytest.fixture(scope="module")
def config():
    return load_robot_config(DEFAULT_ROBOT)


@pytest.fixture(scope="module")
def gravity(config):
    return build_dynamics(config).gravity(config.joint_array("home"))


def _robot(config, gravity) -> NullRobot:
    robot = NullRobot(config, torque=gravity)
    robot.connect()
    return robot


def _with(config, **sections):
    """A copy of config with fields of its sections replaced: _with(c, controller={...})."""
    update = {k: getattr(config, k).model_copy(update=v) for k, v in sections.items()}
    return config.model_copy(update=update)


class Planner:
    """A scripted planner: returns `outputs[k]` at step k (holding the last)."""

    def __init__(self, outputs):
        self.outputs = outputs
        self.k = 0

    def reset(self, theta):
        self.k = 0

    def step(self, theta):
        out = self.outputs[min(self.k, len(self.outputs) - 1)]
        self.k += 1
        if isinstance(out, Exception):
            raise out
        return np.array(out, dtype=float)

    def diagnostics(self):
        return {"k": float(self.k), "vec": np.array([self.k, -self.k], float), "time": 1.5}


def test_lockstep_schedule_and_recording(tmp_path, config, gravity):
    """A 1 s lockstep run has 1000 ticks, 10 planner steps (every 100 ticks, from tick 0), and
    records every tick and step with the planner's diagnostics."""
    loop = build_loop(
        config, _robot(config, gravity), Planner([[0.3, 1.2, 0.3, 1.2]]), folder=tmp_path / "run"
    )
    result = loop.run(1.0)
    assert result.status == "completed"
    assert result.reason is None
    assert result.stats.ticks == 1000
    assert result.stats.planner_steps == 10
    run = load_run(tmp_path / "run")
    assert len(run.ticks) == 1000
    np.testing.assert_array_equal(
        np.flatnonzero(run.ticks["planner_step"]), np.arange(0, 1000, 100)
    )
    np.testing.assert_array_equal(run.planner["tick"], np.arange(0, 1000, 100))
    np.testing.assert_array_equal(run.planner["k"], np.arange(1, 11))
    np.testing.assert_array_equal(run.signal("vec", "planner")[:, 1], -np.arange(1, 11))
    np.testing.assert_array_equal(run.planner["diagnostic.time"], 1.5)  # not our `time`
    np.testing.assert_allclose(run.planner["time"], np.arange(0, 1000, 100) * 1e-3, atol=1e-12)
    assert run.meta["status"] == "completed"
    assert run.meta["mode"] == "lockstep"
    assert run.meta["config"]["name"] == "torobo"
    assert loop.planner_diagnostics["k"] == 10.0
    assert loop.robot.state is LifecycleState.INACTIVE


def test_lockstep_is_deterministic(tmp_path, config, gravity):
    """Two runs with the same inputs record identical data (timing columns aside)."""
    ticks = []
    for name in ("a", "b"):
        robot = _robot(config, gravity)
        robot.velocity = np.linspace(-0.1, 0.1, 20)
        traj = 0.3 + 0.1 * np.sin(np.arange(10)[:, None] + np.arange(4))
        build_loop(config, robot, ReplayPlanner(traj), folder=tmp_path / name).run(1.0)
        t = load_run(tmp_path / name).ticks
        ticks.append(np.stack([t[c] for c in t.dtype.names if c not in ("tick_s", "io_s")]))
    np.testing.assert_array_equal(*ticks)


@pytest.mark.parametrize(
    ("output", "message"),
    [
        (
            [0.3, np.nan, 0.3, 1.2],
            r"the planner returned a non-finite target \(nan\) for planner joint 1",
        ),
        ([0.3, 1.2], r"the planner returned shape \(2,\), expected \(4,\)"),
        (RuntimeError("lost its weights"), "the planner raised RuntimeError: lost its weights"),
    ],
)
@pytest.mark.parametrize("fast", [True, False], ids=["fast", "reference"])
def test_bad_planner_output_faults_into_safe_hold(tmp_path, config, gravity, output, message, fast):
    """A non-finite, wrongly shaped or raising planner step stops the run with a fault: the
    robot's safe stop is engaged, the reason is plain, the hold is recorded, data are kept."""
    robot = _robot(config, gravity)
    planner = Planner([[0.3, 1.2, 0.3, 1.2]] * 3 + [output])
    loop = build_loop(config, robot, planner, folder=tmp_path / "run")
    loop.fast = fast
    result = loop.run(2.0)
    assert result.status == "fault"
    assert re.search(message, result.reason)
    assert robot.state is LifecycleState.FAULT
    assert robot.fault.reason == result.reason
    run = load_run(tmp_path / "run")
    assert run.meta["status"] == "fault"
    assert run.meta["reason"] == result.reason
    faulted = np.flatnonzero(run.ticks["phase"] == PHASES["fault"])
    assert faulted[0] == 301
    assert len(faulted) == 500
    assert "fault" in result.summary()
    assert "safe hold" in result.summary()


@pytest.mark.parametrize("joint", [13, 2], ids=["planner_joint", "other_joint"])
@pytest.mark.parametrize("fast", [True, False], ids=["fast", "reference"])
def test_non_finite_reading_faults_and_names_joint(config, gravity, fast, joint):
    """A NaN velocity from the robot faults the run before any command is written, naming
    the signal and the joint, and when: the run time and the device time of the reading."""
    robot = _robot(config, gravity)

    class Spoil:
        signals = ()

        def __call__(self, tick):
            if tick.index == 50:
                robot.velocity = robot.velocity.copy()
                robot.velocity[joint] = np.nan

    loop = build_loop(config, robot, HoldPlanner(), hooks=[Spoil()])
    loop.fast = fast
    result = loop.run(1.0)
    assert result.status == "fault"
    name = config.joint_names[joint]
    assert result.reason == (
        f"the robot reported a non-finite velocity for {name} "
        "(at 0.051 s into the run, device time 0.051 s)"
    )


def test_robot_fault_stops_the_run(config, gravity):
    """A fault raised by the robot itself ends the run with the robot's reason."""
    robot = _robot(config, gravity)

    class Unplug:
        signals = ()

        def __call__(self, tick):
            if tick.index == 20:
                robot.raise_fault("CAN bus off")

    result = build_loop(config, robot, HoldPlanner(), hooks=[Unplug()]).run(1.0)
    assert result.status == "fault"
    assert result.reason == (
        "the robot reported a fault: CAN bus off (at 0.020 s into the run, device time 0.020 s)"
    )
    assert result.stats.ticks == 21 + 500


def test_exception_in_tick_is_a_fault_with_traceback(tmp_path, config, gravity):
    """An error inside the tick (here a hook) is a fault: safe stop, reason and traceback kept."""

    class Broken:
        signals = ()

        def __call__(self, tick):
            if tick.index == 5:
                raise ZeroDivisionError("oops")

    robot = _robot(config, gravity)
    result = build_loop(config, robot, HoldPlanner(), hooks=[Broken()], folder=tmp_path / "r").run(
        1.0
    )
    assert result.status == "fault"
    assert result.reason == (
        "internal error in the control tick: ZeroDivisionError: oops "
        "(at 0.005 s into the run, device time 0.005 s)"
    )
    assert "ZeroDivisionError" in load_run(tmp_path / "r").meta["traceback"]
    assert robot.state is LifecycleState.FAULT


def test_target_outside_range_and_too_fast_are_limited(tmp_path, config, gravity):
    """A planner asking for a far target outside the range gets a ramp at the speed limit
    that stops inside the range minus the margin."""
    c = _with(config, safety={"max_tracking_error": 10.0})
    robot = _robot(c, gravity)
    far = [0.3, 1.2, 0.3, 9.0]  # right elbow far above its upper limit 2.356 rad
    build_loop(c, robot, Planner([far]), folder=tmp_path / "run").run(1.5)
    target = load_run(tmp_path / "run").signal("target")[:, 16]
    step = np.diff(target)
    assert step.max() == pytest.approx(2.0e-3)  # max_target_speed 2 rad/s at 1 kHz
    assert target.max() == pytest.approx(2.35619 - 0.05)


def test_hook_signals_recorded_and_stop_requested(tmp_path, config, gravity):
    """A hook's declared signals are recorded per tick; its stop request holds, then stops."""

    class Experimenter:
        signals = (Signal("force", "N", ("x", "y", "z")), Signal("gain", "1"))

        def __init__(self):
            self.loop = None

        def __call__(self, tick):
            if tick.index == 200:
                self.loop.request_stop("experiment over")
            return {"force": [tick.index, 0.0, -1.0]}

    hook = Experimenter()
    loop = build_loop(
        config, _robot(config, gravity), HoldPlanner(), hooks=[hook], folder=tmp_path / "run"
    )
    hook.loop = loop
    result = loop.run(10.0)
    assert result.status == "interrupted"
    assert result.reason == "experiment over"
    run = load_run(tmp_path / "run")
    assert len(run.ticks) == 201 + 500
    np.testing.assert_array_equal(run.ticks["force.x"], np.arange(701))
    assert np.all(np.isnan(run.ticks["gain"]))
    assert np.all(run.ticks["phase"][201:] == PHASES["stop"])


def test_undeclared_hook_signal_faults(tmp_path, config, gravity):
    """A hook returning a signal it did not declare faults the run, naming the signal."""

    class Sloppy:
        signals = ()

        def __call__(self, tick):
            return {"surprise": 1.0}

    loop = build_loop(
        config, _robot(config, gravity), HoldPlanner(), hooks=[Sloppy()], folder=tmp_path / "run"
    )
    result = loop.run(0.1)
    assert result.status == "fault"
    assert "returned undeclared signal `surprise`" in result.reason


def test_position_mode_sends_safe_targets(config, gravity):
    """With controller.command: position the robot receives the safe targets in rad."""
    c = _with(config, controller={"command": "position"})
    robot = _robot(c, gravity)
    build_loop(c, robot, HoldPlanner()).run(0.05)
    assert robot.last_command.mode is CommandMode.POSITION
    np.testing.assert_allclose(robot.last_command.value, c.joint_array("home"))



def test_wall_clock_skips_whole_periods_and_counts_overruns(config, gravity):
    """A tick that takes 3.5 periods is one overrun; the loop skips the periods it ran into
    (3) and carries on in phase at the next boundary, never running ticks back to back."""
    fake = FakeTime()

    class Slow:
        signals = ()

        def __call__(self, tick):
            if tick.index == 10:
                fake.t += 3.5e-3

    loop = build_loop(config, _robot(config, gravity), HoldPlanner(), hooks=[Slow()])
    loop.clock = WallClock(1e-3, now=fake.now, sleep=fake.sleep)
    result = loop.run(0.1)
    assert result.stats.overruns == 1
    assert result.stats.skipped_periods == 3
    assert result.stats.ticks == 100 - 3
    assert result.stats.periods == 100


def test_wall_clock_planner_deadline_miss_keeps_last_target(tmp_path, config, gravity):
    """In real time a planner step that runs past its deadline is counted as missed and the
    last target stays in place; the step's result is used once it arrives."""
    fake = FakeTime()
    release = threading.Event()

    class Stuck(Planner):
        def step(self, theta):
            if self.k == 2:
                release.wait(10)
            return super().step(theta)

    class Release:
        """Releases the stuck step at tick 450; lets the quick steps finish by ticks 50, 150,
        550 and 650 (halfway to their deadlines), the released one by 480 (the worker
        thread's speed must not matter)."""

        signals = ()

        def __call__(self, tick):
            if tick.index == 450:
                release.set()
            if tick.index in (50, 150, 480, 550, 650):
                assert loop.planner_runner.wait_idle(10)

    outputs = [
        [0.30, 1.2, 0.3, 1.2],
        [0.31, 1.2, 0.3, 1.2],
        [0.32, 1.2, 0.3, 1.2],
        [0.33, 1.2, 0.3, 1.2],
    ]
    planner = Stuck(outputs)
    loop = build_loop(
        config, _robot(config, gravity), planner, hooks=[Release()], folder=tmp_path / "run"
    )
    loop.clock = WallClock(1e-3, now=fake.now, sleep=fake.sleep)
    result = loop.run(0.8)
    assert result.stats.planner_misses == 2  # the deadlines at ticks 300 and 400 passed
    ticks = load_run(tmp_path / "run").ticks
    theta = ticks["theta_bar.left_arm/joint_1"]
    assert np.all(theta[210:440] == 0.31)  # step 3 is late: the last target holds
    assert theta[-1] == pytest.approx(0.33)


def test_fault_during_the_stop_hold_is_a_fault(tmp_path, config, gravity):
    """A robot fault while holding after a stop request ends the run as a fault, saying it
    happened during the hold, not as a clean stop."""
    robot = _robot(config, gravity)

    class StopThenUnplug:
        signals = ()

        def __init__(self):
            self.loop = None

        def __call__(self, tick):
            if tick.index == 50:
                self.loop.request_stop("user pressed stop")
            if tick.index == 100:
                robot.raise_fault("CAN bus off")

    hook = StopThenUnplug()
    loop = build_loop(config, robot, HoldPlanner(), hooks=[hook], folder=tmp_path / "r")
    hook.loop = loop
    result = loop.run(1.0)
    assert result.status == "fault"
    assert result.reason == (
        "while holding after the stop (user pressed stop): the robot reported a fault: CAN bus off"
        " (at 0.100 s into the run, device time 0.100 s)"
    )
    assert result.fault_time is not None
    assert load_run(tmp_path / "r").meta["status"] == "fault"


def test_error_outside_the_tick_is_a_fault(tmp_path, config, gravity):
    """An error the tick's guard does not cover (here the progress display) still faults the
    robot into its safe state and is recorded as a fault with its traceback."""
    robot = _robot(config, gravity)

    def broken_progress(stats):
        raise RuntimeError("terminal gone")

    loop = build_loop(config, robot, HoldPlanner(), folder=tmp_path / "r")
    result = loop.run(2.0, progress=broken_progress, progress_every_s=0.0)
    assert result.status == "fault"
    assert result.reason == (
        "internal error in the control loop: RuntimeError: terminal gone "
        "(at 0.000 s into the run, device time 0.000 s)"
    )
    meta = load_run(tmp_path / "r").meta
    assert meta["status"] == "fault"
    assert "terminal gone" in meta["traceback"]
    assert robot.state is not LifecycleState.ACTIVE


class StuckRobot(NullRobot):
    """A robot whose motors do not switch off: deactivating raises, as a backend does when
    its device no longer answers."""

    def _do_deactivate(self):
        raise HalError("servo off of right_arm not confirmed")


@pytest.mark.parametrize("fault", [False, True], ids=["completed", "fault"])
def test_a_failing_deactivate_at_the_end_records_a_fault(tmp_path, config, gravity, fault):
    """A robot that cannot be deactivated at the end still lets the recorder close: run.json
    says `fault` with the reason in plain words (after the run's own fault, if it had one),
    never `running`."""
    robot = StuckRobot(config, torque=gravity)
    robot.connect()

    class Unplug:
        signals = ()

        def __call__(self, tick):
            if fault and tick.index == 20:
                robot.raise_fault("CAN bus off")

    loop = build_loop(config, robot, HoldPlanner(), hooks=[Unplug()], folder=tmp_path / "r")
    result = loop.run(0.2)
    failed = "deactivating the robot at the end of the run failed: servo off of right_arm not "
    failed += "confirmed"
    when = r" \(at 0\.0\d\d s into the run, device time 0\.0\d\d s\)"
    expected = rf"the robot reported a fault: CAN bus off{when}; then " if fault else ""
    assert result.status == "fault"
    assert re.fullmatch(expected + re.escape(failed), result.reason)
    assert result.fault_time is not None
    meta = load_run(tmp_path / "r").meta
    assert (meta["status"], meta["reason"]) == ("fault", result.reason)
    assert robot.state is LifecycleState.FAULT  # the safe stop, since the motors stay on
    own = "deactivating failed: servo off of right_arm not confirmed"
    assert robot.fault.reason == ("CAN bus off" if fault else own)
    with pytest.raises(HalError, match="servo off of right_arm not confirmed"):
        robot.close()
    assert robot.state is LifecycleState.CLOSED  # released all the same


def test_a_robot_that_cannot_activate_leaves_a_fault_recorded(tmp_path, config, gravity):
    """A run that cannot start (the robot refuses to activate) raises to the caller and
    leaves its folder's status `fault` with the reason, not `running`."""

    class Refusing(NullRobot):
        def _do_activate(self):
            raise HalError("left_arm did not confirm servo on")

    robot = Refusing(config, torque=gravity)
    robot.connect()
    loop = build_loop(config, robot, HoldPlanner(), folder=tmp_path / "r")
    with pytest.raises(HalError, match="servo on"):
        loop.run(0.2)
    meta = load_run(tmp_path / "r").meta
    assert meta["status"] == "fault"
    assert meta["reason"] == "the run could not start: left_arm did not confirm servo on"
