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


@pytest.fixture(scope="module")
def movements(tmp_path_factory):
    """Teaching data of `torobo dataset` (2 sequences) and a prior generation of `torobo
    generate` (2 runs) of the bundled model, small."""
    from torobo.tools.cli import main

    base = tmp_path_factory.mktemp("movements")
    data, generated = base / "data.npz", base / "generated.npz"
    assert main(["dataset", "--out", str(data), "--sequences", "2", "--cycles", "3"]) == 0
    args = ["generate", "--out", str(generated), "--steps", "80", "--runs", "2", "--quiet"]
    assert main(args) == 0
    return {"teaching": data, "generated": generated}


@pytest.mark.parametrize("kind", ["teaching", "generated"])
def test_run_replays_a_sequence_of_an_npz(movements, kind, tmp_path):
    """`torobo run --planner replay FILE.npz --sequence 1` plays sequence 1 of teaching data
    or of a generation, row k at planner step k, in the robot's planner-joint order."""
    from torobo.controllers.recording.recorder import load_run
    from torobo.pvrnn.movement import load_movement
    from torobo.tools.cli import main

    out = tmp_path / "run"
    args = ["run", "--planner", "replay", str(movements[kind]), "--sequence", "1"]
    assert main([*args, "--duration", "6", "--out", str(out), "--quiet"]) == 0
    played = load_run(out).signal("theta_bar", "planner")
    expected = load_movement(movements[kind]).sequence(1, tuple(PLANNER))[: len(played)]
    np.testing.assert_allclose(played, expected, atol=1e-12)
    if kind == "generated":  # the runs' noise differs from the start (teaching data's
        first = load_movement(movements[kind]).sequence(0, tuple(PLANNER))[: len(played)]
        assert not np.allclose(played, first)  # sequences may open with the same cycles)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--sequence", "5"], "sequence 5: the movement has sequences 0 to 1"),
        (["--sequence", "-1"], "sequence -1: the movement has sequences 0 to 1"),
    ],
)
def test_run_refuses_a_sequence_the_npz_lacks(movements, tmp_path, capsys, args, message):
    from torobo.tools.cli import main

    base = ["run", "--planner", "replay", str(movements["teaching"]), "--out", str(tmp_path)]
    assert main([*base, *args]) == 2
    assert message in capsys.readouterr().err


def test_run_refuses_a_sequence_without_an_npz_replay(tmp_path, capsys):
    from torobo.tools.cli import main

    traj = tmp_path / "t.npy"
    np.save(traj, np.zeros((3, 4)))
    assert main(["run", "--planner", "hold", "--sequence", "1", "--out", str(tmp_path / "a")]) == 2
    assert "--sequence 1: only for --planner replay FILE.npz" in capsys.readouterr().err
    args = ["run", "--planner", "replay", str(traj), "--sequence", "1", "--out", str(tmp_path)]
    assert main(args) == 2
    assert "--sequence 1: only an .npz file has sequences" in capsys.readouterr().err
