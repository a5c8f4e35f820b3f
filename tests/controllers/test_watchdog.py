"""The loop's watchdogs: each guard on analytic sequences, their settings refused out of their
bounds, and through the real loop: high gains that chatter at the torque limit and an assist
that oscillates past the velocity limit (MuJoCo, lockstep), and a real-time loop that overruns
too often (a fake clock: nothing here depends on the machine's pace)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tests.fake_time import FakeTime
from torobo.build import build_loop
from torobo.config import load_robot_config, override
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.recording.recorder import load_run
from torobo.controllers.recording.ticks import PHASES
from torobo.controllers.runtime.clock import WallClock
from torobo.controllers.runtime.watchdog import OverrunShare, Overspeed, TorqueChatter
from torobo.hal.backends import make_robot
from torobo.hal.errors import ConfigError
from torobo.hal.robot import LifecycleState
from torobo.hal.testing import NullRobot

NAMES = ("a", "b", "c")
ELBOW = "right_arm/joint_4"
WHEN = r" \(at (\d+\.\d{3}) s into the run, device time (\d+\.\d{3}) s\)$"


@pytest.fixture(scope="module")
def config():
    return load_robot_config(DEFAULT_ROBOT)


# -- each guard alone ----------------------------------------------------------------------
def _chatter(torques, max_reversals=3, window=10):
    guard = TorqueChatter(np.array([10.0, 20.0, 30.0]), max_reversals, window, 1e-3, NAMES)
    for tick, u in enumerate(torques):
        reason = guard.update(tick, np.array(u, dtype=float))
        if reason is not None:
            return tick, reason
    return None


def test_chatter_counts_reversals_between_the_limits_within_the_window():
    """Joint b at +20, -20, +20, -20, +20 N m: the 4th reversal (tick 4) is more than 3 within
    10 ticks; ticks off the limits in between do not matter, the other joints stay quiet."""
    seq = [[0, s * 20.0, 29.9] for s in (1, -1, 1, -1, 1)]
    tick, reason = _chatter(seq)
    assert tick == 4
    assert reason == (
        "b chatters at its torque limit: the command reversed between +20 and -20 N m 4 times "
        "within 0.01 s (more than safety.max_torque_reversals = 3); lower the joint's gains"
    )
    spaced = [[0, 20.0, 0], [0, 5.0, 0], [0, -20.0, 0], [0, 0, 0]] * 3
    assert _chatter(spaced)[0] == 8  # reversals at ticks 2, 4, 6, 8: 4 within 10 ticks


def test_chatter_forgets_reversals_older_than_the_window():
    """A reversal every 4 ticks is at most 3 within a window of 10 ticks, however long it
    lasts; saturation in one direction, or at less than the limit, is no reversal."""
    bang = [[10.0 if (k // 4) % 2 else -10.0, 0, 0] for k in range(400)]
    assert _chatter(bang) is None
    assert _chatter([[0, 20.0, -30.0]] * 50) is None
    assert _chatter([[s * 9.99, 0, 0] for s in (1, -1) * 50]) is None
    assert _chatter([[s * 9.99, 0, 0] for s in (1, -1) * 50], max_reversals=1) is None


def _overspeed(speeds, max_ticks=2, factor=1.0):
    guard = Overspeed(np.array([1.0, 2.0, 3.0]), factor, max_ticks, NAMES)
    for tick, v in enumerate(speeds):
        reason = guard.update(np.array(v, dtype=float))
        if reason is not None:
            return tick, reason
    return None


def test_overspeed_faults_after_the_stated_ticks_in_a_row():
    """Joint c beyond 3 rad/s (either sign) for 3 ticks in a row, more than 2: a fault at the
    third, naming the joint, its fastest speed and its limit; a run broken by one tick within
    the limit starts again."""
    tick, reason = _overspeed([[0, 0, 3.5], [0, 0, -4.5], [0, 0, 3.1]])
    assert tick == 2
    assert reason == (
        "c moved faster than 1 x its velocity_limit 3 rad/s for 3 ticks in a row (more than "
        "safety.max_overspeed_ticks = 2), at up to 4.5 rad/s (1.5 x the limit)"
    )
    broken = [[0, 0, 3.5], [0, 0, 3.5], [0, 0, 3.0], [0, 0, 3.5], [0, 0, 3.5]]
    assert _overspeed(broken) is None
    assert _overspeed([[1.0, -2.0, 3.0]] * 100) is None  # at the limit is not beyond it
    assert _overspeed([[0, 2.1, 0]], max_ticks=0)[1].startswith("b moved faster")
    assert _overspeed([[0, 0, 4.4]] * 100, factor=1.5) is None  # within 1.5 x 3 rad/s
    tick, reason = _overspeed([[0, 0, 4.6]] * 100, factor=1.5)
    assert (tick, reason[:40]) == (2, "c moved faster than 1.5 x its velocity_l")


def test_overrun_share_is_judged_over_the_last_window_of_ticks():
    """A window of 100 periods, 20 % allowed: 20 overran ticks of 100 pass, 21 do not; ticks
    that skipped periods count as ticks (a tick every 5 periods, each overrunning, is 20 of
    20); it is judged from a tenth of the first window on, over the ticks so far, so that a
    short run overrunning 55 of its 56 ticks faults too (from its 20th tick: fewer say too
    little)."""
    guard = OverrunShare(0.2, 100, 1e-3)
    for period in range(300):
        assert guard.update(period, period % 5 == 4) is None  # 20 of 100 (at most 20 %)
    assert guard.update(300, True) == (  # 21 of the last 100 (periods 201-300)
        "the loop cannot keep its rate: 21 of the 100 ticks of the last 0.1 s overran their "
        "period (more than safety.max_overrun_share = 0.2)"
    )
    late = OverrunShare(0.2, 100, 1e-3)
    reasons = [late.update(period, True) for period in range(0, 200, 5)]
    assert reasons[:19] == [None] * 19  # periods 0-90: fewer than 20 ticks so far
    assert reasons[19] == (
        "the loop cannot keep its rate: 20 of the 20 ticks of the last 0.096 s overran their "
        "period (more than safety.max_overrun_share = 0.2)"
    )
    short = OverrunShare(0.2, 1000, 1e-3)  # 56 ticks, each after the first 18 periods late
    reasons = [short.update(18 * k, k > 0) for k in range(56)]
    assert reasons[:19] == [None] * 19
    assert reasons[19] == (  # at period 342, not after the first second (period 999)
        "the loop cannot keep its rate: 19 of the 20 ticks of the last 0.343 s overran their "
        "period (more than safety.max_overrun_share = 0.2)"
    )


# -- settings ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("max_torque_reversals", 0, "Input should be greater than or equal to 1"),
        ("max_torque_reversals", 101, "Input should be less than or equal to 100"),
        ("chatter_window_s", 0.001, "Input should be greater than or equal to 0.01"),
        ("chatter_window_s", 5.0, "Input should be less than or equal to 2"),
        ("max_overspeed_ticks", -1, "Input should be greater than or equal to 0"),
        ("max_overspeed_ticks", 51, "Input should be less than or equal to 50"),
        ("overspeed_factor", 0.9, "Input should be greater than or equal to 1"),
        ("overspeed_factor", 3.5, "Input should be less than or equal to 3"),
        ("max_overrun_share", 0.6, "Input should be less than or equal to 0.5"),
        ("max_overrun_share", float("nan"), "Input should be a finite number"),
        ("overrun_window_s", 0.01, "Input should be greater than or equal to 0.1"),
        ("overrun_window_s", 11.0, "Input should be less than or equal to 10"),
    ],
)
def test_watchdog_settings_out_of_their_bounds_are_refused(config, key, value, message):
    """No value switches a watchdog off: each bound is refused outside its range, naming it."""
    with pytest.raises(ConfigError, match=rf"safety\.{key}: {message}"):
        override(config, {f"safety.{key}": value})


def test_chatter_bound_that_cannot_happen_in_its_window_is_refused(config):
    """More reversals than the window has ticks could never trip: refused with both named."""
    with pytest.raises(ConfigError) as info:
        override(config, {"safety.chatter_window_s": 0.05, "safety.max_torque_reversals": 50})
    assert (
        "safety.max_torque_reversals: 50 reversals cannot happen within chatter_window_s "
        "0.05 s (50 ticks at 1000 Hz); allow fewer or widen the window"
    ) in str(info.value)


# -- through the loop ----------------------------------------------------------------------
def _run(config, folder, seconds, before=None, fast=True):
    robot = make_robot(config)
    robot.connect()
    if before is not None:
        before(robot)
    loop = build_loop(config, robot, HoldPlanner(), folder=folder)
    loop.fast = fast
    result = loop.run(seconds)
    state = robot.state
    robot.close()
    return result, state


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "reference"])
def test_high_gains_chattering_at_the_torque_limit_fault(tmp_path, config, fast):
    """A derivative gain 200 times the bundled one makes the elbow's torque command bang
    between its limits from the first ticks: a fault naming the joint, the count and the
    window, at its run and device time; the robot holds, the hold is recorded."""
    chattering = override(config, {f"joints.{ELBOW}.pid.kd": 5000.0})
    result, _ = _run(chattering, tmp_path / "run", 1.0, fast=fast)
    assert result.status == "fault"
    message = (
        f"{ELBOW} chatters at its torque limit: the command reversed between +75 and -75 N m "
        "11 times within 0.5 s (more than safety.max_torque_reversals = 10); lower the "
        "joint's gains"
    )
    assert result.reason.startswith(message)
    run_time, device_time = re.search(WHEN, result.reason).groups()
    ticks = load_run(tmp_path / "run").ticks
    fault = int(np.argmax(ticks["phase"] == PHASES["fault"]))
    assert float(run_time) == pytest.approx((fault - 1) * 1e-3)  # the tick before the hold
    assert float(device_time) == pytest.approx(ticks["time"][fault - 1], abs=5e-4)
    assert result.fault_time == pytest.approx(ticks["time"][fault - 1])
    command = ticks[f"command.{ELBOW}"][:fault]
    assert np.sum(np.abs(np.diff(np.sign(command[np.abs(command) >= 75.0]))) == 2) == 11


def test_oscillating_assist_faults_on_the_velocity_limit(tmp_path, config):
    """The interaction's torque assist at c = 20 (not 6) with its damping and resonance damping
    off and a bound of 75 N m: a short push starts an oscillation of the elbow past its
    2.5 rad/s: a fault naming joint, speed and limit after 6 ticks beyond it."""
    from torobo.tools.bench.backdrive import interaction_config
    from torobo.tools.interaction.session import SessionSettings

    settings = {
        "controller.assist": 20.0,
        "controller.assist_limit": 75.0,
        "controller.damping": 0.0,
        "controller.resonance_damping": 0.0,
    }
    assisted = interaction_config(SessionSettings(model="").robot, settings)

    def push(robot):
        robot.apply_joint_torque(ELBOW, 5.0, duration=0.05, start=0.1)

    result, state = _run(assisted, tmp_path / "run", 2.0, before=push)
    assert result.status == "fault"
    assert state is LifecycleState.FAULT
    assert re.fullmatch(
        rf"{ELBOW} moved faster than 1.5 x its velocity_limit 2.5 rad/s for 6 ticks in a row "
        r"\(more than safety.max_overspeed_ticks = 5\), at up to (\d\.\d+) rad/s "
        r"\((\d\.\d) x the limit\)" + WHEN,
        result.reason,
    )
    ticks = load_run(tmp_path / "run").ticks
    fault = int(np.argmax(ticks["phase"] == PHASES["fault"]))
    dq = ticks[f"dq.{ELBOW}"][:fault]
    assert np.all(np.abs(dq[-6:]) > 1.5 * 2.5)
    assert dq.min() < -0.1 < 0.1 < dq.max()  # it swung both ways: an oscillation



def _overrunning(config, every: int, seconds: float):
    """A real-time loop on a fake clock where every `every`-th tick takes 1.5 periods (it
    overruns and the period it ran into is skipped)."""
    fake = FakeTime()

    class Slow:
        signals = ()

        def __call__(self, tick):
            if tick.index % every == 0:
                fake.t += 1.5e-3

    robot = NullRobot(config)
    robot.connect()
    loop = build_loop(config, robot, HoldPlanner(), hooks=[Slow()])
    loop.clock = WallClock(1e-3, now=fake.now, sleep=fake.sleep)
    return loop.run(seconds), robot


def test_realtime_loop_overrunning_too_often_faults(config):
    """Every 3rd tick overruns: a third of the ticks, more than 20 %, a fault when the share is
    first judged (a tenth of the 1 s window) saying so; every 10th tick (a tenth) is not."""
    result, robot = _overrunning(config, 3, 3.0)
    assert result.status == "fault"
    match = re.fullmatch(
        r"the loop cannot keep its rate: (\d+) of the (\d+) ticks of the last 0.1 s overran "
        r"their period \(more than safety.max_overrun_share = 0.2\)" + WHEN,
        result.reason,
    )
    overran, ticks = int(match[1]), int(match[2])
    assert ticks == 75  # 3 ticks every 4 periods
    assert overran == 25
    assert float(match[3]) == pytest.approx(0.099, abs=2e-3)
    assert robot.state is LifecycleState.FAULT
    fine, _ = _overrunning(config, 10, 3.0)
    assert fine.status == "completed", fine.reason
    assert fine.stats.overruns > 250
