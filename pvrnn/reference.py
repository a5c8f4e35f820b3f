"""The reference engine behind the interfaces the fast path implements: numpy in, torch
autograd on `torobo.pvrnn.model`, numpy out. `ReferenceTraining` is `FastTraining`'s
counterpart, `ReferenceWindow` `FastWindow`'s. This is the only module besides the model that
imports torch, and the rest of the package imports it only when engine="reference" is chosen,
so a planner or a training on the fast path never loads torch.
"""

from __future__ import annotations

import numpy as np
import torch

from torobo.pvrnn import noise
from torobo.pvrnn.adam import AdamSettings, AdamState, adam_step
from torobo.pvrnn.config import PvrnnConfig
from torobo.pvrnn.fast import WindowTrace
from torobo.pvrnn.model import State, Tensors, forward, free_energy
from torobo.pvrnn.params import Params


def tensors(params: Params) -> Tensors:
    """The parameters as tensors sharing the arrays' memory."""
    return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in params.items()}


def noise_tensors(eps: np.ndarray, cfg: PvrnnConfig, dtype) -> list[torch.Tensor]:
    """(..., sum z) noise -> per layer (..., z_l) tensors in the numpy `dtype`."""
    return [torch.from_numpy(x) for x in noise.split(eps, cfg, dtype)]


class ReferenceTraining:
    """One training pass on torch autograd, as `torobo.pvrnn.fast.FastTraining`: the loss of
    each sequence and the gradients of their sum. torch runs on `threads` threads."""

    def __init__(
        self, cfg: PvrnnConfig, targets: np.ndarray, mask: np.ndarray, dtype, threads: int = 1
    ) -> None:
        torch.set_num_threads(threads)
        self.cfg, self.dtype = cfg, dtype
        self.targets = torch.tensor(targets, dtype=getattr(torch, np.dtype(dtype).name))
        self.mask = torch.tensor(mask, dtype=self.targets.dtype)
        self._sums: tuple[float, list[float]] = (0.0, [])

    def run(
        self, params: Params, A_mu: list[np.ndarray], A_sigma: list[np.ndarray], eps: np.ndarray
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """As `FastTraining.run`."""
        n = len(self.cfg.layers)
        leaves = {
            **{k: torch.tensor(v) for k, v in params.items()},
            **{f"A_mu{i}": torch.tensor(a) for i, a in enumerate(A_mu)},
            **{f"A_sigma{i}": torch.tensor(a) for i, a in enumerate(A_sigma)},
        }
        for v in leaves.values():
            v.requires_grad_(True)
        trace = forward(
            {k: leaves[k] for k in params},
            self.cfg,
            [leaves[f"A_mu{i}"] for i in range(n)],
            [leaves[f"A_sigma{i}"] for i in range(n)],
            noise_tensors(eps, self.cfg, self.dtype),
            targets=self.targets,
        )
        F = free_energy(trace, self.cfg, mask=self.mask)
        assert trace.e is not None  # given the targets
        grads = torch.autograd.grad(F.sum(), list(leaves.values()))
        with torch.no_grad():
            self._sums = (
                float((trace.e * self.mask).sum()),
                [float((k * self.mask).sum()) for k in trace.kl],
            )
        named = {k: g.numpy() for k, g in zip(leaves, grads, strict=True)}
        return F.detach().numpy(), named

    def masked_sums(self) -> tuple[float, list[float]]:
        """As `FastTraining.masked_sums`."""
        return self._sums


class ReferenceWindow:
    """Steps 2 and 3 of error regression on torch autograd, as `FastWindow`; one torch
    thread."""

    def __init__(self, model, dtype) -> None:
        torch.set_num_threads(1)
        self.cfg, self.dtype = model.cfg, dtype
        self.params = tensors(model.params)

    def _state(self, state) -> State:
        h, d = state
        return State(h=[torch.tensor(x) for x in h], d=[torch.tensor(x) for x in d])

    def run(
        self, A_mu, A_sigma, targets, qlogq, eps, state, at_start, w, beta, lr, adam_eps
    ) -> WindowTrace:
        """As `FastWindow.run`: regress A in place, then predict."""
        W = targets.shape[1]
        self._optimize(
            A_mu, A_sigma, targets, eps[:-1, :, :W], state, at_start, w, beta, lr, adam_eps
        )
        return self._predict(A_mu, A_sigma, targets, eps[-1:], state, at_start)

    def _optimize(
        self, A_mu, A_sigma, targets, eps, state, at_start, w, beta, lr, adam_eps
    ) -> None:
        """`len(eps)` Adam updates of A_mu, A_sigma (in place) on F^int; eps (K, 1, W, sum z)."""
        cfg, n = self.cfg, len(self.cfg.layers)
        A = {f"A_mu{i}": a for i, a in enumerate(A_mu)}
        A.update({f"A_sigma{i}": a for i, a in enumerate(A_sigma)})
        tgt = torch.tensor(targets, dtype=self.params["output.b_o"].dtype)
        start = self._state(state)
        adam = AdamState()  # moments reset at every observation
        settings = AdamSettings(lr=lr, eps=adam_eps)
        for k in range(eps.shape[0]):
            leaves = {name: torch.tensor(a, requires_grad=True) for name, a in A.items()}
            trace = forward(
                self.params,
                cfg,
                [leaves[f"A_mu{i}"] for i in range(n)],
                [leaves[f"A_sigma{i}"] for i in range(n)],
                noise_tensors(eps[k], cfg, self.dtype),
                state=start,
                at_start=at_start,
                targets=tgt,
            )
            loss = free_energy(trace, cfg, w, beta, at_start=at_start).sum()
            grads = torch.autograd.grad(loss, list(leaves.values()))
            adam_step(A, {k: g.numpy() for k, g in zip(A, grads, strict=True)}, adam, settings)

    def _predict(self, A_mu, A_sigma, targets, eps, state, at_start) -> WindowTrace:
        """The window on the posterior, then one prior step; eps (1, 1, W + 1, sum z)."""
        with torch.no_grad():
            t = forward(
                self.params,
                self.cfg,
                [torch.tensor(a) for a in A_mu],
                [torch.tensor(a) for a in A_sigma],
                noise_tensors(eps[0], self.cfg, self.dtype),
                state=self._state(state),
                at_start=at_start,
                targets=torch.tensor(targets, dtype=self.params["output.b_o"].dtype),
            )
        first = lambda xs: [x[0].numpy() for x in xs]  # noqa: E731
        assert t.e is not None  # given the targets
        return WindowTrace(
            prob=t.log_p[0].exp().numpy(),
            e=t.e[0].numpy(),
            kl=first(t.kl),
            mu_q=first(t.mu_q),
            sigma_q=first(t.sigma_q),
            mu_p=first(t.mu_p),
            sigma_p=first(t.sigma_p),
            h=first(t.h),
            d=first(t.d),
        )
