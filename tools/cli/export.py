"""`torobo export RUN --out DIR`: an inference copy of a trained PV-RNN: its weights, teaching
spec and model card, with the training log and plot, without the training state (adaptive
variables and optimizer moments, which only resuming needs). This is how the bundled models
of `configs/models/` were made."""

from __future__ import annotations

import argparse
from pathlib import Path

from torobo.pvrnn.run import LOG_FILE, export
from torobo.tools.view.training import PLOT_FILE, plot_log


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", description=__doc__)
    p.add_argument("run", help="run directory or checkpoint (.safetensors)")
    p.add_argument("--out", required=True, help="directory to write model.safetensors into")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path, epoch = export(args.run, args.out)
    out = Path(args.out)
    plot_log(out / LOG_FILE, out / PLOT_FILE)
    print(f"wrote {path} (epoch {epoch}, {path.stat().st_size / 1024:.0f} KiB)")
    return 0
