"""Adam, written out so that training and error regression (and any other implementation of
them) apply exactly the same update.

    m <- beta1 m + (1 - beta1) g
    v <- beta2 v + (1 - beta2) g^2
    p <- p - lr * (m / (1 - beta1^k)) / (sqrt(v / (1 - beta2^k)) + eps)       (k: step count)

This is torch.optim.Adam's update (no weight decay, no amsgrad); tests hold them equal. One
compiled loop (`torobo.pvrnn.kernels.adam`) applies it, here and inside error regression.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from torobo.pvrnn import kernels


@dataclass
class AdamState:
    """Step count k and the moments m, v of every parameter (by name)."""

    step: int = 0
    m: dict[str, np.ndarray] = field(default_factory=dict)
    v: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class AdamSettings:
    lr: float = 1e-3
    beta1: float = 0.9
    beta2: float = 0.999
    eps: float = 1e-8


def adam_step(
    params: dict[str, np.ndarray],
    grads: dict[str, np.ndarray],
    state: AdamState,
    settings: AdamSettings,
    scale: float = 1.0,
) -> None:
    """Update `params` (C-contiguous arrays) in place with their gradients `grads` times
    `scale` (folded into the update's constants: no pass over the gradients); moments start
    at zero on first use."""
    state.step += 1
    steps: dict = {}
    for name, p in params.items():
        if not p.flags.c_contiguous:
            raise ValueError(f"Adam updates {name} in place: it must be C-contiguous")
        m = state.m.setdefault(name, np.zeros_like(p))
        v = state.v.setdefault(name, np.zeros_like(p))
        g = np.ascontiguousarray(grads[name], dtype=p.dtype)
        if p.dtype not in steps:
            s = settings
            steps[p.dtype] = kernels.adam_constants(
                s.lr, s.beta1, s.beta2, s.eps, state.step, scale, p.dtype.type
            )
        kernels.adam(p.reshape(-1), g.reshape(-1), m.reshape(-1), v.reshape(-1), steps[p.dtype])
