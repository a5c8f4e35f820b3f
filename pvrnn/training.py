"""Training: back-propagation through time over whole sequences, Adam on the weights and on
every sequence's adaptive variables A (one update per epoch, all sequences at once).

The loss of an epoch is Eq. LossFunction summed over valid steps and sequences and divided by
their number (the mean free energy per sequence-step; Adam does not care about the scale).
Epoch k draws its noise from `noise.epoch_rng(seed, k)`, so a resumed run equals an
uninterrupted one.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from concurrent.futures import Future
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from threadpoolctl import threadpool_limits

from torobo.pvrnn import noise
from torobo.pvrnn.adam import AdamSettings, AdamState, adam_step
from torobo.pvrnn.checkpoint import Checkpoint
from torobo.pvrnn.config import PvrnnConfig
from torobo.pvrnn.dataset import TeachingData
from torobo.pvrnn.encoding import SoftmaxEncoding
from torobo.pvrnn.errors import CheckpointError, ModelConfigError
from torobo.pvrnn.fast import DTYPES, ENGINES, FastTraining, second_thread
from torobo.pvrnn.params import init_params

if TYPE_CHECKING:  # the reference engine loads torch: imported where it is chosen
    from torobo.pvrnn.reference import ReferenceTraining


@dataclass(frozen=True)
class TrainSettings:
    """lr: Adam learning rate; seed: of the initial weights and of every epoch's noise;
    dtype: "float32" or "float64"; engine: "fast" (compiled kernels, `torobo.pvrnn.fast`) or
    "reference" (torch autograd, `torobo.pvrnn.model`), which compute the same epoch;
    threads: 1, or 2 and more to run the batch's two halves at once and draw the next
    epoch's noise while Adam runs (the result does not depend on it)."""

    lr: float = 1e-3
    seed: int = 0
    dtype: str = "float32"
    engine: str = "fast"
    threads: int = 1

    def __post_init__(self) -> None:
        if self.dtype not in DTYPES:
            raise ModelConfigError(f"dtype {self.dtype!r}: use one of {list(DTYPES)}")
        if self.engine not in ENGINES:
            raise ModelConfigError(f"engine {self.engine!r}: use one of {list(ENGINES)}")
        if not (self.lr > 0 and np.isfinite(self.lr)):
            raise ModelConfigError(f"learning rate must be > 0, got {self.lr}")
        if not (isinstance(self.threads, int) and self.threads >= 1):
            raise ModelConfigError(f"threads must be an integer >= 1, got {self.threads!r}")


@contextmanager
def training_threads(threads: int) -> Iterator[None]:
    """The thread budget of a training: `threads` (`TrainSettings.threads`, the batch's two
    halves at once; the reference sets torch's itself) checked, and BLAS on one thread (its
    threads spin after each call and would take the cores from the training's: measured 0.20
    s per epoch with both at two threads, 0.086 s with BLAS at one).

    Raises:
        ModelConfigError: fewer than one thread.
    """
    if threads < 1:
        raise ModelConfigError(f"threads must be at least 1, got {threads}")
    with threadpool_limits(1):
        yield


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
        targets = enc.encode(data.angles).astype(dtype)
        self.mask = data.mask().astype(dtype)
        if resume is None:
            self.params = init_params(cfg, settings.seed, dtype)
            self.A_mu = [np.zeros((n, t, la.z), dtype) for la in cfg.layers]
            self.A_sigma = [np.zeros((n, t, la.z), dtype) for la in cfg.layers]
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
            copy = lambda a: np.array(a, dtype=dtype)  # noqa: E731 (contiguous, own memory)
            self.params = {k: copy(v) for k, v in resume.params.items()}
            self.A_mu = [copy(a) for a in resume.A_mu]
            self.A_sigma = [copy(a) for a in resume.A_sigma]
            self.adam = resume.adam or AdamState()
            self.adam.m = {k: copy(v) for k, v in self.adam.m.items()}
            self.adam.v = {k: copy(v) for k, v in self.adam.v.items()}
            self.epoch = resume.epoch
        self.adam_settings = AdamSettings(lr=settings.lr)
        self._next_noise: tuple[int, Future] | None = None
        self._engine: FastTraining | ReferenceTraining
        if settings.engine == "fast":
            self._engine = FastTraining(cfg, targets, self.mask, dtype, settings.threads)
        else:  # imported only here: the fast path never loads torch
            from torobo.pvrnn.reference import ReferenceTraining

            self._engine = ReferenceTraining(cfg, targets, self.mask, dtype, settings.threads)

    def _trained(self) -> dict[str, np.ndarray]:
        out = dict(self.params)
        for i in range(len(self.cfg.layers)):
            out[f"train.layer{i + 1}.A_mu"] = self.A_mu[i]
            out[f"train.layer{i + 1}.A_sigma"] = self.A_sigma[i]
        return out

    def run_epoch(self) -> EpochLog:
        """One forward pass over all sequences, one backward pass, one Adam update."""
        t0 = time.perf_counter()
        eps = self._noise(self.epoch)
        F, g = self._engine.run(self.params, self.A_mu, self.A_sigma, eps)
        count = float(self.mask.sum())
        e_sum, kl_sums = self._engine.masked_sums()
        grads = dict(g)
        for i in range(len(self.cfg.layers)):
            grads[f"train.layer{i + 1}.A_mu"] = grads.pop(f"A_mu{i}")
            grads[f"train.layer{i + 1}.A_sigma"] = grads.pop(f"A_sigma{i}")
        if self.settings.threads > 1:  # draw the next epoch's noise while Adam runs
            pool = second_thread()
            self._next_noise = (self.epoch + 1, pool.submit(self._draw, self.epoch + 1))
        # the loss is the mean per sequence-step: its gradients, scaled inside Adam
        adam_step(self._trained(), grads, self.adam, self.adam_settings, 1.0 / count)
        self.epoch += 1
        return EpochLog(
            epoch=self.epoch,
            loss=float(F.sum()) / count,
            pred_error=e_sum / count,
            kl=[k / count for k in kl_sums],
            seconds=time.perf_counter() - t0,
        )

    def _draw(self, epoch: int) -> np.ndarray:
        rng = noise.epoch_rng(self.settings.seed, epoch)
        return noise.draw(rng, self.cfg, self.data.n_sequences, self.data.n_steps)

    def _noise(self, epoch: int) -> np.ndarray:
        """Epoch `epoch`'s noise: the one drawn ahead on the second thread, if it is that."""
        ahead, self._next_noise = self._next_noise, None
        if ahead is not None and ahead[0] == epoch:
            return ahead[1].result()
        return self._draw(epoch)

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
