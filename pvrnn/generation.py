"""Prior generation: the network runs free from t = 1 with z sampled from its prior, no
observation (the paper's evaluation, 40,000 steps); and the file it is saved in."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torobo.pvrnn import noise
from torobo.pvrnn.checkpoint import PvrnnModel
from torobo.pvrnn.errors import PvrnnError
from torobo.pvrnn.fast import PackedNet, run_prior
from torobo.pvrnn.movement import GENERATED_FORMAT


@dataclass
class Generated:
    """angles: (B, T, J) rad, decoded from softmax (B, T, J, n_soft). latents (if asked):
    name -> (B, T, n) array, names `d_layer<l>`, `z_layer<l>`, `mu_p_layer<l>`,
    `sigma_p_layer<l>`."""

    angles: np.ndarray
    softmax: np.ndarray
    latents: dict[str, np.ndarray] | None = None


def generate(
    model: PvrnnModel, steps: int = 40_000, seed: int = 0, batch: int = 1, latents: bool = False
) -> Generated:
    """`batch` independent runs of `steps` steps in the model's dtype, on the fast path (tests
    hold it equal to the reference's forward pass); noise from numpy default_rng(seed) drawn
    as one (batch, steps, sum z) array (`torobo.pvrnn.noise.draw`)."""
    if steps < 1 or batch < 1:
        raise PvrnnError(f"steps and batch must be >= 1, got {steps}, {batch}")
    cfg = model.cfg
    net = PackedNet(cfg, next(iter(model.params.values())).dtype).load(model.params)
    ws = run_prior(net, noise.draw(np.random.default_rng(seed), cfg, batch, steps))
    batch_major = lambda x: np.ascontiguousarray(x.swapaxes(0, 1))  # noqa: E731
    fw = ws.forward
    probs = batch_major(fw.PROB).reshape(batch, steps, cfg.n_joints, cfg.n_soft)
    out = Generated(angles=model.encoding.decode(probs), softmax=probs)
    if latents:
        out.latents = {}
        for i, la in enumerate(cfg.layers):
            for name, x in (
                ("d", ws.d[i][1:]),
                ("z", fw.XI[i][..., : la.z]),
                ("mu_p", fw.MUP[i]),
                ("sigma_p", fw.SP[i]),
            ):
                out.latents[f"{name}_layer{i + 1}"] = batch_major(x)
    return out


def save_generated(
    path: str | Path, gen: Generated, model: PvrnnModel, model_path: Path, seed: int
) -> None:
    """Write a generation as a compressed .npz: the angles (B, T, J) rad, the joints and
    their ranges, the model's path and teaching spec (JSON), the seed and any latents."""
    arrays = {
        "format": np.array(GENERATED_FORMAT),
        "angles": gen.angles,
        "joint_names": np.array(model.cfg.joint_names),
        "joint_ranges": np.array(model.cfg.joint_ranges),
        "model": np.array(str(model_path)),
        "seed": np.array(seed),
        **(gen.latents or {}),
    }
    if model.spec is not None:
        arrays["spec"] = np.array(json.dumps(model.spec))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)  # type: ignore[arg-type]  # numpy's stub: a key could be allow_pickle
