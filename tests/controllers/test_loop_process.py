"""What a run does to its process (controllers/runtime/process.py): SIGTERM stops a run as
safely as Ctrl-C (hold, record, status written), and in real time the clock starts after the
garbage collection, so the first ticks do not lie behind a collection's pause."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from torobo.build import build_loop
from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.recording.recorder import load_run
from torobo.controllers.runtime import process
from torobo.controllers.runtime.clock import WallClock
from torobo.hal.testing import NullRobot

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]


def test_realtime_clock_starts_after_the_garbage_collection(monkeypatch):
    """A real-time run collects garbage (and freezes what is alive) before its clock starts:
    otherwise the collection's pause (0.3 s measured) lay between the start and tick 0."""
    events = []
    monkeypatch.setattr(process.gc, "collect", lambda: events.append("collect"))

    class Logged(WallClock):
        def start(self) -> None:
            events.append("start")
            super().start()

    config = load_robot_config(DEFAULT_ROBOT)
    robot = NullRobot(config)
    robot.connect()
    loop = build_loop(config, robot, HoldPlanner())
    loop.clock = Logged(1e-3)
    assert loop.run(0.01).status == "completed"
    assert events == ["collect", "start"]


def test_sigterm_stops_a_run_safely(tmp_path):
    """`torobo run` sent SIGTERM: the loop holds and stops as on Ctrl-C, exits 130, and the
    run folder says `interrupted` by SIGTERM with every tick run so far recorded (before, the
    process died with status `running` and up to a second of ticks lost)."""
    folder = tmp_path / "run"
    run = subprocess.Popen(
        [sys.executable, "-m", "torobo.tools", "run", "--duration", "60", "--out", str(folder)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert "Ctrl-C stops safely" in run.stdout.readline()
        deadline = 60.0
        while not (folder / "ticks.npy").exists() or load_run(folder).ticks.size < 1500:
            deadline -= 0.1
            assert deadline > 0
            assert run.poll() is None, run.stderr.read()
            time.sleep(0.1)
        run.send_signal(signal.SIGTERM)
        out, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 130, err
    assert "stopped by SIGTERM" in out
    meta = json.loads((folder / "run.json").read_text())
    assert meta["status"] == "interrupted"
    assert meta["reason"] == "stopped by SIGTERM"
    recorded = load_run(folder)
    assert len(recorded.ticks) == meta["stats"]["ticks"]
    phases = np.unique(recorded.ticks["phase"]).tolist()
    assert len(phases) == 2  # the run, then the hold after the stop
