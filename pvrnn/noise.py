"""The Gaussian noise eps of the reparameterisation, drawn one way everywhere.

Every consumer (training, prior generation, error regression) draws its noise here from a
`numpy.random.Generator`, so another implementation fed the same generator state gets the same
numbers: one call `rng.standard_normal((batch, steps, sum(z)))` in float64, whose last axis is
split into the layers' z units, layer 1 (bottom) first.
"""

from __future__ import annotations

import itertools

import numpy as np

from torobo.pvrnn.config import PvrnnConfig


def draw(rng: np.random.Generator, cfg: PvrnnConfig, batch: int, steps: int) -> np.ndarray:
    """(batch, steps, sum of z sizes) standard normal noise, float64."""
    return rng.standard_normal((batch, steps, sum(cfg.z_sizes)))


def split(eps: np.ndarray, cfg: PvrnnConfig, dtype=np.float64) -> list[np.ndarray]:
    """(..., sum z) -> per layer contiguous (..., z_l) arrays in `dtype`, bottom first."""
    bounds = np.cumsum((0, *cfg.z_sizes))
    return [
        np.ascontiguousarray(eps[..., a:b], dtype=dtype) for a, b in itertools.pairwise(bounds)
    ]


def epoch_rng(seed: int, epoch: int) -> np.random.Generator:
    """The generator of one training epoch: depends only on (seed, epoch), so a resumed run
    draws what an uninterrupted one would."""
    return np.random.default_rng([seed, epoch])
