"""Training: back-propagation through time over whole sequences, Adam on the weights and on
every sequence's adaptive variables A (one update per epoch, all sequences at once).

The loss of an epoch is Eq. LossFunction summed over valid steps and sequences and divided by
their number (the mean free energy per sequence-step; Adam does not care about the scale).
Epoch k draws its noise from `noise.epoch_rng(seed, k)`, so a resumed run equals an
uninterrupted one.
"""

from __future__ import annotations

import time
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np
import torch

from torobo.pvrnn import noise
from torobo.pvrnn.adam import AdamSettings, AdamState, adam_step
from torobo.pvrnn.checkpoint import Checkpoint
from torobo.pvrnn.config import PvrnnConfig
from torobo.pvrnn.dataset import TeachingData
from torobo.pvrnn.encoding import SoftmaxEncoding
from torobo.pvrnn.errors import CheckpointError, ModelConfigError
from torobo.pvrnn.fast import DTYPES, ENGINES, NP_DTYPES, FastTraining, helper_thread
from torobo.pvrnn.model import forward, free_energy, init_params


@dataclass(frozen=True)
class TrainSettings:
    """lr: Adam learning rate; seed: of the initial weights and of every epoch's noise;
    dtype: "float32" or "float64"; engine: "fast" (compiled kernels, `torobo.pvrnn.fast`) or
    "reference" (torch autograd, `torobo.pvrnn.model`), which compute the same epoch."""

    lr: float = 1e-3
    seed: int = 0
    dtype: str = "float32"
    engine: str = "fast"

    def __post_init__(self) -> None:
        if self.dtype not in DTYPES:
            raise ModelConfigError(f"dtype {self.dtype!r}: use one of {list(DTYPES)}")
        if self.engine not in ENGINES:
            raise ModelConfigError(f"engine {self.engine!r}: use one of {list(ENGINES)}")
        if not (self.lr > 0 and np.isfinite(self.lr)):
            raise ModelConfigError(f"learning rate must be > 0, got {self.lr}")


@dataclass
class EpochLog:
    """One epoch's numbers, means per valid sequence-step: the loss (free energy), the
    prediction error e_t and the KL r_t of each layer (bottom first, unweighted)."""

    epoch: int
    loss: float
    pred_error: float
    kl: list[float] = field(default_factory=list)
    seconds: float = 0.0


class Trainer:
    """Trains `cfg` on `data`. With `resume`, continues a checkpoint (same architecture, same
    data shape); otherwise starts from weights drawn with the seed and A = 0."""

    def __init__(
        self,
        cfg: PvrnnConfig,
        data: TeachingData,
        settings: TrainSettings,
        resume: Checkpoint | None = None,
    ) -> None:
        if tuple(data.joint_names) != cfg.joint_names:
            raise ModelConfigError(
                f"data joints {list(data.joint_names)} differ from the model's "
                f"{list(cfg.joint_names)}"
            )
        self.cfg, self.data, self.settings = cfg, data, settings
        dtype = DTYPES[settings.dtype]
        n, t = data.n_sequences, data.n_steps
        enc = SoftmaxEncoding(cfg.joint_ranges, cfg.n_soft, cfg.soft_sigma)
        self.targets = torch.tensor(enc.encode(data.angles), dtype=dtype)
        self.mask = torch.tensor(data.mask(), dtype=dtype)
        if resume is None:
            self.params = init_params(cfg, settings.seed, dtype)
            self.A_mu = [torch.zeros(n, t, la.z, dtype=dtype) for la in cfg.layers]
            self.A_sigma = [torch.zeros(n, t, la.z, dtype=dtype) for la in cfg.layers]
            self.adam = AdamState()
            self.epoch = 0
        else:
            if resume.cfg.architecture() != cfg.architecture():
                raise CheckpointError(
                    f"cannot resume: checkpoint architecture {resume.cfg.architecture()} "
                    f"differs from {cfg.architecture()}"
                )
            if not resume.A_mu or tuple(resume.A_mu[0].shape[:2]) != (n, t):
                shape = tuple(resume.A_mu[0].shape[:2]) if resume.A_mu else None
                raise CheckpointError(
                    "cannot resume: checkpoint has adaptive variables for (sequences, steps) "
                    f"= {shape}, "
                    f"the data has {(n, t)}"
                )
            self.params = {k: v.to(dtype).clone() for k, v in resume.params.items()}
            self.A_mu = [a.to(dtype).clone() for a in resume.A_mu]
            self.A_sigma = [a.to(dtype).clone() for a in resume.A_sigma]
            self.adam = resume.adam or AdamState()
            self.adam.m = {k: v.to(dtype) for k, v in self.adam.m.items()}
            self.adam.v = {k: v.to(dtype) for k, v in self.adam.v.items()}
            self.epoch = resume.epoch
        self.adam_settings = AdamSettings(lr=settings.lr)
        self._next_noise: tuple[int, Future] | None = None
        self._fast = (
            FastTraining(cfg, self.targets.numpy(), self.mask.numpy(), NP_DTYPES[dtype])
            if settings.engine == "fast"
            else None
        )

    def _trained(self) -> dict[str, torch.Tensor]:
        out = dict(self.params)
        for i in range(len(self.cfg.layers)):
            out[f"train.layer{i + 1}.A_mu"] = self.A_mu[i]
            out[f"train.layer{i + 1}.A_sigma"] = self.A_sigma[i]
        return out

    def run_epoch(self) -> EpochLog:
        """One forward pass over all sequences, one backward pass, one Adam update."""
        t0 = time.perf_counter()
        eps = self._noise(self.epoch)
        leaves = self._trained()
        count = self.mask.sum()
        if self._fast is not None:
            loss, pred_error, kl, grads = self._fast_gradients(eps, leaves, float(count))
        else:
            loss, pred_error, kl, grads = self._reference_gradients(eps, leaves, count)
        pool = helper_thread()  # draw the next epoch's noise while Adam runs
        if pool is not None:
            self._next_noise = (self.epoch + 1, pool.submit(self._draw, self.epoch + 1))
        adam_step(leaves, grads, self.adam, self.adam_settings)
        self.epoch += 1
        return EpochLog(
            epoch=self.epoch,
            loss=loss,
            pred_error=pred_error,
            kl=kl,
            seconds=time.perf_counter() - t0,
        )

    def _draw(self, epoch: int) -> np.ndarray:
        rng = noise.epoch_rng(self.settings.seed, epoch)
        return noise.draw(rng, self.cfg, self.data.n_sequences, self.data.n_steps)

    def _noise(self, epoch: int) -> np.ndarray:
        """Epoch `epoch`'s noise: the one drawn ahead on the helper thread, if it is that."""
        ahead, self._next_noise = self._next_noise, None
        if ahead is not None and ahead[0] == epoch:
            return ahead[1].result()
        return self._draw(epoch)

    def _reference_gradients(self, eps: np.ndarray, leaves: dict, count: torch.Tensor):
        dtype = DTYPES[self.settings.dtype]
        for v in leaves.values():
            v.requires_grad_(True)
        trace = forward(
            self.params,
            self.cfg,
            self.A_mu,
            self.A_sigma,
            noise.split(eps, self.cfg, dtype),
            targets=self.targets,
        )
        loss = free_energy(trace, self.cfg, mask=self.mask).sum() / count
        grads = dict(zip(leaves, torch.autograd.grad(loss, list(leaves.values())), strict=True))
        for v in leaves.values():
            v.requires_grad_(False)
        with torch.no_grad():
            pred_error = float((trace.e * self.mask).sum() / count)
            kl = [float((k * self.mask).sum() / count) for k in trace.kl]
        return float(loss.detach()), pred_error, kl, grads

    def _fast_gradients(self, eps: np.ndarray, leaves: dict, count: float):
        F, g = self._fast.run(self.params, self.A_mu, self.A_sigma, eps)
        ws, mask = self._fast.ws, self._fast.mask
        grads = {}
        for name in leaves:
            key = name
            if name.startswith("train.layer"):  # train.layer<l>.A_mu -> A_mu<l-1>
                layer, kind = name.removeprefix("train.layer").split(".")
                key = f"{kind}{int(layer) - 1}"
            grads[name] = torch.from_numpy(np.asarray(g[key] / count, dtype=ws.E.dtype))
        pred_error = float((ws.E * mask).sum() / count)
        kl = [float((k * mask).sum() / count) for k in ws.KL]
        return float(F.sum() / count), pred_error, kl, grads

    def checkpoint(self) -> Checkpoint:
        return Checkpoint(
            cfg=self.cfg,
            params=self.params,
            epoch=self.epoch,
            A_mu=self.A_mu,
            A_sigma=self.A_sigma,
            adam=self.adam,
            spec=self.data.spec.to_dict() if self.data.spec is not None else None,
            fingerprint=self.data.fingerprint(),
        )
