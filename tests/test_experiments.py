"""The experiments end to end through the command line: the demo on a reduced setting, with
and without OpenGL, and bad inputs refused before any session runs."""

from __future__ import annotations

import json

from torobo.tools.cli import main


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
