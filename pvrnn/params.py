"""The PV-RNN's parameters as named numpy arrays: names, shapes, initialisation, the bounds of
every log-sigma. Training, checkpoints, the fast path and the planner hold parameters in this
form; only the reference (`torobo.pvrnn.model`, torch autograd) converts them to tensors.

Layers are indexed bottom first: `layer1.*` is next to the output, the last layer the top.
"""

from __future__ import annotations

import math

import numpy as np

from torobo.pvrnn.config import PvrnnConfig
from torobo.pvrnn.errors import ModelConfigError

LOG_SIGMA_MIN = math.log(1e-4)
LOG_SIGMA_MAX = math.log(10.0)
"""Every log-sigma, prior and posterior, is clamped to these bounds: sigma in [1e-4, 10]."""

Params = dict[str, np.ndarray]


def param_shapes(cfg: PvrnnConfig) -> dict[str, tuple[int, ...]]:
    """Name -> shape of every weight and bias, bottom layer first.

    Per layer l (1-based, d = d_l, z = z_l, d' = d_{l+1}):
      W_dd (d, d) recurrent, W_zd (d, z) from z, W_td (d, d') top-down from layer l+1 (absent in
      the top layer), b_h (d,), W_dmu (z, d), b_mu (z,) prior mean, W_dsigma (z, d),
      b_sigma (z,) prior log-sigma. Output: W_o (J * n_soft, d_1), b_o (J * n_soft,), row
      j * n_soft + i is softmax unit i of joint j.
    """
    shapes: dict[str, tuple[int, ...]] = {}
    n = len(cfg.layers)
    for i, layer in enumerate(cfg.layers):
        p = f"layer{i + 1}."
        shapes[p + "W_dd"] = (layer.d, layer.d)
        shapes[p + "W_zd"] = (layer.d, layer.z)
        if i < n - 1:
            shapes[p + "W_td"] = (layer.d, cfg.layers[i + 1].d)
        shapes[p + "b_h"] = (layer.d,)
        shapes[p + "W_dmu"] = (layer.z, layer.d)
        shapes[p + "b_mu"] = (layer.z,)
        shapes[p + "W_dsigma"] = (layer.z, layer.d)
        shapes[p + "b_sigma"] = (layer.z,)
    shapes["output.W_o"] = (cfg.n_out, cfg.layers[0].d)
    shapes["output.b_o"] = (cfg.n_out,)
    return shapes


def init_params(cfg: PvrnnConfig, seed: int, dtype=np.float32) -> Params:
    """Weights Glorot-normal (std sqrt(2 / (fan_in + fan_out))), biases zero; drawn in float64
    from numpy's `default_rng(seed)` in `param_shapes` order so that any implementation can
    reproduce them, then converted to `dtype`."""
    rng = np.random.default_rng(seed)
    params: Params = {}
    for name, shape in param_shapes(cfg).items():
        if len(shape) == 2:
            value = rng.standard_normal(shape) * math.sqrt(2.0 / (shape[0] + shape[1]))
        else:
            value = np.zeros(shape)
        params[name] = value.astype(dtype)
    return params


def check_params(params: Params, cfg: PvrnnConfig) -> None:
    """Raise ModelConfigError unless `params` has exactly the arrays `cfg` needs."""
    shapes = param_shapes(cfg)
    missing = sorted(set(shapes) - set(params))
    extra = sorted(set(params) - set(shapes))
    if missing or extra:
        raise ModelConfigError(
            f"parameters do not fit the architecture: missing {missing}, unexpected {extra}"
        )
    for name, shape in shapes.items():
        if tuple(params[name].shape) != shape:
            raise ModelConfigError(
                f"parameter {name} has shape {tuple(params[name].shape)}, expected {shape}"
            )
