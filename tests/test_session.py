"""Interaction sessions through the real loop: reproducible for a seed, forces bounded, an
induced trained transition that takes hold, models refused that do not fit the robot, and
the interaction's gains stable against the experimenter."""

from __future__ import annotations

import json

import numpy as np
import pytest

from torobo.configs import DEFAULT_MODEL
from torobo.controllers.recording.recorder import load_run
from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.schedule import Schedule
from torobo.tools.interaction.session import SessionSettings, run_session

SHORT = Schedule(first=60, every=100, duration=80, steps=250)  # attempts at steps 60 and 160


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A short session on the bundled model 1: attempts at steps 60 and 160, a small w^i
    (0.003: with the paper's 0.01 the trained models mostly resist the simulated person)."""
    folder = tmp_path_factory.mktemp("session") / "run"
    return run_session(SessionSettings(model=str(DEFAULT_MODEL), w=0.003, schedule=SHORT), folder)


def test_session_induces_a_trained_transition(session):
    """With a small w the experimenter induces a trained transition that the robot then keeps
    playing by itself (the classifier sees the new pattern after the release); the next
    attempt follows on schedule, guided from a cycle boundary after its start."""
    from torobo.tools.interaction.metrics import measure

    assert session.run.status == "completed"
    first, second = session.attempts
    assert first.transition in ("AB", "AC")
    assert first.trained
    for attempt, start in ((first, 60), (second, 160)):
        assert attempt.start == start
        assert attempt.transition is not None
        assert start < attempt.guide_start <= start + session.spec.cycle_length
        assert attempt.release <= start + SHORT.duration
    m, _ = measure(session.folder, session.attempts, session.spec, SHORT.duration)
    assert m.trained
    assert m.success
    assert m.excess_torque > 1.0  # it took a push
    assert abs(m.excess_torque - m.excess_torque_true) < 0.15 * m.excess_torque_true


def test_experimenter_force_is_bounded_and_zero_when_following(session):
    """The hand force never exceeds the limit, and is exactly zero outside the guidance."""
    run = load_run(session.folder)
    force = np.linalg.norm(run.signal("experimenter.force").reshape(-1, 2, 3), axis=2)
    grip = run.signal("experimenter.grip")
    assert force.max() <= session.settings.force_limit + 1e-9
    assert np.all(force[grip == 0] == 0.0)
    assert force[grip > 0].max() > 1.0


def test_session_is_reproducible_for_a_seed(session, tmp_path):
    """The same settings and seed give the same recording, tick for tick."""
    again = run_session(session.settings, tmp_path / "again")
    a, b = load_run(session.folder), load_run(again.folder)
    np.testing.assert_array_equal(a.signal("q"), b.signal("q"))
    np.testing.assert_array_equal(
        a.signal("theta_bar", "planner"), b.signal("theta_bar", "planner")
    )
    assert [x.as_dict() for x in again.attempts] == [x.as_dict() for x in session.attempts]


def test_session_refuses_a_model_taught_at_another_rate(session, tmp_path):
    """A model whose patterns were taught at another planner period is refused before the
    run, saying both periods."""
    from dataclasses import replace

    slow = replace(session.settings, overrides={"control.planner_rate_hz": 5.0})
    with pytest.raises(InteractionError, match=r"taught at 0.1 s per step.*every 0.2 s"):
        run_session(slow, tmp_path / "slow")


def _guided_hold(tmp_path, overrides: dict) -> dict:
    """Guide the hands along two cycles of pattern B while the robot holds home under the
    interaction's target law; the loop's statistics."""
    from torobo.build import build_loop
    from torobo.config import load_robot_config, load_settings, override
    from torobo.configs import INTERACTION
    from torobo.controllers.planners.hold import HoldPlanner
    from torobo.hal.mujoco import Experimenter, HandImpedance, MujocoRobot
    from torobo.pvrnn.checkpoint import load_model
    from torobo.pvrnn.spec import TeachingSpec

    spec = TeachingSpec.from_dict(load_model(DEFAULT_MODEL).spec)
    config = override(
        load_robot_config(SessionSettings(model="").robot),
        {**load_settings(INTERACTION), **overrides},
    )
    robot = MujocoRobot(config)
    robot.connect()
    experimenter = Experimenter(robot, HandImpedance(300.0, 15.0, 40.0))
    path = np.vstack([spec.patterns["B"], spec.patterns["B"], spec.rest[None]])
    experimenter.guide(experimenter.kinematics.path(path), start_time=0.5, release_at_end=True)
    folder = tmp_path / f"guided{len(list(tmp_path.iterdir()))}"
    build_loop(config, robot, HoldPlanner(), folder=folder, mode="lockstep").run(4.5)
    robot.close()
    return json.loads((folder / "run.json").read_text())["stats"]["limiter"]


def test_interaction_gains_do_not_oscillate_against_the_experimenter(tmp_path):
    """Under the interaction's gains a guided arm moves without the ~3.5 Hz oscillation that
    the stronger admittance alpha = 0.9, k_p = 0.004 produces (2.7 times the shoulders'
    steady-state yield; seen as the limiter's speed clamps)."""
    stable = _guided_hold(tmp_path, {})
    unstable = _guided_hold(tmp_path, {"controller.k_p": 0.004, "estimator.alpha": 0.9})
    assert stable["speed"] < 100
    assert unstable["speed"] > 20 * max(stable["speed"], 10)


@pytest.mark.slow
def test_full_length_session_keeps_every_attempt(tmp_path):
    """A session of the paper's length (2200 planner steps) completes with all ten attempts
    on schedule, each made (guided from a cycle boundary, let go before the next) or skipped
    with its reason, and one measure row per attempt."""
    from torobo.tools.interaction.metrics import measure

    result = run_session(SessionSettings(model=str(DEFAULT_MODEL)), tmp_path / "full")
    assert result.run.status == "completed"
    schedule = result.settings.schedule
    assert [a.start for a in result.attempts] == schedule.starts
    nexts = [*schedule.starts[1:], schedule.steps]
    for attempt, following in zip(result.attempts, nexts, strict=True):
        if attempt.transition is None:
            assert attempt.note
            continue
        assert attempt.start < attempt.guide_start <= attempt.start + result.spec.cycle_length
        assert attempt.release < attempt.start + schedule.duration <= following
    rows = measure(result.folder, result.attempts, result.spec, schedule.duration)
    assert len(rows) == 10
