"""`torobo train DATA --out RUN`: train a PV-RNN (default: the paper's network) on teaching data.

The run directory gets `model.safetensors` + `model.json` (the latest state and its card),
`checkpoints/epoch_<N>.safetensors` every `--checkpoint-every` epochs, `log.csv` (loss,
prediction error and KL per layer of every epoch) and `training.png` (the log plotted like the
paper's training figure). `--resume` continues a run where its model left off.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import math
import sys
import time
from pathlib import Path

import numba
import torch
from threadpoolctl import threadpool_limits

from torobo.pvrnn import dataset
from torobo.pvrnn.checkpoint import (
    FORMAT_NAME,
    FORMAT_VERSION,
    MODEL_FILE,
    load_checkpoint,
    save_checkpoint,
)
from torobo.pvrnn.config import PvrnnConfig, parse_layers
from torobo.pvrnn.errors import CheckpointError, ModelConfigError, TrainingError
from torobo.pvrnn.training import ENGINES, EpochLog, Trainer, TrainSettings
from torobo.tools.pvrnn_io import code_version

LOG_FILE = "log.csv"
PLOT_FILE = "training.png"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train a PV-RNN on teaching data (BPTT, Adam)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("data", help="teaching data (.npz from `torobo dataset`, or a .csv recording)")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument(
        "--layers",
        default="60:6:3,30:3:9",
        help="d:z:tau per layer, bottom (layer 1) first (default: the paper's 60:6:3,30:3:9)",
    )
    p.add_argument(
        "--w", default="0.01", help="meta-prior w: one value or one per layer (default 0.01)"
    )
    p.add_argument(
        "--beta",
        default="1.0",
        help="meta-prior beta at t = 1: one value or one per layer (default 1)",
    )
    p.add_argument("--n-soft", type=int, default=10, help="softmax units per joint (default 10)")
    p.add_argument(
        "--soft-sigma", type=float, default=0.05, help="softmax encoding width (default 0.05)"
    )
    p.add_argument(
        "--epochs", type=int, default=50000, help="train until this epoch (default 50000)"
    )
    p.add_argument(
        "--minutes",
        type=float,
        default=None,
        help="stop after this wall time [min], saving the model",
    )
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default 0.001)")
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the weights and the noise (default 0)"
    )
    p.add_argument("--dtype", choices=["float32", "float64"], default="float32")
    p.add_argument(
        "--engine",
        choices=list(ENGINES),
        default="fast",
        help="fast: compiled kernels (default); reference: torch autograd (same numbers, slower)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="threads of the fast engine, sequences in parallel (default 1; results do not "
        "depend on it; 2 on two cores trains about 1.5x faster)",
    )
    p.add_argument(
        "--checkpoint-every",
        type=int,
        default=1000,
        help="epochs between checkpoints (default 1000)",
    )
    p.add_argument(
        "--print-every", type=int, default=10, help="epochs between progress lines (default 10)"
    )
    p.add_argument(
        "--resume", action="store_true", help="continue the run in --out (settings from its card)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    torch.set_num_threads(1)
    if args.threads < 1:
        raise ModelConfigError(f"--threads must be at least 1, got {args.threads}")
    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    # BLAS (the weight gradients, ~15% of an epoch) on one thread: its threads spin after
    # each call and would take the cores from numba's (measured: 0.20 s per epoch with both
    # at two threads, 0.086 s with BLAS at one)
    with threadpool_limits(1):
        return _train(args)


def _floats(text: str, option: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise ModelConfigError(
            f"{option} {text}: give one number, or one per layer separated by commas"
        ) from None


def _train(args: argparse.Namespace) -> int:
    for option in ("epochs", "checkpoint_every", "print_every"):
        if getattr(args, option) < 1:
            raise ModelConfigError(
                f"--{option.replace('_', '-')} {getattr(args, option)}: must be at least 1"
            )
    out = Path(args.out)
    data = dataset.load(args.data)
    model_path = out / MODEL_FILE
    if args.resume:
        card = (
            json.loads(model_path.with_suffix(".json").read_text())
            if model_path.is_file()
            else None
        )
        if card is None:
            raise CheckpointError(f"{out}: no {MODEL_FILE} to resume; train without --resume first")
        ckpt = load_checkpoint(model_path)
        if ckpt.fingerprint != data.fingerprint():
            raise CheckpointError(
                f"{out} was trained on other data (sha256 {ckpt.fingerprint[:16]}, given "
                f"{data.fingerprint()[:16]}); "
                "resume with the same data file"
            )
        cfg = ckpt.cfg
        t = card["training"]
        settings = TrainSettings(
            lr=t["lr"], seed=t["seed"], dtype=t["dtype"], engine=t.get("engine", args.engine)
        )
        trainer = Trainer(cfg, data, settings, resume=ckpt)
        _truncate_log(out / LOG_FILE, trainer.epoch)
        wall_before = float(card.get("wall_seconds", 0.0))
    else:
        if model_path.exists():
            raise CheckpointError(
                f"{out} already holds a model; pass --resume to continue it or choose another --out"
            )
        w = _floats(args.w, "--w")
        beta = _floats(args.beta, "--beta")
        cfg = PvrnnConfig(
            layers=parse_layers(args.layers, w, beta),
            joint_names=data.joint_names,
            joint_ranges=tuple(map(tuple, data.joint_ranges.tolist())),
            n_soft=args.n_soft,
            soft_sigma=args.soft_sigma,
        )
        settings = TrainSettings(lr=args.lr, seed=args.seed, dtype=args.dtype, engine=args.engine)
        trainer = Trainer(cfg, data, settings)
        wall_before = 0.0
    out.mkdir(parents=True, exist_ok=True)
    source = {
        "path": str(args.data),
        "sequences": data.n_sequences,
        "steps": int(data.lengths.sum()),
    }

    t_start = time.perf_counter()
    last = None
    diverged = False
    try:
        with (out / LOG_FILE).open("a", newline="") as fh:
            writer = csv.writer(fh)
            if fh.tell() == 0:
                writer.writerow(log_header(len(cfg.layers)))
            while trainer.epoch < args.epochs:
                last = trainer.run_epoch()
                writer.writerow(log_row(last))
                if not math.isfinite(last.loss):
                    diverged = True
                    raise TrainingError(
                        f"the loss became {last.loss} at epoch {last.epoch}; {model_path} keeps "
                        "the last saved state; retrain with a smaller --lr or resume from "
                        "a checkpoint in checkpoints/"
                    )
                if last.epoch % args.print_every == 0 or last.epoch == args.epochs:
                    fh.flush()
                    _progress(last, args.epochs, t_start, trainer.epoch)
                if last.epoch % args.checkpoint_every == 0:
                    fh.flush()
                    wall = wall_before + time.perf_counter() - t_start
                    save_checkpoint(
                        out / "checkpoints" / f"epoch_{last.epoch:06d}.safetensors",
                        trainer.checkpoint(),
                        model_card(trainer, source, wall, last),
                    )
                    save_checkpoint(
                        model_path, trainer.checkpoint(), model_card(trainer, source, wall, last)
                    )
                if (
                    args.minutes is not None
                    and time.perf_counter() - t_start >= 60.0 * args.minutes
                ):
                    print(
                        f"time limit of {args.minutes:g} min reached at epoch {trainer.epoch}",
                        file=sys.stderr,
                    )
                    break
    finally:
        if not diverged:  # never overwrite the last good model with a diverged one
            wall = wall_before + time.perf_counter() - t_start
            card = model_card(trainer, source, wall, last)
            save_checkpoint(model_path, trainer.checkpoint(), card)
        plot_log(out / LOG_FILE, out / PLOT_FILE)
    print(f"saved {model_path} (epoch {trainer.epoch}) and {out / PLOT_FILE}")
    return 0


def model_card(trainer: Trainer, source: dict, wall_seconds: float, last: EpochLog | None) -> dict:
    """The readable description of a checkpoint (written as model.json beside it)."""
    cfg, s = trainer.cfg, trainer.settings
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "model": "PV-RNN (Sawada, Ohata, Tani), layer 1 = bottom",
        "architecture": cfg.to_dict(),
        "training": {
            "epochs": trainer.epoch,
            "lr": s.lr,
            "seed": s.seed,
            "dtype": s.dtype,
            "engine": s.engine,
            "optimizer": {"name": "Adam", "beta1": 0.9, "beta2": 0.999, "eps": 1e-8},
            "loss": "Eq. LossFunction, mean per valid sequence-step; full-batch BPTT over "
            "whole sequences",
            "noise": "numpy default_rng([seed, epoch]).standard_normal((N, T, sum z))",
        },
        "data": {
            **source,
            "sha256": trainer.data.fingerprint(),
            "joint_names": list(cfg.joint_names),
        },
        "last_epoch": None
        if last is None
        else {
            "loss": last.loss,
            "pred_error": last.pred_error,
            **{f"kl_layer{i + 1}": k for i, k in enumerate(last.kl)},
        },
        "wall_seconds": wall_seconds,
        "threads": numba.get_num_threads() if s.engine == "fast" else torch.get_num_threads(),
        "code_version": code_version(),
        "written": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }


def log_header(n_layers: int) -> list[str]:
    return [
        "epoch",
        "loss",
        "pred_error",
        *[f"kl_layer{i + 1}" for i in range(n_layers)],
        "seconds",
    ]


def log_row(log: EpochLog) -> list[str]:
    return [
        str(log.epoch),
        f"{log.loss:.8g}",
        f"{log.pred_error:.8g}",
        *[f"{k:.8g}" for k in log.kl],
        f"{log.seconds:.4f}",
    ]


def read_log(path: Path) -> dict[str, list[float]]:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: [float(r[k]) for r in rows] for k in (rows[0].keys() if rows else [])}


def plot_log(log_path: Path, out: Path) -> None:
    """Like the paper's training figure: KL of each layer (top first) and the prediction error
    against the epoch, log scale."""
    if not log_path.is_file():
        return
    log = read_log(log_path)
    if not log.get("epoch"):
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kl_keys = sorted((k for k in log if k.startswith("kl_layer")), reverse=True)
    panels = [(k, f"KL divergence, layer {k[len('kl_layer') :]}") for k in kl_keys]
    panels.append(("pred_error", "prediction error"))
    fig, axes = plt.subplots(
        1, len(panels), figsize=(4 * len(panels), 3.2), constrained_layout=True
    )
    for ax, (key, title), letter in zip(axes, panels, "abcdefgh", strict=False):
        ax.semilogy(log["epoch"], log[key], lw=1)
        ax.set_title(f"({letter}) {title}")
        ax.set_xlabel("epoch")
        ax.grid(True, which="both", alpha=0.3)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def _truncate_log(path: Path, epoch: int) -> None:
    """Drop log rows after `epoch` (written after the checkpoint a run resumes from)."""
    if not path.is_file():
        return
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    keep = [rows[0]] + [r for r in rows[1:] if int(r[0]) <= epoch] if rows else []
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows(keep)


def _progress(log: EpochLog, total: int, t_start: float, epoch: int) -> None:
    kl = " ".join(f"{k:.3e}" for k in log.kl)
    print(
        f"epoch {log.epoch}/{total}  loss {log.loss:.4e}  pred.err {log.pred_error:.4e}  kl {kl}  "
        f"{log.seconds:.3f} s/epoch  elapsed {time.perf_counter() - t_start:.0f} s",
        file=sys.stderr,
        flush=True,
    )
