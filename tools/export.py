"""`torobo export RUN --out DIR`: an inference copy of a trained PV-RNN: its weights, teaching
spec and model card, with the training log and plot, without the training state (adaptive
variables and optimizer moments, which only resuming needs). This is how the bundled models
of `configs/models/` were made."""

from __future__ import annotations

import argparse
import csv
import json
from dataclasses import replace
from pathlib import Path

from torobo.pvrnn.checkpoint import MODEL_FILE, load_checkpoint, resolve, save_checkpoint
from torobo.tools.train import LOG_FILE, PLOT_FILE, plot_log

LOG_ROWS = 2000  # rows of the training log kept (evenly spaced epochs, the last one included)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export", help="copy a trained model without its training state", description=__doc__
    )
    p.add_argument("run", help="run directory or checkpoint (.safetensors)")
    p.add_argument("--out", required=True, help="directory to write model.safetensors into")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    src = resolve(args.run)
    ckpt = load_checkpoint(src)
    out = Path(args.out)
    card_path = src.with_suffix(".json")
    card = json.loads(card_path.read_text()) if card_path.is_file() else {}
    if "path" in card.get("data", {}):  # where the data lay on the training machine: its name
        card["data"]["path"] = Path(card["data"]["path"]).name
    card["exported_from"] = {
        "checkpoint": src.name,
        "epoch": ckpt.epoch,
        "training_state": "dropped (weights only)",
    }
    slim = replace(ckpt, A_mu=[], A_sigma=[], adam=None)
    path = save_checkpoint(out / MODEL_FILE, slim, card)
    run_dir = src.parent.parent if src.parent.name == "checkpoints" else src.parent
    if (run_dir / LOG_FILE).is_file():
        _thin_log(run_dir / LOG_FILE, out / LOG_FILE, ckpt.epoch)
        plot_log(out / LOG_FILE, out / PLOT_FILE)
    print(f"wrote {path} (epoch {ckpt.epoch}, {path.stat().st_size / 1024:.0f} KiB)")
    return 0


def _thin_log(src: Path, dst: Path, last_epoch: int) -> None:
    """The log up to `last_epoch`, every k-th epoch so that at most LOG_ROWS rows remain."""
    with src.open(newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], [r for r in rows[1:] if int(r[0]) <= last_epoch]
    step = max(1, -(-len(body) // LOG_ROWS))
    kept = body[::step] + ([body[-1]] if body and (len(body) - 1) % step else [])
    with dst.open("w", newline="") as fh:
        csv.writer(fh).writerows([header, *kept])
