"""Shared fixtures: the bundled robot config and helpers to write broken copies of it.

The tests mirror the packages: tests/<package>/test_<module>.py tests one module of
torobo.<package> (hal, controllers, estimators, pvrnn, configs, tools), named with its
subpackage where module names repeat (test_can_backend.py, test_mujoco_backend.py), and
test_<module>_<aspect>.py where one module's tests fill several files (test_loop_can.py: the
loop over the CAN bus); the folders have no __init__.py, so every test file's name is unique.
At the top: the root package's modules and the whole project's checks (test_layers.py the
layering, the backend registry rule and the classes' sizes; test_docs.py the docs' examples).
Shared helpers (not tests) are imported as `tests.<module>`. No test talks past this machine
(`loopback_only/`).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

from tests.loopback_only import sitecustomize as loopback_only
from torobo.configs import DEFAULT_ROBOT, ROBOTS_DIR
from torobo.hal.gl import prefer_headless_gl
from torobo.hal.simulated_device import running_devices

prefer_headless_gl()  # offscreen rendering in tests on a headless machine

# Loopback only, for the whole session and every child process: a socket call that would
# leave this machine is refused, and fails the test that made it (loopback_only/).
os.environ["TOROBO_LOOPBACK_ONLY"] = "1"
os.environ["PYTHONPATH"] = os.pathsep.join(
    p for p in (str(Path(loopback_only.__file__).parent), os.environ.get("PYTHONPATH")) if p
)
loopback_only.install()


@pytest.fixture(autouse=True)
def _loopback_only():
    """Fail the test if it (or code it ran) tried to reach past this machine, even when the
    refusal was caught on the way."""
    before = len(loopback_only.VIOLATIONS)
    yield
    refused = loopback_only.VIOLATIONS[before:]
    if refused:
        pytest.fail(f"a socket call left this machine: {'; '.join(refused)}")


@pytest.fixture(autouse=True)
def _no_device_left_running():
    """Stop a simulated device the test left running, and fail the test for it: a real-time
    one would step MuJoCo through the later tests, a load that changes their pace."""
    before = set(running_devices())
    yield
    left = [d for d in running_devices() if d not in before]
    for device in left:
        device.stop()
    if left:
        pytest.fail(f"the test left {len(left)} simulated device(s) running: close the robot")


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
