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

from torobo.files import hold_folder
from torobo.pvrnn.config import PvrnnConfig, model_config
from torobo.pvrnn.errors import CheckpointError, ModelConfigError
from torobo.pvrnn.run import LOG_FILE, RUN_OPTIONS, TrainingRun, run_options
from torobo.pvrnn.training import ENGINES, EpochLog, TrainSettings, training_threads
from torobo.tools.view.training import PLOT_FILE, plot_log


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("data", help="teaching data (.npz from `torobo dataset`, or a .csv recording)")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument(
        "--layers",
        action=Given,
        default="60:6:3,30:3:9",
        help="d:z:tau per layer, bottom (layer 1) first (the paper's network)",
    )
    p.add_argument(
        "--w", action=Given, default="0.01", help="meta-prior w: one value or one per layer"
    )
    p.add_argument(
        "--beta",
        action=Given,
        default="1.0",
        help="meta-prior beta at t = 1: one value or one per layer",
    )
    p.add_argument("--n-soft", action=Given, type=int, default=10, help="softmax units per joint")
    p.add_argument(
        "--soft-sigma", action=Given, type=float, default=0.05, help="softmax encoding width [1]"
    )
    p.add_argument("--epochs", type=int, default=50000, help="train until this epoch")
    p.add_argument(
        "--minutes",
        type=float,
        default=None,
        help="stop after this wall time [min], saving the model",
    )
    p.add_argument("--lr", action=Given, type=float, default=1e-3, help="Adam learning rate")
    p.add_argument(
        "--seed", action=Given, type=int, default=0, help="seed of the weights and the noise"
    )
    p.add_argument(
        "--dtype",
        action=Given,
        choices=["float32", "float64"],
        default="float32",
        help="floating-point type of the weights and the computation",
    )
    p.add_argument(
        "--engine",
        action=Given,
        choices=list(ENGINES),
        default="fast",
        help="fast: compiled kernels; reference: torch autograd (same numbers, slower)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="threads: 2 runs the batch's two halves at once (results do not depend on it)",
    )
    p.add_argument(
        "--checkpoint-every",
        type=int,
        default=1000,
        help="epochs between checkpoints",
    )
    p.add_argument(
        "--print-every",
        type=int,
        default=1000,
        help="epochs between log lines above the progress bar (the bar shows every epoch)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--resume", action="store_true", help="continue the run in --out (settings from its card)"
    )
    p.set_defaults(func=run, given=frozenset())


class Given(argparse.Action):
    """Store an option's value and note that it was typed: `--resume` refuses a typed run
    setting other than the run's, and takes the run's for the others."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, values)
        namespace.given = namespace.given | {self.dest}


def run(args: argparse.Namespace) -> int:
    with training_threads(args.threads):
        return _train(args)


def _train(args: argparse.Namespace) -> int:
    from torobo.pvrnn import dataset

    for option in ("epochs", "checkpoint_every", "print_every"):
        if getattr(args, option) < 1:
            raise ModelConfigError(
                f"--{option.replace('_', '-')} {getattr(args, option)}: must be at least 1"
            )
    data = dataset.load(args.data)
    with hold_folder(args.out, "training", CheckpointError):
        if args.resume:
            run = TrainingRun.resume(args.out, data, args.data, args.engine, args.threads)
            held = run_options(run.trainer.cfg, run.trainer.settings)
            given = [k for k in RUN_OPTIONS if k in args.given]
            if given:
                layers = args.layers if "layers" in args.given else held["layers"]
                cfg, settings = _network(args, data, layers)
                advice = "resume without them (the run keeps its own) or train into another --out"
                run.check_settings(cfg, settings, given, advice, prefix="--")
        else:
            run = TrainingRun.start(args.out, data, args.data, *_network(args, data, args.layers))
        return _train_run(args, run)


def _network(args: argparse.Namespace, data, layers: str) -> tuple[PvrnnConfig, TrainSettings]:
    """The network and training settings of the options, with the layers `layers`."""
    cfg = model_config(data, layers, args.w, args.beta, args.n_soft, args.soft_sigma, prefix="--")
    settings = TrainSettings(
        lr=args.lr, seed=args.seed, dtype=args.dtype, engine=args.engine, threads=args.threads
    )
    return cfg, settings


def _train_run(args: argparse.Namespace, run: TrainingRun) -> int:
    from torobo.tools.cli.progress import bars

    with bars(quiet=args.quiet) as bar:
        limit = f" (stops at {args.minutes:g} min)" if args.minutes else ""
        task = bar.add_task(
            f"epoch{limit}", total=args.epochs, completed=run.trainer.epoch, info=""
        )

        def progress(log: EpochLog, elapsed_s: float) -> None:
            kl = " ".join(f"{k:.3e}" for k in log.kl)
            text = (
                f"loss {log.loss:.4e}  prediction error {log.pred_error:.4e} nats  KL {kl} "
                f"nats  {log.seconds:.3f} s/epoch"
            )
            bar.update(task, completed=log.epoch, info=text)
            if log.epoch % args.print_every == 0:
                bar.console.print(
                    f"epoch {log.epoch}/{args.epochs}  {text}  elapsed {elapsed_s:.0f} s"
                )

        try:
            timed_out = run.train(
                args.epochs,
                checkpoint_every=args.checkpoint_every,
                minutes=args.minutes,
                progress=progress,
                progress_every=1,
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
