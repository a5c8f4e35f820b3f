"""Run recording: one-line loading, units in run.json, and data kept readable through a hard
kill and a Ctrl-C of a running loop."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from torobo.controllers.errors import RecordingError
from torobo.controllers.recording.recorder import Recorder, Signal, load_run

ROOT = Path(__file__).resolve().parents[2]


def test_table_round_trip_and_one_line_load(tmp_path):
    """Rows filled through the signal slices load back with np.load under their column names."""
    rec = Recorder(tmp_path / "run", {"seed": 3}, block_rows=4)
    table = rec.table("ticks", [Signal("time", "s"), Signal("q", "rad", ("a", "b"))])
    for k in range(10):
        row = table.row()
        row[table.slices["time"]] = k * 0.1
        row[table.slices["q"]] = [k, -k]
    rec.close(status="completed")
    ticks = np.load(tmp_path / "run" / "ticks.npy")
    assert ticks.dtype.names == ("time", "q.a", "q.b")
    np.testing.assert_allclose(ticks["time"], np.arange(10) * 0.1)
    np.testing.assert_array_equal(ticks["q.b"], -np.arange(10))
    run = load_run(tmp_path / "run")
    assert run.meta["seed"] == 3
    assert run.meta["status"] == "completed"
    assert run.meta["tables"]["ticks"]["signals"]["q"] == {"unit": "rad", "columns": ["q.a", "q.b"]}
    np.testing.assert_array_equal(run.signal("q")[:, 0], np.arange(10))
    assert run.planner is None


def test_unfilled_columns_are_nan(tmp_path):
    """A column not filled in a row reads back as NaN."""
    rec = Recorder(tmp_path / "run", {})
    table = rec.table("ticks", [Signal("a", "1"), Signal("b", "1")])
    table.row()[table.slices["a"]] = 1.0
    rec.close()
    ticks = np.load(tmp_path / "run" / "ticks.npy")
    assert ticks["a"][0] == 1.0
    assert np.isnan(ticks["b"][0])


def test_file_readable_while_being_written(tmp_path):
    """After a flush and before close, the table already loads with the flushed rows."""
    rec = Recorder(tmp_path / "run", {}, block_rows=3)
    table = rec.table("ticks", [Signal("x", "1")])
    for k in range(7):
        table.row()[0] = k
    deadline = time.monotonic() + 5
    while len(np.load(tmp_path / "run" / "ticks.npy")) < 6 and time.monotonic() < deadline:
        time.sleep(0.01)
    np.testing.assert_array_equal(np.load(tmp_path / "run" / "ticks.npy")["x"], np.arange(6))
    rec.close()
    assert len(np.load(tmp_path / "run" / "ticks.npy")) == 7


def test_existing_run_folder_is_refused(tmp_path):
    """Recording into a folder that holds a run is refused, saying to choose another."""
    Recorder(tmp_path / "run", {}).close()
    with pytest.raises(RecordingError, match="choose another folder"):
        Recorder(tmp_path / "run", {})


CHILD = """
import sys
from torobo.config import load_robot_config
from torobo.build import build_loop, build_dynamics
from torobo.controllers.planners.hold import HoldPlanner
from torobo.hal.testing import NullRobot
config = load_robot_config("configs/robots/torobo.yaml")
robot = NullRobot(config, torque=build_dynamics(config).gravity(config.joint_array("home")))
robot.connect()
loop = build_loop(config, robot, HoldPlanner(), folder=sys.argv[1])
loop.recorder.block_rows = 200
print("started", flush=True)
result = loop.run(3600.0)
print(result.status, flush=True)
"""


def _start_child(folder: Path) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(folder)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.stdout.readline().strip() == "started"
    ticks = folder / "ticks.npy"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # wait until a few blocks are on disk
        if _rows_on_disk(ticks) >= 2000:
            return proc
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the child loop recorded nothing within 60 s")


def _rows_on_disk(ticks: Path) -> int:
    """Rows of the child's ticks.npy so far; 0 while the file or its header is being made."""
    try:
        return len(np.load(ticks))
    except (OSError, EOFError, ValueError):
        return 0


def _check_consistent(ticks: np.ndarray) -> None:
    np.testing.assert_array_equal(ticks["tick"], np.arange(len(ticks)))
    assert np.all(np.isfinite(ticks["q.right_arm/joint_4"]))


@pytest.mark.integration
def test_hard_kill_keeps_recorded_rows_readable(tmp_path):
    """A loop killed with SIGKILL mid-run leaves ticks.npy loading with every flushed row,
    consecutive and complete, and run.json saying it was still running."""
    folder = tmp_path / "run"
    proc = _start_child(folder)
    proc.kill()
    proc.wait(10)
    ticks = np.load(folder / "ticks.npy")
    assert len(ticks) >= 2000
    _check_consistent(ticks)
    assert json.loads((folder / "run.json").read_text())["status"] == "running"
    assert load_run(folder).planner is not None


@pytest.mark.integration
def test_ctrl_c_holds_then_stops_and_keeps_everything(tmp_path):
    """SIGINT stops the loop safely: a hold phase is recorded, the status says interrupted,
    and every tick the loop counted is on disk."""
    folder = tmp_path / "run"
    proc = _start_child(folder)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert out.strip() == "interrupted"
    run = load_run(folder)
    assert run.meta["status"] == "interrupted"
    assert "Ctrl-C" in run.meta["reason"]
    assert len(run.ticks) == run.meta["stats"]["ticks"]
    _check_consistent(run.ticks)
    hold = run.ticks["phase"] == 1
    assert hold.sum() == 500  # stop_hold_s 0.5 s at 1 kHz
    assert np.all(np.diff(hold.astype(int)) >= 0)  # the hold comes last


def test_bundled_robot_tables_load_with_plain_np_load(tmp_path):
    """A simulated run of the bundled robot with ground truth and a 6-column hook keeps
    ticks.npy under numpy's default header limit: plain np.load opens it."""
    from torobo.build import build_loop
    from torobo.config import load_robot_config
    from torobo.configs import DEFAULT_ROBOT
    from torobo.controllers.planners.hold import HoldPlanner
    from torobo.hal.backends import make_robot

    class Forces:
        signals = (Signal("hand_force", "N", ("lx", "ly", "lz", "rx", "ry", "rz")),)

        def __call__(self, tick):
            return {"hand_force": np.zeros(6)}

    config = load_robot_config(DEFAULT_ROBOT)
    with make_robot(config) as robot:
        robot.connect()
        build_loop(config, robot, HoldPlanner(), folder=tmp_path / "r", hooks=[Forces()]).run(0.01)
    ticks = np.load(tmp_path / "r" / "ticks.npy")
    assert "tau_ext_true.right_arm/joint_4" in ticks.dtype.names
    assert "np_load" not in load_run(tmp_path / "r").meta["tables"]["ticks"]


def test_long_header_table_is_noted_and_loads(tmp_path):
    """A table with more columns than numpy's default header limit allows is noted in
    run.json with the max_header_size to pass, and load_run opens it."""
    rec = Recorder(tmp_path / "run", {})
    names = tuple(f"joint_{i:04d}" for i in range(600))
    table = rec.table("ticks", [Signal("q", "rad", names)])
    table.row()[:] = 1.0
    rec.close()
    note = load_run(tmp_path / "run").meta["tables"]["ticks"]["np_load"]
    assert note.startswith("np.load(path, max_header_size=")
    assert load_run(tmp_path / "run").ticks["q.joint_0599"][0] == 1.0
    with pytest.raises(ValueError, match="max_header_size"):
        np.load(tmp_path / "run" / "ticks.npy")


@pytest.mark.parametrize("name", ["ticks.npy", "run.json.reserve"])
def test_a_file_the_run_did_not_write_is_kept(tmp_path, name):
    """A folder without a run but with a file of a run's name (a table, the reserve): the
    recorder refuses it naming the file, and the file is neither overwritten nor removed."""
    (tmp_path / name).write_text("another run's")

    def record():
        recorder = Recorder(tmp_path, {})
        try:
            recorder.table("ticks", [Signal("time", "s")])
        finally:
            recorder.close(status="fault")

    with pytest.raises(RecordingError) as err:
        record()
    assert str(err.value) == (
        f"{tmp_path / name} exists, not written by this run: it is kept; choose another folder"
    )
    assert (tmp_path / name).read_text() == "another run's"
