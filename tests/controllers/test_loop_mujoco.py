"""The control loop on the simulated robot: pushes yield or are resisted according to the
gains while the estimate tracks the true external torque, the replay planner tracks a
sinusoid, a fault holds the posture, and real-time pacing by the simulation runs."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.build import build_loop
from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.planners.replay import ReplayPlanner
from torobo.controllers.recording.recorder import load_run
from torobo.controllers.recording.ticks import PHASES
from torobo.hal.backends import make_robot

pytestmark = pytest.mark.integration

ELBOW = "right_arm/joint_4"
DT = 1e-3


@pytest.fixture(scope="module")
def config():
    return load_robot_config(DEFAULT_ROBOT)


def _with(config, **sections):
    """A copy of config with fields of its sections replaced: _with(c, controller={...})."""
    update = {}
    for name, fields in sections.items():
        section = getattr(config, name)
        if name == "backend":
            fields = {"mujoco": section.mujoco.model_copy(update=fields)}
        update[name] = section.model_copy(update=fields)
    return config.model_copy(update=update)


def _run(config, planner, seconds, folder, before=None):
    robot = make_robot(config)
    robot.connect()
    if before is not None:
        before(robot)
    result = build_loop(config, robot, planner, folder=folder).run(seconds)
    robot.close()
    return result, load_run(folder)


def _push(robot):
    robot.apply_joint_torque(ELBOW, 10.0, duration=1.0, start=0.3)


def _tracking_error(run, joint, delay_s):
    """RMS of estimate minus the true torque delayed by `delay_s`, over the push."""
    est, true = run.ticks[f"tau_ext.{joint}"], run.ticks[f"tau_ext_true.{joint}"]
    lag = round(delay_s / DT)
    window = slice(round(0.35 / DT), round(1.3 / DT))
    return float(np.sqrt(np.mean((est[lag:][window] - true[: len(true) - lag][window]) ** 2)))


@pytest.mark.parametrize("method", ["rnea", "momentum"])
def test_push_yields_with_k_p_and_estimate_tracks(tmp_path, config, method):
    """Hold planner, k_r = 0, k_p > 0: a 10 N m push on the right elbow for 1 s moves it in
    the push's direction, helped by the target leading the joint by k_p e~ (more than twice
    as far as the push alone would against the damping), the estimate tracks the true
    torque, and the elbow stays where it was left after the release."""
    k_p = 0.004
    c = _with(config, controller={"k_r": 0.0, "k_p": k_p}, estimator={"method": method})
    result, run = _run(c, HoldPlanner(), 2.0, tmp_path / "run", before=_push)
    assert result.status == "completed"
    q = run.ticks[f"q.{ELBOW}"]
    assert q[round(0.29 / DT)] == pytest.approx(1.2, abs=0.01)
    lead = run.ticks[f"target_raw.{ELBOW}"] - q
    e = run.ticks[f"e_filtered.{ELBOW}"]
    np.testing.assert_allclose(lead[400:1000], k_p * e[400:1000], atol=1e-9)  # Eq. target
    assert np.median(e[400:1000]) > 9.0
    moved = q[round(1.3 / DT)] - q[round(0.3 / DT)]
    assert moved > 2 * 10.0 / 24.0  # the push alone against kd = 24 N m s/rad: 0.42 rad
    assert abs(q[-1] - q[round(1.5 / DT)]) < 0.05  # and stays after the release
    assert np.median(run.ticks[f"tau_ext.{ELBOW}"][350:1300]) == pytest.approx(10.0, abs=0.3)
    assert _tracking_error(run, ELBOW, 0.016) < 0.5  # 5% of the push


def test_push_resisted_and_returns_with_k_p_zero(tmp_path, config):
    """k_r = 1, k_p = 0: the same push deflects the elbow only by about push/kp, and the
    elbow returns home after the release."""
    result, run = _run(config, HoldPlanner(), 2.0, tmp_path / "run", before=_push)
    assert result.status == "completed"
    q = run.ticks[f"q.{ELBOW}"] - 1.2
    assert 0.01 < q[300:1300].max() < 0.06  # 10 N m / 350 N m/rad = 0.029 rad
    assert abs(q[-1]) < 0.002  # back home
    assert _tracking_error(run, ELBOW, 0.016) < 0.5


def test_hand_push_estimate_matches_jacobian_torque(tmp_path, config):
    """A 20 N downward force on the right hand: the estimate of every right-arm joint
    matches the true joint torque J^T F within 0.3 N m once settled."""

    def push(robot):
        robot.apply_wrench(np.array([0.0, 0.0, -20.0]), site="right_arm/hand", start=0.3)

    result, run = _run(config, HoldPlanner(), 1.0, tmp_path / "run", before=push)
    assert result.status == "completed"
    arm = [j for j in config.joint_names if j.startswith("right_arm")]
    est = np.column_stack([run.ticks[f"tau_ext.{j}"][600:] for j in arm])
    true = np.column_stack([run.ticks[f"tau_ext_true.{j}"][600:] for j in arm])
    assert np.abs(true).max() > 5.0
    np.testing.assert_allclose(np.median(est, axis=0), np.median(true, axis=0), atol=0.3)


def test_replay_tracks_half_hertz_sinusoid(tmp_path, config):
    """The replay planner makes the four planner joints track a 0.5 Hz sinusoid (20 planner
    steps per cycle, as in the paper): RMS error below 0.02 rad at the best lag, lag below
    0.15 s (one planner period plus the PID's)."""
    idx = config.planner_indices
    home = config.joint_array("home")[idx]
    amplitude = np.array([0.4, 0.3, 0.4, 0.3])
    steps = np.arange(50)
    traj = home + amplitude * np.sin(2 * np.pi * 0.5 * steps * 0.1)[:, None]
    result, run = _run(config, ReplayPlanner(traj), 5.0, tmp_path / "run")
    assert result.status == "completed"
    t = run.ticks["time"]
    q = run.signal("q")[:, idx]
    ref = home + amplitude * np.sin(2 * np.pi * 0.5 * t)[:, None]
    start = round(1.0 / DT)
    errors = []
    for lag in range(0, 200, 5):
        e = q[start + lag :] - ref[start : len(t) - lag]
        errors.append(np.sqrt(np.mean(e**2, axis=0)))
    errors = np.array(errors)
    best = errors.max(axis=1).argmin()
    assert best * 5 * DT < 0.15
    assert np.all(errors[best] < 0.02)


def test_nan_planner_output_holds_posture_in_simulation(tmp_path, config):
    """A NaN from the planner faults the run; the simulated robot's safe hold keeps the
    joints near the posture of the fault while the loop records it."""

    class Broken:
        def reset(self, theta):
            self.theta, self.k = theta, 0

        def step(self, theta):
            self.k += 1
            return self.theta + (np.nan if self.k == 4 else 0.0)

        def diagnostics(self):
            return {}

    result, run = _run(config, Broken(), 2.0, tmp_path / "run")
    assert result.status == "fault"
    assert "non-finite target" in result.reason
    fault = run.ticks["phase"] == PHASES["fault"]
    assert fault.sum() == 500
    q = run.signal("q")
    np.testing.assert_allclose(q[fault], np.tile(q[np.argmax(fault)], (500, 1)), atol=0.06)


def test_realtime_pacing_by_the_simulation(tmp_path, config):
    """With realtime pacing the simulation paces the loop (DeviceClock): the planner runs in
    its thread, and every period is either ticked or counted skipped. Load-proof: on a
    machine too busy to keep 1 kHz the overrun watchdog ends the run (as it must on a real
    robot), so the run either completes or stops on that fault, never on another."""
    c = _with(config, backend={"pacing": "realtime"})
    result, run = _run(c, HoldPlanner(), 0.3, tmp_path / "run")
    assert run.meta["mode"] == "realtime"
    s = result.stats
    assert s.ticks + s.skipped_periods == s.periods
    if result.status == "fault":
        assert "the loop cannot keep its rate" in result.reason, result.reason
        assert s.overruns > 0
        return
    assert result.status == "completed", result.reason
    assert 300 <= s.periods <= 300 + s.skipped_periods
    assert s.planner_steps + s.planner_misses >= 2
