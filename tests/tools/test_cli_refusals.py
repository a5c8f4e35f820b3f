"""Every bad input of the command line is one line on stderr and exit code 2, never a
traceback, a hang, or a silently wrong result: robot YAML (infinite numbers, duplicate keys,
files that are not UTF-8, too large or alias bombs, an empty planner list, a path as the
robot's name), seeds and step counts, output folders, replay files, teaching data,
checkpoints and analysis settings. The file readers themselves: test_files.py."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from tests.pvrnn_helpers import own_spec
from tests.test_files import alias_bomb
from torobo.pvrnn.checkpoint import load_checkpoint, save_checkpoint
from torobo.tools.cli import main

torch.set_num_threads(1)  # the test machine's cores are shared


def _one_line_error(argv: list[str], capsys) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("error: "), err
    assert "\n" not in err, err
    assert "Traceback" not in captured.out + captured.err
    return err


# -- robot YAML ---------------------------------------------------------------------------
def _set(raw: dict, key: str, value) -> dict:
    node = raw
    *path, last = key.split(".")
    for part in path:
        node = node[part]
    node[last] = value
    return raw


ELBOW = "joints.left_arm/joint_4"


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        (f"{ELBOW}.pid.kd", float("inf"), f"{ELBOW}.pid.kd: Input should be a finite number"),
        (f"{ELBOW}.pid.kp", float("inf"), f"{ELBOW}.pid.kp: Input should be a finite number"),
        (f"{ELBOW}.pid.ki", float("inf"), f"{ELBOW}.pid.ki: Input should be a finite number"),
        ("sensors.torque_noise_std", float("inf"), "sensors.torque_noise_std: Input should be"),
        ("sensors.velocity_noise_std", float("nan"), "sensors.velocity_noise_std: Input should"),
        ("control.rate_hz", float("inf"), "control.rate_hz: Input should be a finite number"),
        (f"{ELBOW}.home", float("nan"), f"{ELBOW}.home: Input should be a finite number"),
        ("planner_joints", [], "planner_joints: List should have at least 1 item"),
        ("name", "../../x", "name: String should match pattern"),
        ("backend.mujoco.seed", -1, "backend.mujoco.seed: Input should be greater than or equal"),
        ("safety.stop_hold_s", 1e9, "safety.stop_hold_s: Input should be less than or equal to 10"),
        ("safety.max_target_speed", 20.0, "safety.max_target_speed: Input should be less than"),
        ("safety.max_tracking_error", 1e3, "safety.max_tracking_error: Input should be less"),
        (f"{ELBOW}.velocity_limit", 1e3, f"{ELBOW}.velocity_limit: Input should be less than"),
    ],
)
def test_check_refuses_values_the_loop_cannot_use(write_config, robot_yaml, capsys, key, value,
                                                   message):  # fmt: skip
    """Infinite gains, noise or rates (an infinite kd made the joint flip between +75 and
    -75 N m every tick of a run that reported `completed`), no planner joint (the run failed
    at tick 0), a robot name that is a path (its run folder landed outside runs/)."""
    path = write_config(_set(robot_yaml, key, value))
    assert message in _one_line_error(["check", str(path)], capsys)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("torque_constant", -1.0, "master_controller.torque_constant: must be >= 0.01 (got -1.0)"),
        ("torque_constant", 0.0, "master_controller.torque_constant: must be >= 0.01 (got 0.0)"),
        ("max_missed_status", 10**6, "master_controller.max_missed_status: Input should be less"),
    ],
)
def test_check_refuses_master_controller_settings_that_switch_a_guard_off(
    write_config, capsys, key, value, message
):
    """A torque constant of -1 or 0 passed `torobo check` and reversed or blew up every
    current reference (joints 4.7 rad past their limits); a million missed statuses switched
    the status watch off."""
    from torobo.configs import ROBOTS_DIR

    raw = yaml.safe_load((ROBOTS_DIR / "torobo_mcc.yaml").read_text())
    raw["backend"]["master_controller"][key] = value
    assert message in _one_line_error(["check", str(write_config(raw))], capsys)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t + "safety:\n  position_margin: 0.0\n", "key 'safety' is given twice"),
        (
            lambda t: t.replace("pid: {kp: 350,", "pid: {kp: 350, kp: 0,", 1),
            "key 'kp' is given twice",
        ),
        (
            lambda t: t.replace("joints:\n", "joints:\n  left_arm/joint_4: {home: 0}\n", 1),
            "key 'left_arm/joint_4' is given twice",
        ),
    ],
)
def test_check_refuses_duplicate_keys(write_config, capsys, edit, message):
    """A second `safety:` block, `kp: 350, kp: 0`, a joint listed twice: refused with the
    line of the second (PyYAML kept the last value silently)."""
    from torobo.configs import DEFAULT_ROBOT

    path = write_config(edit(DEFAULT_ROBOT.read_text()))
    assert message in _one_line_error(["check", str(path)], capsys)


@pytest.mark.timeout(60)  # a hang guard: the alias bomb hung `torobo check` over 120 s
def test_check_refuses_hostile_files(write_config, capsys, tmp_path):
    """An alias bomb, a 7.5 MB file and a Latin-1 file: each refused at once in one line."""
    assert "anchors and aliases expand to more than" in _one_line_error(
        ["check", str(write_config(alias_bomb()))], capsys
    )
    big = write_config("name: x\n# " + "x" * 7_500_000 + "\n", "big.yaml")
    assert "larger than 1048576 bytes" in _one_line_error(["check", str(big)], capsys)
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(b"name: torob\xf6\n")
    assert "not UTF-8 text (byte 0xf6" in _one_line_error(["check", str(latin)], capsys)


def test_set_takes_yaml_1_2_numbers(tmp_path, capsys):
    """`--set controller.k_p=4e-3` is the number 0.004 (it was refused as not a number)."""
    folder = tmp_path / "run"
    argv = ["run", "--duration", "0.05", "--set", "controller.k_p=4e-3", "--out", str(folder)]
    assert main([*argv, "--quiet"]) == 0
    assert json.loads((folder / "run.json").read_text())["config"]["controller"]["k_p"] == 0.004


# -- seeds, steps and output folders ------------------------------------------------------
@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--seed", "-1", "--duration", "0.05"],
        ["train", "data.npz", "--out", "r", "--seed", "-3"],
        ["generate", "--out", "g.npz", "--seed", "-1"],
        ["regress", "data.npz", "--out", "r.npz", "--seed", "-1"],
        ["dataset", "--out", "d.npz", "--seed", "-1"],
    ],
)
def test_negative_seeds_are_refused(argv, capsys):
    """numpy refuses negative seeds deep inside; the command line says so first."""
    assert "--seed -" in _one_line_error(argv, capsys)


def test_outputs_that_cannot_be_written(tmp_path, capsys):
    """An --out that is an existing file, or in a folder that cannot be written."""
    existing = tmp_path / "file"
    existing.write_text("x")
    err = _one_line_error(["run", "--duration", "0.05", "--out", str(existing)], capsys)
    assert f"cannot record into {existing}" in err
    assert not Path("/sys/torobo-out").exists()
    err = _one_line_error(["dataset", "--out", "/sys/torobo-out/d.npz"], capsys)
    assert "/sys/torobo-out" in err


# -- replay files -------------------------------------------------------------------------
def _npz_renamed_npy(path: Path) -> None:
    np.savez(path.with_suffix(".npz"), a=np.zeros((3, 4)))
    path.with_suffix(".npz").rename(path)


@pytest.mark.parametrize(
    ("write", "message"),
    [
        (lambda p: np.save(p, np.array([{"q": 1}], dtype=object)), "not plain numbers"),
        (lambda p: p.write_bytes(b"\x80\x04K\x01."), "not an .npy array"),  # a pickle
        (_npz_renamed_npy, "not an .npy array"),
    ],
)
def test_replay_files_that_are_not_arrays(tmp_path, capsys, write, message):
    """An object array, a pickle, an .npz renamed .npy: refused from the header."""
    path = tmp_path / "traj.npy"
    write(path)
    argv = ["run", "--planner", "replay", str(path), "--duration", "0.05"]
    assert message in _one_line_error([*argv, "--out", str(tmp_path / "r")], capsys)


# -- teaching data ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """Teaching data of a user's spec and a tiny model trained on it for 2 epochs."""
    root = tmp_path_factory.mktemp("refusals")
    (root / "spec.json").write_text(json.dumps(own_spec()))
    args = ["dataset", "--spec", str(root / "spec.json"), "--sequences", "2", "--cycles", "3"]
    assert main([*args, "--out", str(root / "d.npz")]) == 0
    args = ["train", str(root / "d.npz"), "--out", str(root / "run"), "--layers", "6:1:2"]
    assert main([*args, "--epochs", "2", "--print-every", "1"]) == 0
    return root


def _rewrite_npz(src: Path, dst: Path, **changes) -> Path:
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    for k in [k for k, v in arrays.items() if v is None]:
        del arrays[k]
    np.savez(dst, **arrays)
    return dst


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"version": None}, "no integer data format version"),
        ({"version": np.array("one")}, "no integer data format version"),
        ({"version": np.array(7)}, "data format version 7; this code reads version 1"),
        ({"spec": np.array("{not json")}, "its spec is not JSON"),
        ({"cycle_labels": np.full((2, 3), 9)}, "cycle_labels holds 9..9: the spec has 3"),
        ({"joint_ranges": np.array([[np.nan, 1.0], [-1.0, 1.0]])}, "joint_ranges: each range"),
    ],
)
def test_teaching_data_that_does_not_fit(tiny, tmp_path, capsys, changes, message):
    """A missing or odd version, spec JSON that is not JSON, labels past the spec's
    patterns, a NaN joint range (it passed `dataset --check`)."""
    path = _rewrite_npz(tiny / "d.npz", tmp_path / "bad.npz", **changes)
    assert message in _one_line_error(["dataset", "--check", str(path)], capsys)


def test_truncated_teaching_data(tiny, tmp_path, capsys):
    """A zip cut short is not a readable .npz."""
    cut = tmp_path / "cut.npz"
    cut.write_bytes((tiny / "d.npz").read_bytes()[:-100])
    assert "not a readable .npz file" in _one_line_error(["dataset", "--check", str(cut)], capsys)


def test_fractional_sequence_ids_are_refused(tmp_path, capsys):
    """A CSV whose sequence column holds 0.5 (it was merged into sequence 0)."""
    path = tmp_path / "rec.csv"
    lines = ["# range j1 -1 1", "sequence,j1", "0,0.1", "0,0.2", "0.5,0.3", "0.5,0.4"]
    path.write_text("\n".join(lines) + "\n")
    assert "data row 3: sequence id 0.5 is not an integer" in _one_line_error(
        ["dataset", "--check", str(path)], capsys
    )


# -- checkpoints and models ---------------------------------------------------------------
def _nan_model(tiny, tmp_path) -> Path:
    ckpt = load_checkpoint(tiny / "run")
    name = next(iter(ckpt.params))
    ckpt.params[name] = np.full_like(ckpt.params[name], np.nan)
    return save_checkpoint(tmp_path / "nan" / "model.safetensors", ckpt)


def test_nan_weights_are_refused_by_every_command(tiny, tmp_path, capsys):
    """generate and export wrote NaN and exited 0; regress showed a traceback."""
    model = str(_nan_model(tiny, tmp_path))
    for argv in (
        ["generate", model, "--out", str(tmp_path / "g.npz"), "--steps", "10"],
        ["export", model, "--out", str(tmp_path / "exported")],
        ["regress", model, str(tiny / "d.npz"), "--out", str(tmp_path / "r.npz")],
    ):
        assert "holds NaN or inf (a diverged training)" in _one_line_error(argv, capsys)
    assert not (tmp_path / "g.npz").exists()


def test_non_numeric_checkpoint_metadata(tiny, tmp_path, capsys):
    """An epoch that is not a number in the safetensors metadata."""
    from safetensors.torch import safe_open, save_file

    src = tiny / "run" / "model.safetensors"
    with safe_open(str(src), framework="pt") as f:
        meta = {**f.metadata(), "epoch": "twelve"}
        tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    bad = tmp_path / "bad.safetensors"
    save_file(tensors, str(bad), metadata=meta)
    argv = ["generate", str(bad), "--out", str(tmp_path / "g.npz"), "--steps", "5"]
    assert "metadata epoch is 'twelve', not a whole number" in _one_line_error(argv, capsys)


def test_export_over_its_own_run_is_refused(tiny, capsys):
    """`export RUN --out RUN` replaced the training state with the inference copy and broke
    --resume; now refused, and the run still resumes."""
    run = str(tiny / "run")
    assert "holds a training run's model" in _one_line_error(["export", run, "--out", run], capsys)
    assert load_checkpoint(tiny / "run").adam is not None


def test_regress_steps_must_be_positive(tiny, tmp_path, capsys):
    """`--steps -5` ran all but the last five steps."""
    argv = ["regress", str(tiny / "run"), str(tiny / "d.npz"), "--out", str(tmp_path / "r.npz")]
    assert "--steps -5: give a whole number >= 1" in _one_line_error([*argv, "--steps", "-5"],
                                                                     capsys)  # fmt: skip


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--tolerance", "nan"], "tolerance nan: give a positive RMS error"),
        (["--stretch", "2", "1"], "stretch range [2.0, 1.0]: give 0 < MIN <= MAX"),
        (["--amplitude", "-1", "-2"], "amplitude range [-1.0, -2.0]: give 0 < MIN <= MAX"),
    ],
)
def test_analysis_settings_that_classify_nothing(tiny, capsys, options, message):
    """These exited 0 having classified 0 cycles."""
    assert message in _one_line_error(["analyze", str(tiny / "d.npz"), *options], capsys)


def test_generated_file_with_a_bad_spec(tiny, tmp_path, capsys):
    """`analyze` of a generated file whose embedded spec is not JSON."""
    out = tmp_path / "g.npz"
    assert main(["generate", str(tiny / "run"), "--out", str(out), "--steps", "20"]) == 0
    capsys.readouterr()
    bad = _rewrite_npz(out, tmp_path / "bad.npz", spec=np.array("{"))
    assert "its spec is not JSON" in _one_line_error(["analyze", str(bad)], capsys)


def test_zip_members_are_checked_before_inflating(tmp_path, capsys):
    """Teaching data whose angles claim more than the file holds (a lying zip entry)."""
    path = tmp_path / "lie.npz"
    with zipfile.ZipFile(path, "w") as zf, zf.open("angles.npy", "w") as fh:
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "<f8", "fortran_order": False, "shape": (10**6, 4)}
        )
    assert "angles: its header claims 32000000 bytes" in _one_line_error(
        ["dataset", "--check", str(path)], capsys
    )


def test_yaml_spec_with_duplicate_keys(tmp_path, capsys):
    """A teaching spec in YAML is read strictly too."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(own_spec()) + "cycle_length: 12\n")
    err = _one_line_error(["dataset", "--spec", str(spec), "--out", str(tmp_path / "d.npz")],
                          capsys)  # fmt: skip
    assert "key 'cycle_length' is given twice" in err


def test_benches_refuse_a_cpu_they_cannot_use_and_no_work(capsys):
    """--pin of a CPU this process may not run on, and a scaling run without steps."""
    for name in ("pvrnn", "pvrnn_scaling"):
        err = _one_line_error(["bench", name, "--pin", "4096"], capsys)
        assert "--pin 4096: this process may run on CPUs" in err
    err = _one_line_error(["bench", "pvrnn_scaling", "--epochs", "0"], capsys)
    assert "--epochs must be at least 1" in err

