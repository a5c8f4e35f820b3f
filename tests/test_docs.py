"""The Python examples of the docs run as written (docs/hal.md, docs/control.md,
docs/experimenter.md)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from torobo.hal import RenderingUnavailableError

ROOT = Path(__file__).resolve().parents[1]


def test_hal_usage_example_runs(monkeypatch, capsys):
    """The first Python block of docs/hal.md runs from the repository root: one second passes,
    the push on the right hand shows in the ground truth, and a frame is rendered."""
    text = (ROOT / "docs" / "hal.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.DOTALL).group(1)
    monkeypatch.chdir(ROOT)
    scope: dict = {}
    try:
        exec(compile(code, "docs/hal.md", "exec"), scope)
    except RenderingUnavailableError as exc:
        pytest.skip(str(exc))
    assert scope["frame"].shape == (480, 640, 3)
    assert scope["robot"].fault is None
    assert capsys.readouterr().out.startswith("1.0")
    robot = scope["robot"]
    tau = dict(zip(robot.joint_names, robot.external_torque, strict=True))
    assert tau["right_arm/joint_1"] < -1.0  # pushing the hand down lowers the arm (-q)
    assert tau["left_arm/joint_1"] == 0.0


def test_control_api_example_runs(tmp_path, monkeypatch, capsys):
    """The example under "Python API" runs in a fresh folder: the run completes, the pushed
    elbow yields in +q, and the experimenter's push is recorded."""
    text = (ROOT / "docs" / "control.md").read_text()
    section = text[text.index("## Python API") :]
    code = re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "docs/control.md", "exec"), scope)
    assert scope["result"].status == "completed"
    assert "run completed" in capsys.readouterr().out
    q = scope["run"].ticks["q.right_arm/joint_4"]
    assert q[1300] - q[250] > 0.5
    assert scope["run"].ticks["push"].max() == 10.0


def test_experimenter_usage_example_runs(monkeypatch, capsys):
    """The Python example of docs/experimenter.md runs from the repository root as written:
    the guidance ends released (follow) and the PD-held robot made the force saturate."""
    text = (ROOT / "docs" / "experimenter.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.DOTALL).group(1)
    monkeypatch.chdir(ROOT)
    exec(compile(code, "docs/experimenter.md", "exec"), {})
    assert capsys.readouterr().out == "FOLLOW [40. 40.]\n"
