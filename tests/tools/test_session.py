"""Interaction sessions through the real loop: reproducible for a seed, forces bounded, an
induced trained transition that takes hold at the paper's w^i and takes more torque at a
larger one, models refused that do not fit the robot, the interaction's control stable
against the stiffest partner of the back-drive sweep, and a compact recording that gives the
same measures and figures as a full one in a fraction of its size."""

from __future__ import annotations

import json
from dataclasses import replace

import imageio.v3 as iio
import numpy as np
import pytest

from torobo.configs import DEFAULT_MODEL
from torobo.controllers.recording.recorder import load_run
from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.schedule import Schedule
from torobo.tools.interaction.session import SessionSettings, run_session

pytestmark = pytest.mark.integration

SHORT = Schedule(first=60, every=100, duration=80, steps=250)  # attempts at steps 60 and 160


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A short session on the bundled model 1 at the paper's w^i = 0.01: attempts at steps 60
    and 160."""
    folder = tmp_path_factory.mktemp("session") / "run"
    settings = SessionSettings(model=str(DEFAULT_MODEL), w=0.01, schedule=SHORT, record="full")
    return run_session(settings, folder)


def test_session_induces_a_trained_transition(session):
    """At w^i = 0.01 the experimenter induces a trained transition that the robot then keeps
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
    assert m.excess_torque > 0.5  # it took a push
    assert m.follow_cycles is not None
    assert m.follow_cycles <= 2  # the prediction followed within two guided cycles
    assert m.peak_force >= m.transition_force > 0.0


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


def test_compact_recording_gives_the_same_measures_and_figures(session, tmp_path):
    """The same session recorded `compact`: every measure of every attempt and both figures
    are identical to the full recording's, its ticks table keeps the control rate, its
    decimated table every signal at 100 Hz in float32, and it takes under an eighth of the
    space."""
    from torobo.tools.interaction.figures import comparison, time_development
    from torobo.tools.interaction.metrics import measure
    from torobo.tools.interaction.session import session_key

    key = session_key("model1", 0.01, session.settings.condition)
    folders = {"full": tmp_path / "full" / key, "compact": tmp_path / "compact" / key}
    folders["full"].parent.mkdir()
    folders["full"].symlink_to(session.folder)
    compact = run_session(replace(session.settings, record="compact"), folders["compact"])
    rows, images = {}, {}
    for level, folder in folders.items():
        found = measure(folder, compact.attempts, compact.spec, SHORT.duration)
        rows[level] = [
            {
                "model": "model1",
                "session": key,
                "w": 0.01,
                "condition": session.settings.condition,
                **m.as_row(),
            }
            for m in found
        ]
        comparison(rows[level], "w", tmp_path / f"{level}_comparison.png", "Experiment 1")
        time_development(
            folder.parent, rows[level], "w", tmp_path / f"{level}_time.png", SHORT.duration
        )
        images[level] = [iio.imread(tmp_path / f"{level}_{n}.png") for n in ("comparison", "time")]
    assert [a.as_dict() for a in compact.attempts] == [a.as_dict() for a in session.attempts]
    assert json.dumps(rows["compact"]) == json.dumps(rows["full"])  # NaN equal to NaN
    for a, b in zip(images["compact"], images["full"], strict=True):
        np.testing.assert_array_equal(a, b)
    full, small = load_run(session.folder), load_run(compact.folder)
    assert small.meta["recording"] == "compact"
    assert len(small.ticks) == len(full.ticks)
    every = round(0.01 / full.meta["control_period_s"])
    assert len(small.tables["decimated"]) == -(-len(full.ticks) // every)
    assert small.tables["decimated"].dtype["q." + full.meta["joint_names"][0]] == np.float32
    np.testing.assert_array_equal(
        small.signal("q", "decimated"), full.signal("q")[::every].astype(np.float32)
    )
    sizes = {
        level: sum(f.stat().st_size for f in run.folder.iterdir())
        for level, run in (("full", full), ("compact", small))
    }
    assert sizes["compact"] < sizes["full"] / 8, sizes


def test_session_refuses_a_model_taught_at_another_rate(session, tmp_path):
    """A model whose patterns were taught at another planner period is refused before the
    run, saying both periods."""
    slow = replace(session.settings, overrides={"control.planner_rate_hz": 5.0})
    with pytest.raises(InteractionError, match=r"taught at 0.1 s per step.*every 0.2 s"):
        run_session(slow, tmp_path / "slow")


def test_a_transition_takes_more_torque_at_a_larger_meta_prior(session, tmp_path):
    """The same first attempt (same model, seed and schedule) at w^i = 0.1: the robot's
    intention holds on longer and the transition takes more excess torque than at 0.01."""
    from torobo.tools.interaction.metrics import measure

    strong = run_session(replace(session.settings, w=0.1), tmp_path / "strong")
    weak_row = measure(session.folder, session.attempts, session.spec, SHORT.duration)[0]
    strong_row = measure(strong.folder, strong.attempts, strong.spec, SHORT.duration)[0]
    assert strong_row.transition == weak_row.transition
    assert strong_row.excess_torque > 1.5 * weak_row.excess_torque


def test_interaction_control_is_stable_against_the_stiffest_partner(tmp_path):
    """The back-drive sweep's extreme partner (3000 N/m, 5 N s/m: stiff and barely damped)
    drags the compliant arm along pattern A: no oscillation (the hands' velocity power above
    2 Hz stays low), no speed clamp, and the drag force within the goals."""
    from torobo.controllers.planners.hold import HoldPlanner
    from torobo.pvrnn.spec import paper_spec
    from torobo.tools.bench.backdrive import (
        GUIDE_START_S,
        OSCILLATION_SHARE,
        Partner,
        interaction_config,
        measure,
        pattern_cycles,
    )

    config = interaction_config(SessionSettings(model="").robot, {"controller.k_r": 0.0})
    result = measure(
        config,
        HoldPlanner(),
        pattern_cycles(paper_spec(), "A"),
        Partner(3000.0, 5.0),
        GUIDE_START_S,
        tmp_path / "drag",
    )
    assert result["status"] == "completed"
    assert result["high_frequency_share"] < OSCILLATION_SHARE
    assert not result["oscillating"]
    assert result["speed_clamps"] == 0
    assert result["mean_hand_force"] < 5.0
    assert result["peak_hand_force"] < 12.0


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
