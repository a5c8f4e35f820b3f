"""Kinaesthetic interaction in simulation: the experimenter's schedule and transition choice,
sessions through the real loop (reproducible for a seed, forces bounded, an induced trained
transition that takes hold), the statistics, and the demo and teach commands end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from torobo.configs import DEFAULT_MODEL
from torobo.controllers.recording.recorder import load_run
from torobo.pvrnn import dataset
from torobo.pvrnn.spec import paper_spec
from torobo.tools.cli import main
from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.schedule import Schedule, TransitionChooser, label, transitions
from torobo.tools.interaction.session import SessionSettings, run_session
from torobo.tools.interaction.statistics import _holm, summarize

SHORT = Schedule(first=60, every=100, duration=80, steps=250)  # attempts at steps 60 and 160


def test_paper_schedule_has_ten_attempts():
    """Attempts every 200 planner steps from step 200 over 2200 steps: ten of them."""
    assert Schedule().starts == list(range(200, 2001, 200))


def test_schedule_rejects_impossible_timing():
    """Attempts that overlap (or leave no step to let go), or that do not fit in the session,
    are refused with the reason."""
    with pytest.raises(InteractionError, match=r"every 100 steps cannot last 100"):
        Schedule(first=100, every=100, duration=100)
    with pytest.raises(InteractionError, match=r"no room for an attempt of 100 steps"):
        Schedule(first=200, every=200, duration=100, steps=250)


def test_transitions_follow_the_pfsm():
    """Trained transitions are the PFSM's (the paper's AB AC BD CD DA), untrained ones their
    reverses (AD DB DC BA CA)."""
    options = transitions(paper_spec())
    assert sorted(label(t) for t in options["trained"]) == ["AB", "AC", "BD", "CD", "DA"]
    assert sorted(label(t) for t in options["untrained"]) == ["AD", "BA", "CA", "DB", "DC"]


def test_transition_choice_takes_turns():
    """From A the trained transitions alternate between B and C; from D the untrained ones
    too; B leads to D (trained) and A (untrained); an unknown condition is refused."""
    options = transitions(paper_spec())
    trained, untrained = (
        TransitionChooser("trained", options),
        TransitionChooser("untrained", options),
    )
    assert [label(trained.next("A")) for _ in range(3)] == ["AB", "AC", "AB"]
    assert label(trained.next("B")) == "BD"
    assert [label(untrained.next("D")) for _ in range(2)] == ["DB", "DC"]
    assert label(untrained.next("B")) == "BA"
    with pytest.raises(InteractionError, match="condition `curious`"):
        TransitionChooser("curious", options)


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


def test_summary_statistics():
    """Experiment 1's Kruskal-Wallis and Holm-corrected pairwise Mann-Whitney tests and
    Experiment 2's tests are those of scipy on the same samples."""
    rng = np.random.default_rng(0)
    rows = []
    for w, shift in ((0.01, 0.0), (0.05, 1.0), (0.1, 2.0)):
        for k in range(10):
            rows.append(
                {
                    "model": "m",
                    "w": w,
                    "condition": "trained",
                    "transition": "AB",
                    "start": k,
                    "success": k % 3 != 0,
                    "note": "",
                    **{
                        name: float(rng.normal(shift, 1.0))
                        for name in (
                            "excess_torque",
                            "prediction_error",
                            "kl_layer1",
                            "kl_layer2",
                            "excess_torque_true",
                            "hand_force",
                        )
                    },
                }
            )
    s = summarize(1, rows)
    x = [[r["excess_torque"] for r in rows if r["w"] == w] for w in (0.01, 0.05, 0.1)]
    assert s["tests"]["excess_torque"]["kruskal_wallis"]["p"] == pytest.approx(
        stats.kruskal(*x).pvalue
    )
    raw = [stats.mannwhitneyu(x[i], x[j]).pvalue for i, j in ((0, 1), (0, 2), (1, 2))]
    assert list(s["tests"]["excess_torque"]["mann_whitney_holm"].values()) == pytest.approx(
        _holm(raw)
    )
    assert s["conditions"]["0.01"]["attempts"] == 10
    assert s["conditions"]["0.01"]["succeeded"] == 6
    for r in rows:
        r["condition"] = "trained" if r["w"] == 0.01 else "untrained"
    s2 = summarize(2, [r for r in rows if r["w"] != 0.05])
    assert "fisher_exact" in s2["tests"]["success"]


def test_holm_adjustment():
    """Holm's step-down adjustment on a textbook example."""
    assert _holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])


def test_demo_completes_on_a_reduced_setting(tmp_path, capsys):
    """`torobo demo` on a short schedule writes the attempts, the summary and the figures."""
    out = tmp_path / "demo"
    args = [
        "demo",
        "--steps",
        "120",
        "--first",
        "50",
        "--every",
        "70",
        "--duration",
        "60",
        "--w",
        "0.01",
        "--out",
        str(out),
        "--no-video",
    ]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sessions"] == 1
    assert (out / "attempts.csv").read_text().count("\n") == 2  # header and one attempt
    assert (out / "experiment1.png").stat().st_size > 10_000
    assert (out / "time_development.png").stat().st_size > 10_000
    out_text = capsys.readouterr().out
    assert f"{summary['conditions']['0.01']['succeeded']}/1" in out_text


def test_teach_records_data_that_trains(tmp_path):
    """`torobo teach` moves the compliant robot through the scripted cycles and saves teaching
    data that loads and trains."""
    data_file = tmp_path / "taught.npz"
    assert main(["teach", "--patterns", "AB", "--out", str(data_file)]) == 0
    data = dataset.load(data_file)
    assert data.angles.shape == (1, 40, 4)
    assert data.cycle_labels.tolist() == [[0, 1]]
    run = tmp_path / "run"
    assert (
        main(["train", str(data_file), "--out", str(run), "--epochs", "2", "--layers", "8:2:2"])
        == 0
    )
    assert (run / "model.safetensors").is_file()


def test_experiment_refuses_bad_inputs_before_running(tmp_path, capsys):
    """A missing model, repeated meta-priors, or several for Experiment 2 are refused with one
    line before any session runs."""
    cases = [
        (["experiment", "1", "--models", str(tmp_path / "none")], "no such checkpoint"),
        (["experiment", "1", "--w", "0.01", "0.01"], "--w [0.01, 0.01]: each value once"),
        (["experiment", "2", "--w", "0.01", "0.1"], "experiment 2 runs at one w^i"),
        (["demo", "--every", "50", "--duration", "60"], "every 50 steps cannot last 60"),
    ]
    for args, message in cases:
        assert main([*args, "--out", str(tmp_path / "x")]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_teach_rejects_unknown_patterns(tmp_path, capsys):
    """A pattern letter the spec does not have is refused, naming the spec's patterns."""
    assert main(["teach", "--patterns", "AXB", "--out", str(tmp_path / "t.npz")]) == 2
    assert "use the spec's patterns A, B, C, D" in capsys.readouterr().err


def test_video_of_a_session(tmp_path):
    """The video recorder films the robot with the experimenter's hands marked and writes an
    MP4 (skipped where this machine has no OpenGL for offscreen rendering)."""
    from torobo.hal.errors import RenderingUnavailableError
    from torobo.tools.interaction.video import VideoRecorder

    recorders = []

    def film(robot, experimenter):
        recorders.append(
            VideoRecorder(
                robot,
                experimenter,
                control_rate_hz=1000.0,
                planner_every=100,
                fps=5,
                size=(160, 120),
                start=50,
                stop=70,
            )
        )
        return recorders

    settings = SessionSettings(
        model=str(DEFAULT_MODEL), schedule=Schedule(first=50, every=40, duration=30, steps=80)
    )
    try:
        run_session(settings, tmp_path / "run", extra_hooks=film)
    except RenderingUnavailableError as exc:
        pytest.skip(f"no offscreen rendering here: {exc}")
    (recorder,) = recorders
    assert len(recorder.frames) == 11  # steps 50..70 at 5 frames per second (0.2 s)
    assert recorder.frames[0].shape == (120, 160, 3)
    assert recorder.save(tmp_path / "v.mp4").stat().st_size > 1000


def test_run_command_drives_the_robot_with_the_pvrnn(tmp_path):
    """`torobo run --planner pvrnn` runs the bundled model through the loop and records its
    diagnostics per planner step."""
    out = tmp_path / "run"
    assert (
        main(["run", "--duration", "1.0", "--out", str(out), "--quiet", "--planner", "pvrnn"]) == 0
    )
    run = load_run(out)
    assert run.planner.shape[0] == 10
    assert np.all(np.isfinite(run.signal("prediction_error", "planner")))


def test_demo_without_opengl_runs_without_video(tmp_path):
    """Where offscreen rendering is unavailable, the demo says so and runs without a video."""
    import os
    import subprocess
    import sys

    out = tmp_path / "demo"
    env = {**os.environ, "MUJOCO_GL": "disable"}
    args = [
        "demo",
        "--steps",
        "70",
        "--first",
        "40",
        "--every",
        "40",
        "--duration",
        "30",
        "--w",
        "0.01",
        "--out",
        str(out),
    ]
    done = subprocess.run(
        [sys.executable, "-m", "torobo.tools", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "no video: offscreen rendering needs OpenGL" in done.stdout
    assert not (out / "video.mp4").exists()
    assert (out / "summary.json").is_file()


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
