"""A training run on disk, and training into it.

A run directory holds `model.safetensors` + `model.json` (the latest state and its card),
`checkpoints/epoch_<N>.safetensors` (with their cards), and `log.csv` (loss, prediction error
and KL per layer of every epoch). `TrainingRun.start` begins a run, `TrainingRun.resume`
continues one where its model left off (same data, settings from its card); `export` copies a
run's model without its training state, with a thinned log (how the bundled models of
`configs/models/` were made).
"""

from __future__ import annotations

import csv
import datetime as dt
import math
import subprocess
import time
import tomllib
from collections.abc import Callable, Iterable
from dataclasses import replace
from importlib import metadata
from pathlib import Path

from torobo.files import clip
from torobo.pvrnn.checkpoint import (
    FORMAT_NAME,
    FORMAT_VERSION,
    MODEL_FILE,
    load_checkpoint,
    read_card,
    resolve,
    save_checkpoint,
)
from torobo.pvrnn.config import PvrnnConfig
from torobo.pvrnn.dataset import TeachingData
from torobo.pvrnn.errors import CheckpointError, TrainingError
from torobo.pvrnn.training import EpochLog, Trainer, TrainSettings

LOG_FILE = "log.csv"
RUN_OPTIONS = ("layers", "w", "beta", "n_soft", "soft_sigma", "lr", "seed", "dtype", "engine")
"""The settings of a run a resume keeps (`torobo train`'s options): the network and its
training; `--threads` may change (the result does not depend on it)."""
EXPORT_LOG_ROWS = 2000  # rows of the training log an export keeps (evenly spaced epochs)


class TrainingRun:
    """A run directory and the trainer that continues it.

    Args:
        out: the run directory.
        trainer: the trainer, at the run's epoch.
        data_path: the teaching data file (recorded in the card).
        wall_before: training wall time of the run before this session [s].
    """

    def __init__(
        self, out: Path, trainer: Trainer, data_path: str | Path, wall_before: float
    ) -> None:
        self.out = out
        self.trainer = trainer
        self.wall_before = wall_before
        data = trainer.data
        self.source = {
            "path": str(data_path),
            "sequences": data.n_sequences,
            "steps": int(data.lengths.sum()),
        }

    @property
    def model_path(self) -> Path:
        return self.out / MODEL_FILE

    @classmethod
    def start(
        cls,
        out: str | Path,
        data: TeachingData,
        data_path: str | Path,
        cfg: PvrnnConfig,
        settings: TrainSettings,
    ) -> TrainingRun:
        """A new run in `out` of `cfg` on `data` (read from `data_path`).

        Raises:
            CheckpointError: `out` holds a model already.
        """
        out = Path(out)
        if (out / MODEL_FILE).exists():
            raise CheckpointError(
                f"{out} already holds a model; pass --resume to continue it or choose another --out"
            )
        return cls(out, Trainer(cfg, data, settings), data_path, 0.0)

    @classmethod
    def resume(
        cls,
        out: str | Path,
        data: TeachingData,
        data_path: str | Path,
        engine: str,
        threads: int = 1,
    ) -> TrainingRun:
        """The run in `out`, continued on `data` (read from `data_path`, the data it was
        trained on) with the settings of its card (`engine` where the card names none) on
        `threads` threads; nothing is written until it trains (`train` drops the log's rows
        after its model's epoch).

        Raises:
            CheckpointError: no model to resume, or other data than it was trained on.
        """
        out = Path(out)
        model_path = out / MODEL_FILE
        card = read_card(model_path) if model_path.is_file() else {}
        if not card:
            raise CheckpointError(
                f"{out}: no {MODEL_FILE} with its model.json to resume; train without --resume "
                "first"
            )
        ckpt = load_checkpoint(model_path)
        if ckpt.fingerprint != data.fingerprint():
            raise CheckpointError(
                f"{out} was trained on other data (sha256 {ckpt.fingerprint[:16]}, given "
                f"{data.fingerprint()[:16]}); "
                "resume with the same data file"
            )
        t = card["training"]
        settings = TrainSettings(
            lr=t["lr"],
            seed=t["seed"],
            dtype=t["dtype"],
            engine=t.get("engine", engine),
            threads=threads,
        )
        trainer = Trainer(ckpt.cfg, data, settings, resume=ckpt)
        return cls(out, trainer, data_path, float(card.get("wall_seconds", 0.0)))

    @classmethod
    def open(
        cls,
        out: str | Path,
        data: TeachingData,
        data_path: str | Path,
        cfg: PvrnnConfig,
        settings: TrainSettings,
    ) -> TrainingRun:
        """The run in `out` continued where it holds a model (`resume`), else a new one
        (`start`): a sweep's training task, which may be interrupted and run again.

        Raises:
            CheckpointError: `out` holds a run of another network or other settings (lr,
                seed, dtype) than `cfg` and `settings`.
        """
        if not (Path(out) / MODEL_FILE).exists():
            return cls.start(out, data, data_path, cfg, settings)
        run = cls.resume(out, data, data_path, settings.engine)
        run.check_settings(cfg, settings, RUN_OPTIONS, "give this one another folder")
        return run

    def check_settings(
        self,
        cfg: PvrnnConfig,
        settings: TrainSettings,
        names: Iterable[str],
        advice: str,
        prefix: str = "",
    ) -> None:
        """Refuse a resume asked with settings `names` (of `RUN_OPTIONS`) of `cfg` and
        `settings` other than the run's: the run keeps its own, so a silently ignored
        `--lr` would train on with one the user did not mean.

        Raises:
            CheckpointError: naming each such option (after `prefix`), the value given and
                the run's, then `advice`.
        """
        held = run_options(self.trainer.cfg, self.trainer.settings)
        given = run_options(cfg, settings)
        differ = [
            f"{prefix}{n.replace('_', '-') if prefix else n} {given[n]} given, the run's {held[n]}"
            for n in names
            if given[n] != held[n]
        ]
        if differ:
            raise CheckpointError(
                f"{self.out} holds a run of other settings ({'; '.join(differ)}); {advice}"
            )

    def train(
        self,
        epochs: int,
        *,
        checkpoint_every: int,
        minutes: float | None = None,
        progress: Callable[[EpochLog, float], None] | None = None,
        progress_every: int = 10,
    ) -> bool:
        """Train until epoch `epochs` (or `minutes` of wall time), logging every epoch,
        checkpointing every `checkpoint_every`, calling `progress(log, elapsed_s)` every
        `progress_every` epochs; the model is saved at the end, also when interrupted, unless
        the loss diverged. Returns True when the time limit ended the training.

        Raises:
            TrainingError: the loss became non-finite (the last saved model is kept).
        """
        trainer, out = self.trainer, self.out
        self.out.mkdir(parents=True, exist_ok=True)
        _truncate_log(out / LOG_FILE, trainer.epoch)  # rows written after the saved model
        t_start = time.perf_counter()
        last = None
        diverged = timed_out = False
        try:
            with (out / LOG_FILE).open("a", newline="") as fh:
                writer = csv.writer(fh)
                if fh.tell() == 0:
                    writer.writerow(log_header(len(trainer.cfg.layers)))
                while trainer.epoch < epochs:
                    last = trainer.run_epoch()
                    writer.writerow(log_row(last))
                    if not math.isfinite(last.loss):
                        diverged = True
                        raise TrainingError(
                            f"the loss became {last.loss} at epoch {last.epoch}; "
                            f"{self.model_path} keeps the last saved state; retrain with a "
                            "smaller --lr or resume from a checkpoint in checkpoints/"
                        )
                    if last.epoch % progress_every == 0 or last.epoch == epochs:
                        fh.flush()
                        if progress is not None:
                            progress(last, time.perf_counter() - t_start)
                    if last.epoch % checkpoint_every == 0:
                        fh.flush()
                        card = self._card(last, t_start)
                        name = f"epoch_{last.epoch:06d}.safetensors"
                        save_checkpoint(out / "checkpoints" / name, trainer.checkpoint(), card)
                        save_checkpoint(self.model_path, trainer.checkpoint(), card)
                    if minutes is not None and time.perf_counter() - t_start >= 60.0 * minutes:
                        timed_out = True
                        break
        finally:
            if not diverged:  # never overwrite the last good model with a diverged one
                save_checkpoint(self.model_path, trainer.checkpoint(), self._card(last, t_start))
        return timed_out

    def _card(self, last: EpochLog | None, t_start: float) -> dict:
        wall = self.wall_before + time.perf_counter() - t_start
        return model_card(self.trainer, self.source, wall, last)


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
        "threads": s.threads,
        "code_version": code_version(),
        "written": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }


def run_options(cfg: PvrnnConfig, settings: TrainSettings) -> dict[str, str]:
    """The `RUN_OPTIONS` of a network and its training as `torobo train` takes them (w and
    beta one per layer), each number exact."""
    layers = cfg.layers
    return {
        "layers": ",".join(f"{la.d}:{la.z}:{_number(la.tau)}" for la in layers),
        "w": ",".join(_number(la.w) for la in layers),
        "beta": ",".join(_number(la.beta) for la in layers),
        "n_soft": str(cfg.n_soft),
        "soft_sigma": _number(cfg.soft_sigma),
        "lr": _number(settings.lr),
        "seed": str(settings.seed),
        "dtype": settings.dtype,
        "engine": settings.engine,
    }


def _number(x: float) -> str:
    """`x` as short as it stays exact (3 for 3.0, 0.001)."""
    short = f"{x:g}"
    return short if float(short) == x else repr(float(x))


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
    """The columns of a training log by name.

    Raises:
        CheckpointError: the log is not one `torobo train` writes (`log_rows`).
    """
    header, rows = log_rows(path)
    return {k: [float(r[i]) for r in rows] for i, k in enumerate(header)}


def log_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    """The header and rows of a training log, checked: the header begins with `epoch`, each
    row has its columns, a whole epoch and numbers; a log of no rows may be empty.

    Raises:
        CheckpointError: a line that breaks this (cut short, edited), by its number.
    """
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            lines = list(csv.reader(fh))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise CheckpointError(f"{path}: not a training log ({exc})") from None
    if not lines:
        return [], []
    header, rows = lines[0], lines[1:]
    if header[:1] != ["epoch"]:
        raise CheckpointError(f"{path}: not a training log (its first column is not `epoch`)")
    for number, row in enumerate(rows, 2):
        try:
            if len(row) != len(header):
                raise ValueError(f"{len(row)} columns, the header {len(header)}")
            int(row[0]), [float(x) for x in row[1:]]
        except ValueError as exc:
            raise CheckpointError(
                f"{path}: line {number} is not a row of the log ({clip(str(exc), 60)}); "
                "restore it, or delete the log to keep training without it"
            ) from None
    return header, rows


def export(run: str | Path, out: str | Path) -> tuple[Path, int]:
    """Copy the model of `run` (a run directory or checkpoint) into `out` without its
    training state (adaptive variables and optimizer moments, which only resuming needs),
    with its card (the data path reduced to its name) and the run's log up to the model's
    epoch, thinned. Returns the model's path and epoch."""
    src = resolve(run)
    ckpt = load_checkpoint(src)
    out = Path(out)
    target = out / MODEL_FILE
    if target.is_file() and (target.resolve() == src.resolve() or _training_state(target)):
        raise CheckpointError(
            f"{out} holds a training run's model (with the training state --resume needs); "
            "exporting over it would lose that state: choose another --out"
        )
    card = read_card(src)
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
    return path, ckpt.epoch


def _training_state(path: Path) -> bool:
    """Whether the checkpoint at `path` holds a run's training state (to resume it)."""
    ckpt = load_checkpoint(path)
    return bool(ckpt.A_mu) or ckpt.adam is not None


def code_version() -> str:
    """`torobo-hri <version>`, plus the git commit (and `-dirty`) when run from a checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        version = metadata.version("torobo-hri")
    except metadata.PackageNotFoundError:  # run from a checkout: read pyproject.toml
        try:
            version = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            version = "unknown"

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()

    try:
        sha = git("rev-parse", "--short=12", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return f"torobo-hri {version}"
    return f"torobo-hri {version} (git {sha}{'-dirty' if dirty else ''})"


def _truncate_log(path: Path, epoch: int) -> None:
    """Drop log rows after `epoch` (written after the checkpoint a run resumes from)."""
    if not path.is_file():
        return
    header, rows = log_rows(path)
    keep = [header, *(r for r in rows if int(r[0]) <= epoch)] if header else []
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows(keep)


def _thin_log(src: Path, dst: Path, last_epoch: int) -> None:
    """The log up to `last_epoch`, every k-th epoch so that at most EXPORT_LOG_ROWS remain."""
    header, rows = log_rows(src)
    body = [r for r in rows if int(r[0]) <= last_epoch]
    step = max(1, -(-len(body) // EXPORT_LOG_ROWS))
    kept = body[::step] + ([body[-1]] if body and (len(body) - 1) % step else [])
    with dst.open("w", newline="") as fh:
        csv.writer(fh).writerows([header, *kept])
