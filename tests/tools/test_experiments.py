"""The experiments end to end through the command line: the demo on a reduced setting, with
and without OpenGL, bad inputs refused before any session runs, and the attempts of an
experiment as a sweep those of its sessions."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import pytest

from torobo.configs import PAPER_MODELS
from torobo.tools.cli import main
from torobo.tools.interaction.induction import Inducer
from torobo.tools.interaction.metrics import measure
from torobo.tools.interaction.schedule import Schedule
from torobo.tools.interaction.session import SessionSettings, run_session

pytestmark = pytest.mark.integration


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
    assert f"figures: {out / 'experiment1.png'}, {out / 'time_development.png'};" in out_text


def test_demo_whose_sessions_fail_exits_1_saying_which_and_why(tmp_path, capsys, monkeypatch):
    """Every session of the demo ends in a fault (the experimenter's hook breaks at tick 30):
    exit 1, each session named with its fault and the recording, and no figure listed, since
    none was written."""

    def slipping(self, tick):
        if tick.index == 30:
            raise RuntimeError("the experimenter's hand slipped")
        return {}

    monkeypatch.setattr(Inducer, "__call__", slipping)
    out = tmp_path / "demo"
    args = ["demo", "--steps", "30", "--first", "5", "--every", "20", "--duration", "10"]
    assert main([*args, "--w", "0.01", "0.1", "--no-video", "--out", str(out)]) == 1
    text = capsys.readouterr().out
    for name in ("model_w0.01_trained", "model_w0.1_trained"):
        assert (
            f"failed: session {name}: SessionFaultError: the session ended in a fault at "
            "t=0.030 s: internal error in the control tick: RuntimeError: the experimenter's "
            "hand slipped (at 0.030 s into the run, device time 0.030 s) "
            f"(recorded in {out / 'sessions' / name})\n"
        ) in text
    assert "figures: none (no attempt made a transition)" in text
    assert ".png" not in text
    assert not list(out.glob("*.png"))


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


def test_experiment_refuses_bad_inputs_before_running(tmp_path, capsys):
    """A missing model, repeated meta-priors, several for Experiment 2, or fewer than one seed
    are refused with one line before any session runs."""
    cases = [
        (["experiment", "1", "--seeds", "0"], "--seeds 0: at least 1 session per model and"),
        (["experiment", "1", "--models", str(tmp_path / "none")], "no such checkpoint"),
        (["experiment", "1", "--w", "0.01", "0.01"], "--w [0.01, 0.01]: each value once"),
        (["experiment", "2", "--w", "0.01", "0.1"], "experiment 2 runs at one w^i"),
        (["demo", "--every", "50", "--duration", "60"], "every 50 steps cannot last 60"),
    ]
    for args, message in cases:
        assert main([*args, "--out", str(tmp_path / "x")]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("value", ["0", "1.5", "two"])
def test_release_cycles_below_one_or_not_whole_are_refused(value, capsys):
    """--release-cycles takes a whole number of at least 1, refused in one line by the parser."""
    with pytest.raises(SystemExit) as exc:
        main(["experiment", "1", "--release-cycles", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"--release-cycles: {value}: a whole number of cycles, at least 1" in err


def test_experiment_gives_the_attempts_of_its_sessions_seed_for_seed(tmp_path):
    """`torobo experiment 1` as a sweep gives, in order, the attempts of its sessions run one
    by one as the command ran them before it was a sweep: a model's sessions on the seed
    base + the model's index, the attempts measured over the schedule's duration."""
    models = [str(PAPER_MODELS["model1"]), str(PAPER_MODELS["model2"])]
    out = tmp_path / "e1"
    schedule = ["--first", "20", "--every", "31", "--duration", "30", "--steps", "50"]
    args = ["experiment", "1", "--models", *models, "--w", "0.05", "--seed", "3", *schedule]
    assert main([*args, "--serial", "--out", str(out)]) == 0
    with (out / "attempts.csv").open() as fh:
        got = list(csv.DictReader(fh))
    base = SessionSettings(model="", w=0.05, seed=3, schedule=Schedule(20, 31, 30, 50))
    expected = []
    for index, (name, model) in enumerate(zip(("model1", "model2"), models, strict=True)):
        settings = replace(base, model=model, seed=base.seed + index)
        result = run_session(settings, tmp_path / "ref" / name)
        for m in measure(result.folder, result.attempts, result.spec, 30):
            expected.append({"model": name, "w": "0.05", "seed": str(3 + index), **m.as_row()})
    assert len(got) == len(expected) == 2
    for row, want in zip(got, expected, strict=True):
        assert {k: row[k] for k in want} == {
            k: "" if v is None else str(v) for k, v in want.items()
        }


def test_experiment_replicates_give_intervals_over_sessions(tmp_path, capsys):
    """`torobo experiment 1 --seeds 2` runs two sessions per w^i on the seeds 5 and 6
    (folders `_r0`, `_r1`), and its summary and table give per w^i, pooled and per model,
    the Wilson interval of the success rate and bootstrap intervals of the means (finite:
    two sessions per cell), and the ratio w=0.1 / w=0.01 and Cliff's delta; the tests over
    sessions, and the figure of the intervals."""
    out = tmp_path / "e1"
    schedule = ["--first", "10", "--every", "15", "--duration", "10", "--steps", "40"]
    args = ["experiment", "1", "--models", str(PAPER_MODELS["model1"]), "--w", "0.01", "0.1"]
    assert main([*args, "--seeds", "2", "--seed", "5", *schedule, "--serial", "--quiet",
                 "--out", str(out)]) == 0  # fmt: skip
    with (out / "attempts.csv").open() as fh:
        got = list(csv.DictReader(fh))
    sessions = {(r["session"], r["seed"]) for r in got}
    assert sessions == {
        (f"model1_w{w}_trained_r{r}", str(5 + r)) for w in ("0.01", "0.1") for r in (0, 1)
    }
    summary = json.loads((out / "summary.json").read_text())
    iv = summary["intervals"]
    for level in ("0.01", "0.1"):
        for scope in ("pooled", "model1"):
            cell = iv["levels"][level][scope]
            assert cell["sessions"] == 2
            assert cell["attempts"] == summary["conditions"][level]["attempts"]
            assert set(cell["success_rate"]) == {"rate", "low", "high"}
            for m in ("excess_torque", "prediction_error", "kl_layer1"):
                assert cell[m]["low"] <= cell[m]["mean"] <= cell[m]["high"]
    contrast = iv["contrast"]
    assert contrast["label"] == "w=0.1 / w=0.01"
    assert set(contrast["ratio"]["pooled"]["excess_torque"]) == {"ratio", "low", "high"}
    assert -1 <= contrast["cliffs_delta"]["model1"]["excess_torque"] <= 1
    text = capsys.readouterr().out
    assert "experiment 1: 4 sessions of 40 planner steps" in text
    assert "95 % intervals: success rate Wilson; means and ratios bootstrap (percentile" in text
    assert "sessions             success rate          excess torque [N m]" in text
    rate = iv["levels"]["0.1"]["pooled"]["success_rate"]
    assert f"[{rate['low']:.3g}, {rate['high']:.3g}]" in text
    assert "  ratio w=0.1 / w=0.01, pooled: excess_torque " in text
    assert "  Cliff's delta (w=0.1 / w=0.01), model1: excess_torque " in text
    st = summary["session_tests"]
    assert st["per_model"]["model1"]["sessions"] == {"0.01": 2, "0.1": 2}
    assert st["pooled"]["blocks_used"] == 2  # (model1, seed 5) and (model1, seed 6)
    assert set(st["pooled"]["excess_torque"]) == {"blocks", "wilcoxon_increasing", "wilcoxon"}
    assert "tests over sessions (unit: a session's mean; pooled: (model, seed) blocks" in text
    assert str(out / "intervals.png") in summary["figures"]
    assert (out / "intervals.png").read_bytes()[:4] == b"\x89PNG"
