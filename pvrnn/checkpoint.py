"""Checkpoints: safetensors (tensors only, nothing is unpickled) plus a readable model card.

A checkpoint file holds
  the parameters under their `param_shapes` names (`layer1.W_dd`, ..., `output.b_o`);
  the training sequences' adaptive variables `train.layer<l>.A_mu` / `.A_sigma` (N, T, z);
  Adam's moments `adam.m.<name>` / `adam.v.<name>` of every trained tensor (to resume);
and string metadata: format, format_version, config (JSON of `PvrnnConfig.to_dict`), epoch,
adam_step, the teaching spec (JSON, when the data had one) and the data fingerprint.
The model card (`<checkpoint>.json` beside it) repeats these for people and adds training
settings, code version and results.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from safetensors import SafetensorError, safe_open
from safetensors.numpy import save_file

from torobo.files import quote, read_text
from torobo.pvrnn.adam import AdamState
from torobo.pvrnn.config import PvrnnConfig
from torobo.pvrnn.encoding import SoftmaxEncoding
from torobo.pvrnn.errors import CheckpointError, ModelConfigError
from torobo.pvrnn.params import Params, check_params, param_shapes

FORMAT_NAME = "torobo-pvrnn-checkpoint"
FORMAT_VERSION = 1
MODEL_FILE = "model.safetensors"
MAX_CARD_BYTES = 1 << 20
"""Largest model card read [bytes]; one is about 2 kB."""


@dataclass
class Checkpoint:
    """Everything a checkpoint holds. A_mu, A_sigma: per layer (N, T, z), bottom first, or
    empty lists when saved without training state."""

    cfg: PvrnnConfig
    params: Params
    epoch: int = 0
    A_mu: list[np.ndarray] = field(default_factory=list)
    A_sigma: list[np.ndarray] = field(default_factory=list)
    adam: AdamState | None = None
    spec: dict | None = None
    fingerprint: str = ""


@dataclass
class PvrnnModel:
    """A trained network for inference: its config, parameters and the spec it was taught."""

    cfg: PvrnnConfig
    params: Params
    spec: dict | None = None

    @property
    def encoding(self) -> SoftmaxEncoding:
        return SoftmaxEncoding(self.cfg.joint_ranges, self.cfg.n_soft, self.cfg.soft_sigma)

    def to(self, dtype) -> PvrnnModel:
        """The same network with its parameters in the numpy dtype `dtype` (copies)."""
        return PvrnnModel(
            self.cfg, {k: np.array(v, dtype=dtype) for k, v in self.params.items()}, self.spec
        )


def save_checkpoint(path: str | Path, ckpt: Checkpoint, card: dict | None = None) -> Path:
    """Write `ckpt` to `path` (.safetensors) and, when given, `card` to `path` with .json."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tensors = {name: np.ascontiguousarray(t) for name, t in ckpt.params.items()}
    for i, (am, asg) in enumerate(zip(ckpt.A_mu, ckpt.A_sigma, strict=True)):
        tensors[f"train.layer{i + 1}.A_mu"] = np.ascontiguousarray(am)
        tensors[f"train.layer{i + 1}.A_sigma"] = np.ascontiguousarray(asg)
    if ckpt.adam is not None:
        for name in ckpt.adam.m:
            tensors[f"adam.m.{name}"] = np.ascontiguousarray(ckpt.adam.m[name])
            tensors[f"adam.v.{name}"] = np.ascontiguousarray(ckpt.adam.v[name])
    meta = {
        "format": FORMAT_NAME,
        "format_version": str(FORMAT_VERSION),
        "config": json.dumps(ckpt.cfg.to_dict()),
        "epoch": str(ckpt.epoch),
        "adam_step": str(ckpt.adam.step if ckpt.adam is not None else 0),
        "fingerprint": ckpt.fingerprint,
    }
    if ckpt.spec is not None:
        meta["spec"] = json.dumps(ckpt.spec)
    tmp = path.with_suffix(".tmp")
    save_file(tensors, str(tmp), metadata=meta)
    tmp.replace(path)  # never leave a half-written checkpoint under the real name
    if card is not None:
        path.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
    return path


def resolve(path: str | Path) -> Path:
    """A checkpoint file, or a run directory holding `model.safetensors`."""
    path = Path(path)
    if path.is_dir():
        path = path / MODEL_FILE
    if not path.is_file():
        raise CheckpointError(
            f"{path}: no such checkpoint; give a .safetensors file or a run directory"
        )
    return path


def load_checkpoint(path: str | Path, expect: PvrnnConfig | None = None) -> Checkpoint:
    """Read a checkpoint; with `expect`, require its architecture (layer sizes, joints,
    n_soft) to equal that config's. Raises CheckpointError with what differs."""
    path = resolve(path)
    try:
        with safe_open(str(path), framework="numpy") as f:
            meta = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (safe_open has no iterator)
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{path}: not a readable safetensors file ({exc})") from exc
    if meta.get("format") != FORMAT_NAME:
        raise CheckpointError(f"{path}: not a PV-RNN checkpoint (format {meta.get('format')!r})")
    if meta.get("format_version") != str(FORMAT_VERSION):
        raise CheckpointError(
            f"{path}: checkpoint format version {meta.get('format_version')}, this code reads "
            "version "
            f"{FORMAT_VERSION}; load it with the version that wrote it, or retrain"
        )
    try:
        cfg = PvrnnConfig.from_dict(json.loads(meta["config"]))
    except (KeyError, json.JSONDecodeError, ModelConfigError) as exc:
        raise CheckpointError(f"{path}: bad config in the metadata ({exc})") from exc
    if expect is not None and expect.architecture() != cfg.architecture():
        raise CheckpointError(
            f"{path}: checkpoint architecture {cfg.architecture()} differs from the expected "
            f"{expect.architecture()}; use a checkpoint of this architecture or change the settings"
        )
    params = {k: tensors[k] for k in param_shapes(cfg) if k in tensors}
    try:
        check_params(params, cfg)
    except ModelConfigError as exc:
        raise CheckpointError(f"{path}: {exc}") from exc
    bad = next((k for k, t in params.items() if not np.isfinite(t).all()), None)
    if bad is not None:
        raise CheckpointError(
            f"{path}: weight {bad} holds NaN or inf (a diverged training); use an earlier "
            "checkpoint of the run"
        )
    n = len(cfg.layers)
    A_mu = [
        tensors[f"train.layer{i + 1}.A_mu"]
        for i in range(n)
        if f"train.layer{i + 1}.A_mu" in tensors
    ]
    A_sigma = [
        tensors[f"train.layer{i + 1}.A_sigma"]
        for i in range(n)
        if f"train.layer{i + 1}.A_sigma" in tensors
    ]
    if len(A_mu) not in (0, n) or len(A_sigma) != len(A_mu):
        raise CheckpointError(f"{path}: adaptive variables missing for some layers")
    for i, (am, asg) in enumerate(zip(A_mu, A_sigma, strict=True)):
        z = cfg.layers[i].z
        if (
            am.ndim != 3
            or am.shape[-1] != z
            or am.shape != asg.shape
            or am.shape[:2] != A_mu[0].shape[:2]
        ):
            raise CheckpointError(
                f"{path}: layer {i + 1} adaptive variables have shape {tuple(am.shape)}"
            )
    adam = None
    if any(k.startswith("adam.") for k in tensors):
        adam = AdamState(step=_count(meta, "adam_step", path))
        for k, t in tensors.items():
            if k.startswith("adam.m."):
                adam.m[k[len("adam.m.") :]] = t
            elif k.startswith("adam.v."):
                adam.v[k[len("adam.v.") :]] = t
    try:
        spec = json.loads(meta["spec"]) if "spec" in meta else None
    except json.JSONDecodeError as exc:
        raise CheckpointError(f"{path}: bad teaching spec in the metadata ({exc})") from None
    return Checkpoint(
        cfg=cfg,
        params=params,
        epoch=_count(meta, "epoch", path),
        A_mu=A_mu,
        A_sigma=A_sigma,
        adam=adam,
        spec=spec,
        fingerprint=meta.get("fingerprint", ""),
    )


def _count(meta: dict[str, str], key: str, path: Path) -> int:
    """A whole number >= 0 of the metadata (epoch, adam_step); 0 when absent."""
    text = meta.get(key, "0")
    if not (text.isascii() and text.isdigit()):
        raise CheckpointError(f"{path}: metadata {key} is {text[:40]!r}, not a whole number")
    return int(text)


def read_card(path: str | Path) -> dict:
    """The model card of the checkpoint `path` (`<checkpoint>.json`), its entries that
    resuming, exporting and a sweep's table read checked: `training` (lr > 0, a seed >= 0,
    dtype and engine as text), `data` (its path text) and `last_epoch` (numbers) mappings,
    `wall_seconds` a number >= 0; {} when the checkpoint has no card.

    Raises:
        CheckpointError: the card is not UTF-8 JSON (cut short, say) or an entry is not what
            the code writes; the message names the card and the entry.
    """
    card_path = Path(path).with_suffix(".json")
    if not card_path.is_file():
        return {}
    text = read_text(card_path, CheckpointError, MAX_CARD_BYTES)
    try:
        card = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CheckpointError(f"{card_path}: not a model card ({exc})") from None
    problem = _card_problem(card)
    if problem:
        raise CheckpointError(f"{card_path}: {problem}; restore the card or retrain")
    return card


def _card_problem(card: object) -> str | None:
    """What keeps `card` from being a model card, or None."""
    if not isinstance(card, dict):
        return "not a JSON mapping"
    t = card.get("training")
    if not isinstance(t, dict):
        return "`training` is not a mapping"
    if not (_number(t.get("lr")) and t["lr"] > 0):
        return f"training.lr is {quote(t.get('lr'))}, not a number > 0"
    if not (isinstance(t.get("seed"), int) and not isinstance(t["seed"], bool) and t["seed"] >= 0):
        return f"training.seed is {quote(t.get('seed'))}, not a whole number >= 0"
    for key in ("dtype", "engine"):
        if key in t and not isinstance(t[key], str):
            return f"training.{key} is {quote(t[key])}, not text"
    if "dtype" not in t:
        return "training.dtype is missing"
    data = card.get("data", {})
    if not isinstance(data, dict):
        return "`data` is not a mapping"
    if not isinstance(data.get("path", ""), str):
        return f"data.path is {quote(data['path'])}, not text"
    last = card.get("last_epoch")
    if last is not None and not (isinstance(last, dict) and all(map(_number, last.values()))):
        return "`last_epoch` is not a mapping of numbers"
    wall = card.get("wall_seconds", 0.0)
    if not (_number(wall) and wall >= 0):
        return f"wall_seconds is {quote(wall)}, not a number >= 0"
    return None


def _number(value: object) -> bool:
    """A finite JSON number (not a bool)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def load_model(path: str | Path, dtype=np.float64) -> PvrnnModel:
    """The trained network of a checkpoint (file or run directory), in the numpy `dtype`."""
    ckpt = load_checkpoint(path)
    return PvrnnModel(ckpt.cfg, ckpt.params, ckpt.spec).to(dtype)
