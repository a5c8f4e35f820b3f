"""`torobo train DATA --out RUN`: train a PV-RNN (default: the paper's network) on teaching data.

The run directory gets `model.safetensors` + `model.json` (the latest state and its card),
`checkpoints/epoch_<N>.safetensors` every `--checkpoint-every` epochs, `log.csv` (loss,
prediction error and KL per layer of every epoch; the run's format: `torobo.pvrnn.run`) and
`training.png` (the log plotted like the paper's training figure). `--resume` continues a run
where its model left off.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from torobo.pvrnn import dataset
from torobo.pvrnn.errors import ModelConfigError
from torobo.pvrnn.run import LOG_FILE, TrainingRun, read_log
from torobo.pvrnn.training import ENGINES, EpochLog, TrainSettings
from torobo.tools.sweep.training import model_config, training_threads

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
    with training_threads(args.threads):
        return _train(args)


def _train(args: argparse.Namespace) -> int:
    for option in ("epochs", "checkpoint_every", "print_every"):
        if getattr(args, option) < 1:
            raise ModelConfigError(
                f"--{option.replace('_', '-')} {getattr(args, option)}: must be at least 1"
            )
    data = dataset.load(args.data)
    if args.resume:
        run = TrainingRun.resume(args.out, data, args.data, args.engine)
    else:
        cfg = model_config(
            data, args.layers, args.w, args.beta, args.n_soft, args.soft_sigma, prefix="--"
        )
        settings = TrainSettings(lr=args.lr, seed=args.seed, dtype=args.dtype, engine=args.engine)
        run = TrainingRun.start(args.out, data, args.data, cfg, settings)

    def progress(log: EpochLog, elapsed_s: float) -> None:
        kl = " ".join(f"{k:.3e}" for k in log.kl)
        print(
            f"epoch {log.epoch}/{args.epochs}  loss {log.loss:.4e}  pred.err "
            f"{log.pred_error:.4e}  kl {kl}  {log.seconds:.3f} s/epoch  elapsed {elapsed_s:.0f} s",
            file=sys.stderr,
            flush=True,
        )

    try:
        timed_out = run.train(
            args.epochs,
            checkpoint_every=args.checkpoint_every,
            minutes=args.minutes,
            progress=progress,
            progress_every=args.print_every,
        )
    finally:
        plot_log(run.out / LOG_FILE, run.out / PLOT_FILE)
    if timed_out:
        print(
            f"time limit of {args.minutes:g} min reached at epoch {run.trainer.epoch}",
            file=sys.stderr,
        )
    print(f"saved {run.model_path} (epoch {run.trainer.epoch}) and {run.out / PLOT_FILE}")
    return 0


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
