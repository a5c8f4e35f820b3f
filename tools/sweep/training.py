"""Training runs as sweep tasks: a PV-RNN trained in `OUT/<name>` (the run folder of
`torobo train`, so a run that command began is continued), checkpointed as it goes and
resumed where it stopped; its row holds the final losses and, when asked, the transition
MAE of its prior generation (`generate` and `analyze` inside the task)."""

from __future__ import annotations

import json
from pathlib import Path
from statistics import median

from torobo.files import hold_folder
from torobo.pvrnn import dataset
from torobo.pvrnn.analysis import analyze
from torobo.pvrnn.checkpoint import load_model, read_card
from torobo.pvrnn.config import model_config
from torobo.pvrnn.errors import CheckpointError
from torobo.pvrnn.generation import generate
from torobo.pvrnn.run import LOG_FILE, TrainingRun, read_log
from torobo.pvrnn.spec import TeachingSpec
from torobo.pvrnn.training import TrainSettings, training_threads
from torobo.tools.sweep.errors import SweepError
from torobo.tools.sweep.tasks import Task, file_digest, task_key

DEFAULTS = {
    "layers": "60:6:3,30:3:9",
    "w": "0.01",
    "beta": "1.0",
    "n_soft": 10,
    "soft_sigma": 0.05,
    "lr": 1e-3,
    "seed": 0,
    "dtype": "float32",
    "engine": "fast",
    "threads": 1,
    "epochs": 50_000,
    "checkpoint_every": 1000,
    "generate_steps": 0,
    "generate_seed": 0,
}
"""A training task's settings and their defaults (those of `torobo train`); `data` is the
teaching data file. `generate_steps` > 0: generate that many steps from the prior (seed
`generate_seed`) after training and analyse their transitions."""


def training_task(params: dict, name: str) -> Task:
    """The task of one training run in `OUT/<name>`: `params` are `DEFAULTS`' keys and
    `data`; its key covers them and the data's contents."""
    settings = {**DEFAULTS, **params}
    keyed = {k: v for k, v in settings.items() if k != "data"}
    key = task_key("training", keyed, {"data": file_digest(settings["data"])})
    return Task("training", name, settings, key, cpus=int(settings["threads"]))


def run_training_task(task: Task, out: Path) -> list[dict]:
    """Train the run of `task` to its epochs (continuing its folder if it holds the run),
    then, if asked, generate from its prior and analyse the transitions: one row, the
    task's parameters, key and run name, then its epoch, final loss, prediction error and KL
    per layer, the whole run's wall time and its median epoch time [s], and the MAE."""
    p = task.params
    folder = out / task.name
    data = dataset.load(p["data"])
    cfg = model_config(data, p["layers"], p["w"], p["beta"], p["n_soft"], p["soft_sigma"])
    settings = TrainSettings(
        lr=p["lr"], seed=p["seed"], dtype=p["dtype"], engine=p["engine"], threads=p["threads"]
    )
    with training_threads(p["threads"]), hold_folder(folder, "training", CheckpointError):
        run = TrainingRun.open(folder, data, p["data"], cfg, settings)
        run.train(p["epochs"], checkpoint_every=p["checkpoint_every"])
    card = read_card(run.model_path)
    log = read_log(folder / LOG_FILE)
    row = {
        **p,
        "key": task.key,
        "run": task.name,
        "epoch": run.trainer.epoch,
        **(card["last_epoch"] or {}),
        "wall_seconds": card["wall_seconds"],
        "epoch_seconds_median": median(log["seconds"]) if log.get("seconds") else None,
    }
    if p["generate_steps"] > 0:
        row.update(transition_error(run.model_path, p["generate_steps"], p["generate_seed"]))
    return [row]


def transition_error(model_path: Path, steps: int, seed: int) -> dict:
    """The transition MAE [pp] of `steps` steps of the model's prior generation, with its
    standard error, each edge's estimate and standard error, and the unclassified share;
    the whole analysis is written beside the model (`analysis_<steps>_seed<seed>.json`)."""
    model = load_model(model_path)
    if model.spec is None:
        raise SweepError(
            f"{model_path}: the teaching data carried no spec, so its transitions cannot be "
            "analysed; set generate_steps: 0, or train on data made by `torobo dataset`"
        )
    angles = generate(model, steps=steps, seed=seed).angles[0]
    result = analyze(angles, TeachingSpec.from_dict(model.spec))
    result.pop("segments")
    name = f"analysis_{steps}_seed{seed}.json"
    (model_path.parent / name).write_text(json.dumps(result, indent=2))
    t = result["transitions"]
    edges = {}
    for e in t["edges"]:
        edges[f"{e['edge']}_pct"] = e["estimate_pct"]
        edges[f"{e['edge']}_se_pp"] = e["se_pp"]
    return {
        "mae_pp": t["mae_pp"],
        "mae_se_pp": t["mae_se_pp"],
        **edges,
        "unclassified_fraction": result["unclassified_fraction"],
    }
