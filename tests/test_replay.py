"""The replay planner: rows in order, then the last one or over again; trajectories from .npy
and .csv files, and files it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.controllers.errors import PlannerError
from torobo.controllers.planners.replay import ReplayPlanner

PLANNER = ["left_arm/joint_1", "left_arm/joint_4", "right_arm/joint_1", "right_arm/joint_4"]


def test_replay_plays_rows_then_holds_last():
    """Replay returns row k at step k, then keeps the last row."""
    traj = np.arange(6.0).reshape(3, 2)
    p = ReplayPlanner(traj)
    p.reset(np.zeros(2))
    out = [p.step(np.zeros(2)) for _ in range(5)]
    np.testing.assert_array_equal(out, [[0, 1], [2, 3], [4, 5], [4, 5], [4, 5]])
    assert p.finished
    assert p.diagnostics() == {"row": 4.0}


def test_replay_repeat_starts_over():
    """With repeat, replay cycles through the rows."""
    p = ReplayPlanner(np.array([[0.0], [1.0]]), repeat=True)
    p.reset(np.zeros(1))
    assert [p.step(np.zeros(1))[0] for _ in range(5)] == [0, 1, 0, 1, 0]


def test_replay_csv_matches_columns_by_name(tmp_path):
    """A CSV trajectory is read by column name, in planner order, other columns ignored."""
    path = tmp_path / "traj.csv"
    header = ["time", *reversed(PLANNER)]
    rows = [[0.0, 4, 3, 2, 1], [0.1, 8, 7, 6, 5]]
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows))
    p = ReplayPlanner.from_file(path, PLANNER)
    np.testing.assert_array_equal(p.trajectory, [[1, 2, 3, 4], [5, 6, 7, 8]])


def test_replay_npy_file(tmp_path):
    """A .npy trajectory of shape (steps, planner joints) loads as it is."""
    traj = np.random.default_rng(0).normal(size=(7, 4))
    np.save(tmp_path / "t.npy", traj)
    np.testing.assert_array_equal(
        ReplayPlanner.from_file(tmp_path / "t.npy", PLANNER).trajectory, traj
    )


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("npy:3", r"has shape \(5, 3\); expected \(steps, 4\)"),
        ("csv_missing", "no column for right_arm/joint_4"),
        ("nan", "non-finite value in row 1"),
        ("txt", "use a .npy or .csv file"),
        ("absent", "does not exist"),
    ],
)
def test_replay_bad_files_are_refused(tmp_path, content, message):
    """Wrong shapes, missing columns, NaN rows, unknown formats and missing files are refused."""
    if content == "npy:3":
        path = tmp_path / "t.npy"
        np.save(path, np.zeros((5, 3)))
    elif content == "csv_missing":
        path = tmp_path / "t.csv"
        path.write_text(",".join(PLANNER[:3]) + "\n1,2,3\n")
    elif content == "nan":
        path = tmp_path / "t.npy"
        np.save(path, np.array([[0, 0, 0, 0], [0, np.nan, 0, 0]], float))
    elif content == "txt":
        path = tmp_path / "t.txt"
        path.write_text("1 2 3 4\n")
    else:
        path = tmp_path / "none.npy"
    with pytest.raises(PlannerError, match=message):
        ReplayPlanner.from_file(path, PLANNER)
