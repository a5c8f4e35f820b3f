"""Training runs as sweep tasks, on tiny models and few epochs: a run folder that
`torobo train` began is continued to the sweep's epochs, exactly as an uninterrupted run; a
new run starts; the table has each run's final losses and its transition MAE; a folder of
another run is refused."""

from __future__ import annotations

import csv
import json

import pytest
import torch
import yaml

from torobo.tools.cli import main

torch.set_num_threads(1)  # the test machine's cores are shared

NET = ["--layers", "8:2:2,4:1:4", "--lr", "0.01"]
SWEEP = {"layers": "8:2:2,4:1:4", "lr": 0.01, "checkpoint_every": 2}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep_training") / "d.npz"
    args = ["dataset", "--sequences", "2", "--cycles", "4", "--seed", "1", "--out", str(path)]
    assert main(args) == 0
    return path


def write_sweep(tmp_path, trainings: dict, name: str | None = None):
    path = tmp_path / "train.yaml"
    path.write_text(yaml.safe_dump({"trainings": trainings, **({"name": name} if name else {})}))
    return path


def log_epochs(run) -> list[dict]:
    with (run / "log.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_training_sweep_continues_a_torobo_train_run(data, tmp_path, capsys):
    """Seeds 1 and 2 to 4 epochs, named model<seed>: model1, begun by `torobo train` at 2
    epochs, is continued (its log's first epochs kept) to the same state as an uninterrupted
    4-epoch run; model2 starts; the table holds both runs' final losses and MAE; a rerun
    skips both."""
    out = tmp_path / "runs"
    first = ["train", str(data), "--out", str(out / "model1"), "--seed", "1", *NET]
    assert main([*first, "--epochs", "2"]) == 0
    begun = log_epochs(out / "model1")
    straight = tmp_path / "straight"
    assert (
        main(["train", str(data), "--out", str(straight), "--seed", "1", *NET, "--epochs", "4"])
        == 0
    )
    sweep = write_sweep(
        tmp_path,
        {"data": str(data), **SWEEP, "seed": [1, 2], "epochs": 4, "generate_steps": 300},
        name="model{seed}",
    )
    assert main(["sweep", str(sweep), "--serial", "--out", str(out)]) == 0
    log = log_epochs(out / "model1")
    assert [int(r["epoch"]) for r in log] == [1, 2, 3, 4]
    assert log[:2] == begun
    assert log[3]["loss"] == log_epochs(straight)[3]["loss"]
    rows = list(csv.DictReader((out / "trainings.csv").open()))
    assert [(r["run"], r["seed"], r["epoch"]) for r in rows] == [
        ("model1", "1", "4"),
        ("model2", "2", "4"),
    ]
    assert float(rows[0]["loss"]) == pytest.approx(float(log[3]["loss"]))
    assert {"pred_error", "kl_layer1", "kl_layer2", "mae_pp", "mae_se_pp", "wall_seconds"} <= set(
        rows[0]
    )
    assert (out / "model2" / "checkpoints" / "epoch_000004.safetensors").is_file()
    assert (out / "model2" / "analysis_300_seed0.json").is_file()
    text = capsys.readouterr().out
    assert "model1       4" in text
    assert main(["sweep", str(sweep), "--serial", "--out", str(out)]) == 0
    assert "0 run now, 2 done before" in capsys.readouterr().out


def test_training_sweep_refuses_a_folder_of_another_run(data, tmp_path, capsys):
    """A run folder trained with other settings is not continued: the task fails twice with
    the reason, is listed, and the command exits 1."""
    out = tmp_path / "runs"
    assert (
        main(["train", str(data), "--out", str(out / "run"), "--seed", "5", *NET, "--epochs", "1"])
        == 0
    )
    sweep = write_sweep(tmp_path, {"data": str(data), **SWEEP, "seed": 6, "epochs": 2})
    assert main(["sweep", str(sweep), "--serial", "--out", str(out)]) == 1
    text = capsys.readouterr().out
    assert "failed: run" in text
    assert "holds a run of other settings (seed 6 given, the run's 5); give this" in text
    failed = list(csv.DictReader((out / "failed.csv").open()))
    assert failed[0]["name"] == "run"
    assert json.loads((out / "run" / "model.json").read_text())["training"]["epochs"] == 1
