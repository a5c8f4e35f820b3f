"""`torobo run`: runs the loop on the simulated robot with a chosen planner (the PV-RNN too),
records the run, prints a summary; bad planner arguments are one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.controllers.recording.recorder import load_run
from torobo.hal import backends
from torobo.hal.errors import HalError
from torobo.hal.mujoco import MujocoRobot
from torobo.tools.cli import main

pytestmark = pytest.mark.integration


def test_run_replay_records_and_summarizes(tmp_path, capsys):
    """A short replay run with an override exits 0, prints the summary and leaves a run
    folder whose metadata names the planner, the seed and the override."""
    traj = np.tile([0.3, 1.2, 0.3, 1.3], (5, 1))
    np.save(tmp_path / "traj.npy", traj)
    folder = tmp_path / "run"
    argv = [
        "run",
        "--planner",
        "replay",
        str(tmp_path / "traj.npy"),
        "--duration",
        "0.3",
        "--seed",
        "5",
        "--out",
        str(folder),
        "--set",
        "controller.k_p=0.002",
        "--quiet",
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "run completed" in out
    assert f"recorded in {folder}" in out
    run = load_run(folder)
    assert run.meta["planner"] == {"name": "replay", "args": [str(tmp_path / "traj.npy")]}
    assert run.meta["seed"] == 5
    assert run.meta["config"]["controller"]["k_p"] == 0.002
    assert len(run.ticks) == 300
    assert run.ticks["theta_bar.right_arm/joint_4"][-1] == 1.3


def test_run_bad_planner_is_a_one_line_error(capsys):
    """An unknown planner exits 2 with one line naming the choices."""
    assert main(["run", "--planner", "dance", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: unknown planner `dance`; choose one of: hold")
    assert "\n" not in err


def test_run_into_existing_run_folder_is_refused(tmp_path, capsys):
    """Recording into a folder that holds a run exits 2 saying to choose another."""
    folder = tmp_path / "run"
    assert main(["run", "--duration", "0.05", "--out", str(folder), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["run", "--duration", "0.05", "--out", str(folder), "--quiet"]) == 2
    assert "already holds a run; choose another folder" in capsys.readouterr().err


def test_loop_mode_follows_the_backend():
    """Lockstep is the default for a lockstep simulation, MuJoCo or the virtual CAN device;
    a simulation paced to the wall clock refuses lockstep, saying what to change."""
    import pytest

    from torobo.build import build_clock, default_mode
    from torobo.config import load_robot_config, override
    from torobo.configs import ROBOTS_DIR
    from torobo.controllers.errors import ControllerError

    mujoco = load_robot_config(ROBOTS_DIR / "torobo.yaml")
    can = load_robot_config(ROBOTS_DIR / "torobo_can.yaml")
    assert default_mode(mujoco) == default_mode(can) == "lockstep"
    paced = override(mujoco, {"backend.mujoco.pacing": "realtime"})
    assert default_mode(paced) == "realtime"
    with pytest.raises(ControllerError, match="lockstep mode needs a simulation that advances"):
        build_clock(paced, "lockstep")


def test_run_refuses_bad_values_with_one_line(tmp_path, capsys):
    """A --set value that is not YAML and a non-positive or NaN duration are refused before
    anything runs or is recorded."""
    cases = [
        (["run", "--set", "controller.k_p=[", "--duration", "1"], "YAML syntax error"),
        (["run", "--duration", "nan"], "--duration nan: give a positive number of seconds"),
        (["run", "--duration", "0"], "--duration 0.0: give a positive number of seconds"),
    ]
    for args, message in cases:
        assert main([*args, "--out", str(tmp_path / "r")]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_run_command_drives_the_robot_with_the_pvrnn(tmp_path):
    """`torobo run --planner pvrnn` runs the bundled model through the loop and records its
    diagnostics per planner step."""
    out = tmp_path / "run"
    assert (
        main(["run", "--duration", "1.0", "--out", str(out), "--quiet", "--planner", "pvrnn"]) == 0
    )
    run = load_run(out)
    assert run.planner.shape[0] == 10
    assert np.all(np.isfinite(run.signal("prediction_error", "planner")))


def test_run_whose_robot_does_not_deactivate_exits_1_with_the_fault_recorded(
    tmp_path, capsys, monkeypatch
):
    """A robot that cannot be deactivated at the end (its device gone): `torobo run` records
    status fault with the reason, prints the summary and one error line for the close that
    fails again, and exits 1, without a traceback."""

    class Stuck(MujocoRobot):
        def _do_deactivate(self):
            raise HalError("servo off of right_arm not confirmed")

    monkeypatch.setattr(backends, "make_robot", Stuck)
    folder = tmp_path / "run"
    assert main(["run", "--duration", "0.05", "--out", str(folder), "--quiet"]) == 1
    out, err = capsys.readouterr()
    failed = "deactivating the robot at the end of the run failed: servo off of right_arm"
    said = f"run stopped by a fault at t=0.049 s: {failed} not confirmed. The robot went to"
    assert f"{said} its safe hold." in out
    assert err == "error: closing the robot failed: servo off of right_arm not confirmed\n"
    meta = load_run(folder).meta
    assert meta["status"] == "fault"
    assert meta["reason"].startswith(failed)
