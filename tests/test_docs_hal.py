"""The usage example of docs/hal.md runs as written."""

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
