"""The fast path of the PV-RNN equals the reference (torch autograd): losses and gradients of a
training pass, and whole error-regression trajectories, on networks of several shapes."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from numba import njit

from torobo.pvrnn import kernels, noise
from torobo.pvrnn.checkpoint import PvrnnModel
from torobo.pvrnn.config import LayerConfig, PvrnnConfig
from torobo.pvrnn.fast import FastTraining
from torobo.pvrnn.model import forward, free_energy, init_params
from torobo.pvrnn.regression import ErrorRegression, RegressionSettings

SHAPES = {
    "one layer": ((7, 3, 1.0),),
    "paper": ((60, 6, 3.0), (30, 3, 9.0)),
    "three layers": ((9, 2, 2.0), (6, 2, 4.0), (4, 1, 8.0)),
}
TOL = {"float64": 1e-10, "float32": 1e-4}
TORCH = {"float64": torch.float64, "float32": torch.float32}


def _config(layers, joints: int = 3) -> PvrnnConfig:
    return PvrnnConfig(
        layers=tuple(LayerConfig(d, z, tau, w=0.02, beta=0.5) for d, z, tau in layers),
        joint_names=tuple(f"j{i}" for i in range(joints)),
        joint_ranges=tuple((-1.0, 1.0 + i) for i in range(joints)),
        n_soft=5,
    )


def _params(cfg: PvrnnConfig, seed: int, dtype: torch.dtype) -> dict[str, torch.Tensor]:
    """Glorot weights with non-zero biases, so that every term of the loss is exercised."""
    g = torch.Generator().manual_seed(seed)
    params = init_params(cfg, seed, torch.float64)
    return {
        k: (v + 0.2 * torch.randn(v.shape, generator=g, dtype=torch.float64)).to(dtype)
        for k, v in params.items()
    }


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-30))


# every (layers, dtype) compiles the kernels anew: all shapes in float64, one in float32
CASES = [(shape, "float64") for shape in SHAPES] + [("paper", "float32"), ("one layer", "float32")]


@pytest.mark.parametrize(("shape", "dtype"), CASES)
def test_training_pass_equals_reference(shape, dtype):
    """Loss per sequence and the gradients of every weight and of A match autograd (sequences
    of unequal length via the mask; random A, targets and noise)."""
    cfg = _config(SHAPES[shape])
    tdt = TORCH[dtype]
    B, T = 3, 17
    g = torch.Generator().manual_seed(3)
    params = _params(cfg, 1, tdt)
    A_mu = [
        0.5 * torch.randn(B, T, la.z, generator=g, dtype=torch.float64).to(tdt) for la in cfg.layers
    ]
    A_ls = [
        (0.5 * torch.randn(B, T, la.z, generator=g, dtype=torch.float64) - 1).to(tdt)
        for la in cfg.layers
    ]
    targets = torch.softmax(
        2 * torch.randn(B, T, cfg.n_joints, cfg.n_soft, generator=g, dtype=torch.float64), -1
    ).to(tdt)
    mask = torch.ones(B, T, dtype=tdt)
    mask[1, 12:] = 0
    mask[2, 5:] = 0
    eps = noise.draw(np.random.default_rng(4), cfg, B, T)

    leaves = [*params.values(), *A_mu, *A_ls]
    for v in leaves:
        v.requires_grad_(True)
    trace = forward(params, cfg, A_mu, A_ls, noise.split(eps, cfg, tdt), targets=targets)
    F = free_energy(trace, cfg, mask=mask)
    grads = torch.autograd.grad(F.sum(), leaves)
    ref = dict(
        zip(
            [
                *params,
                *(f"A_mu{i}" for i in range(len(A_mu))),
                *(f"A_sigma{i}" for i in range(len(A_ls))),
            ],
            grads,
            strict=True,
        )
    )

    fast = FastTraining(cfg, targets.detach().numpy(), mask.numpy(), targets.detach().numpy().dtype)
    F_fast, g_fast = fast.run(
        {k: v.detach() for k, v in params.items()},
        [a.detach() for a in A_mu],
        [a.detach() for a in A_ls],
        eps,
    )
    assert _rel(F_fast, F.detach().numpy()) < TOL[dtype]
    assert set(g_fast) == set(ref)
    for name, g_ref in ref.items():
        assert _rel(g_fast[name], g_ref.numpy()) < TOL[dtype], name


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_error_regression_trajectories_equal(dtype):
    """For one seed, fast and reference error regression give the same predictions and
    diagnostics step after step, through window growth, sliding and a change of w."""
    cfg = _config(SHAPES["paper"], joints=4)
    model = PvrnnModel(cfg, _params(cfg, 2, torch.float64))
    rng = np.random.default_rng(0)
    angles = np.cumsum(rng.normal(0, 0.1, (14, 4)), axis=0) + 0.5
    runs = {}
    for engine in ("reference", "fast"):
        er = ErrorRegression(
            model,
            RegressionSettings(window=5, iterations=6, lr=0.05, seed=7, engine=engine, dtype=dtype),
        )
        steps = []
        for k, q in enumerate(angles):
            if k == 9:
                er.set_meta_priors(w=[0.1, 0.001])
            steps.append(er.step(q))
        runs[engine] = steps
    tol = TOL[dtype] * (1 if dtype == "float64" else 10)
    for ref, fast in zip(runs["reference"], runs["fast"], strict=True):
        assert fast.window == ref.window
        assert _rel(fast.prediction, ref.prediction) < tol
        assert _rel(fast.prediction_softmax, ref.prediction_softmax) < tol
        assert abs(fast.error - ref.error) <= tol * max(abs(ref.error), 1e-3)
        if not np.isnan(ref.step_error):
            assert abs(fast.step_error - ref.step_error) <= tol * max(abs(ref.step_error), 1e-3)
        for name in ("kl", "mu_q", "sigma_q", "mu_p", "sigma_p", "next_mu_p", "next_sigma_p", "d"):
            assert _rel(np.hstack(getattr(fast, name)), np.hstack(getattr(ref, name))) < tol, name


def test_vectorized_exp_and_tanh_are_accurate():
    """The kernels' vectorizable exp and tanh match numpy to 1e-15 (float64) and 1e-6 (float32)
    over the range the network meets, saturating cleanly beyond it."""

    @njit
    def run(x, a, b, scratch):
        kernels._vexp(x, a, scratch)
        kernels._vtanh(x, b, scratch)

    for dtype, tol in ((np.float64, 1e-15), (np.float32, 1e-6)):
        x = np.linspace(-30, 30, 20001).astype(dtype)
        a, b = np.empty_like(x), np.empty_like(x)
        run(x, a, b, np.empty(x.size, np.int64))
        ref = x.astype(np.float64)
        assert np.max(np.abs(a / np.exp(ref) - 1)) < 4 * tol
        assert np.max(np.abs(b - np.tanh(ref))) < 2 * tol
    big = np.array([-1e4, 1e4])
    out, th = np.empty(2), np.empty(2)
    run(big, out, th, np.empty(2, np.int64))
    assert np.all(np.isfinite(out))
    assert th.tolist() == [-1.0, 1.0]
