"""Shared fixtures: the bundled robot config and helpers to write broken copies of it.

The tests mirror the packages: tests/test_<module>.py tests one module, named with its
subpackage where module names repeat (test_can_backend.py, test_mujoco_backend.py), and
test_<module>_<aspect>.py where one module's tests fill several files (test_loop_can.py: the
loop over the CAN bus); test_layers.py checks the layering, test_docs.py the docs' examples.
Shared helpers (not tests) are imported as `tests.<module>`.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from torobo.configs import DEFAULT_ROBOT, ROBOTS_DIR
from torobo.hal.gl import prefer_headless_gl

prefer_headless_gl()  # offscreen rendering in tests on a headless machine


@pytest.fixture
def robot_yaml() -> dict:
    """The bundled Torobo YAML as a dict, to modify and write back in a test."""
    return yaml.safe_load(DEFAULT_ROBOT.read_text())


@pytest.fixture
def write_config(tmp_path: Path):
    """Write a robot dict as YAML beside a copy of the bundled model; return its path."""
    model = (ROBOTS_DIR / "torobo.xml").read_text()
    (tmp_path / "torobo.xml").write_text(model)

    def write(data: dict | str, name: str = "robot.yaml") -> Path:
        path = tmp_path / name
        path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
        return path

    return write
