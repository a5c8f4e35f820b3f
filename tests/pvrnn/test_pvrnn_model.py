"""The PV-RNN core against the paper's equations: shapes, dtypes, a step-by-step transcription,
the KL formula, the loss weights, gradients, numerical safety."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from torobo.pvrnn import noise
from torobo.pvrnn.config import LayerConfig, PvrnnConfig, paper_config
from torobo.pvrnn.errors import ModelConfigError
from torobo.pvrnn.model import State, forward, free_energy, kl_gaussian, prediction_error
from torobo.pvrnn.params import (
    LOG_SIGMA_MAX,
    LOG_SIGMA_MIN,
    check_params,
    init_params,
    param_shapes,
)
from torobo.pvrnn.reference import noise_tensors, tensors

torch.set_num_threads(1)  # the test machine's cores are shared
NP = {torch.float32: np.float32, torch.float64: np.float64}


def tiny_config(n_layers: int = 2) -> PvrnnConfig:
    layers = (
        LayerConfig(5, 2, 2.0, 0.02, 0.5),
        LayerConfig(4, 3, 4.0, 0.05, 2.0),
        LayerConfig(3, 1, 8.0, 0.1, 1.0),
    )
    return PvrnnConfig(
        layers=layers[:n_layers],
        joint_names=("a", "b"),
        joint_ranges=((-1.0, 1.0), (0.0, 2.0)),
        n_soft=4,
        soft_sigma=0.05,
    )


def random_inputs(cfg, batch, n_post, n_total, dtype=torch.float64, seed=0, scale=1.0):
    g = torch.Generator().manual_seed(seed)
    params = {
        k: scale * torch.randn(s, generator=g, dtype=dtype) for k, s in param_shapes(cfg).items()
    }
    A_mu = [torch.randn(batch, n_post, z, generator=g, dtype=dtype) for z in cfg.z_sizes]
    A_sigma = [0.5 * torch.randn(batch, n_post, z, generator=g, dtype=dtype) for z in cfg.z_sizes]
    eps = noise_tensors(
        noise.draw(np.random.default_rng(seed), cfg, batch, n_total), cfg, NP[dtype]
    )
    targets = torch.softmax(
        torch.randn(batch, n_post, cfg.n_joints, cfg.n_soft, generator=g, dtype=dtype), -1
    )
    return params, A_mu, A_sigma, eps, targets


def naive_forward(params, cfg, A_mu, A_sigma, eps, b, at_start=True, h0=None):
    """The paper's equations transcribed literally for one sequence b, one step and one layer at
    a time, in numpy (no batching, no precomputation)."""
    P = {k: v.detach().numpy() for k, v in params.items()}
    L = len(cfg.layers)
    h = [np.zeros(la.d) if h0 is None else h0[i] for i, la in enumerate(cfg.layers)]
    d = [np.tanh(x) for x in h]
    steps = eps[0].shape[1]
    n_post = A_mu[0].shape[1]
    out = {
        "o": [],
        "kl": [[] for _ in range(L)],
        "mu_p": [[] for _ in range(L)],
        "sigma_p": [[] for _ in range(L)],
    }
    for t in range(steps):
        d_prev = [x.copy() for x in d]
        for i in reversed(range(L)):
            p = f"layer{i + 1}."
            tau = cfg.layers[i].tau
            if t == 0 and at_start:
                mu_p, sigma_p = np.zeros(cfg.layers[i].z), np.ones(cfg.layers[i].z)
            else:
                mu_p = np.tanh(P[p + "W_dmu"] @ d_prev[i] + P[p + "b_mu"])
                sigma_p = np.exp(
                    np.clip(
                        P[p + "W_dsigma"] @ d_prev[i] + P[p + "b_sigma"],
                        LOG_SIGMA_MIN,
                        LOG_SIGMA_MAX,
                    )
                )
            e = eps[i][b, t].numpy()
            if t < n_post:
                mu_q = np.tanh(A_mu[i][b, t].detach().numpy())
                sigma_q = np.exp(
                    np.clip(A_sigma[i][b, t].detach().numpy(), LOG_SIGMA_MIN, LOG_SIGMA_MAX)
                )
                z = mu_q + sigma_q * e
                kl = (
                    np.log(sigma_p / sigma_q)
                    + (sigma_q**2 + (mu_q - mu_p) ** 2) / (2 * sigma_p**2)
                    - 0.5
                )
                out["kl"][i].append(kl.sum())
            else:
                z = mu_p + sigma_p * e
            top_down = P[p + "W_td"] @ d[i + 1] if i < L - 1 else 0.0
            h[i] = (1 - 1 / tau) * h[i] + (1 / tau) * (
                P[p + "W_dd"] @ d_prev[i] + P[p + "W_zd"] @ z + top_down + P[p + "b_h"]
            )
            d[i] = np.tanh(h[i])
            out["mu_p"][i].append(mu_p)
            out["sigma_p"][i].append(sigma_p)
        out["o"].append(P["output.W_o"] @ d[0] + P["output.b_o"])
    o = np.array(out["o"]).reshape(steps, cfg.n_joints, cfg.n_soft)
    probs = np.exp(o) / np.exp(o).sum(-1, keepdims=True)
    return probs, [np.array(k) for k in out["kl"]], out, h


@pytest.mark.parametrize("n_layers", [1, 2, 3])
def test_forward_matches_step_by_step_transcription(n_layers):
    """Batched forward equals a literal one-step-one-layer transcription of the equations, for
    posterior steps followed by prior steps, for 1-3 layers."""
    cfg = tiny_config(n_layers)
    params, A_mu, A_sigma, eps, targets = random_inputs(cfg, batch=3, n_post=6, n_total=9)
    trace = forward(params, cfg, A_mu, A_sigma, eps, targets=targets)
    for b in range(3):
        probs, kl, raw, _ = naive_forward(params, cfg, A_mu, A_sigma, eps, b)
        np.testing.assert_allclose(trace.log_p[b].exp().numpy(), probs, rtol=1e-12, atol=1e-14)
        for i in range(n_layers):
            np.testing.assert_allclose(trace.kl[i][b].numpy(), kl[i], rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(
                trace.mu_p[i][b].numpy(), np.array(raw["mu_p"][i]), rtol=1e-12, atol=1e-14
            )
            np.testing.assert_allclose(
                trace.sigma_p[i][b].numpy(), np.array(raw["sigma_p"][i]), rtol=1e-12
            )


def test_forward_from_a_saved_state_not_at_start():
    """Started from a given state with at_start=False, step 1 uses the conditional prior of that
    state's d, and the run continues the way the transcription does."""
    cfg = tiny_config(2)
    params, A_mu, A_sigma, eps, targets = random_inputs(cfg, batch=1, n_post=4, n_total=5, seed=3)
    h0 = [np.random.default_rng(1).standard_normal(la.d) for la in cfg.layers]
    state = State(
        h=[torch.tensor(x)[None] for x in h0], d=[torch.tanh(torch.tensor(x))[None] for x in h0]
    )
    trace = forward(params, cfg, A_mu, A_sigma, eps, state=state, at_start=False, targets=targets)
    probs, kl, _, h_end = naive_forward(params, cfg, A_mu, A_sigma, eps, 0, at_start=False, h0=h0)
    np.testing.assert_allclose(trace.log_p[0].exp().numpy(), probs, rtol=1e-12)
    for i in range(2):
        np.testing.assert_allclose(trace.kl[i][0].numpy(), kl[i], rtol=1e-12)
        np.testing.assert_allclose(trace.state.h[i][0].numpy(), h_end[i], rtol=1e-12)


def test_first_step_top_layer_from_z_and_bias_only():
    """At t = 1 of a sequence the top layer's h is (W_zd z_1 + b_h) / tau: no recurrent input."""
    cfg = tiny_config(2)
    params, A_mu, A_sigma, eps, _ = random_inputs(cfg, batch=2, n_post=1, n_total=1)
    trace = forward(params, cfg, A_mu, A_sigma, eps)
    z = trace.z[1][:, 0]
    expected = (z @ params["layer2.W_zd"].T + params["layer2.b_h"]) / cfg.layers[1].tau
    torch.testing.assert_close(trace.h[1][:, 0], expected, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_shapes_and_dtypes(dtype):
    """Every trace tensor has the documented shape and the inputs' dtype."""
    cfg = paper_config()
    B, Tq, T = 2, 5, 8
    params = init_params(cfg, 0, NP[dtype])
    check_params(params, cfg)
    params = tensors(params)
    A = [torch.zeros(B, Tq, z, dtype=dtype) for z in cfg.z_sizes]
    eps = noise_tensors(noise.draw(np.random.default_rng(0), cfg, B, T), cfg, NP[dtype])
    targets = torch.full((B, Tq, 4, 10), 0.1, dtype=dtype)
    tr = forward(params, cfg, A, A, eps, targets=targets)
    assert tr.log_p.shape == (B, T, 4, 10)
    assert tr.log_p.dtype == dtype
    assert tr.e.shape == (B, Tq)
    assert tr.e.dtype == dtype
    for i, la in enumerate(cfg.layers):
        assert tr.kl[i].shape == (B, Tq)
        assert tr.mu_p[i].shape == tr.sigma_p[i].shape == tr.z[i].shape == (B, T, la.z)
        assert tr.mu_q[i].shape == tr.sigma_q[i].shape == (B, Tq, la.z)
        assert tr.d[i].shape == tr.h[i].shape == (B, T, la.d)
        assert tr.state.d[i].shape == (B, la.d)
        assert tr.state.d[i].dtype == dtype
    assert free_energy(tr, cfg).shape == (B,)


def test_kl_formula_equals_torch_distributions():
    """The closed-form Gaussian KL equals torch.distributions' kl_divergence."""
    g = torch.Generator().manual_seed(0)
    mu_q, mu_p = (
        torch.randn(100, generator=g, dtype=torch.float64),
        torch.randn(100, generator=g, dtype=torch.float64),
    )
    ls_q, ls_p = (
        torch.randn(100, generator=g, dtype=torch.float64),
        torch.randn(100, generator=g, dtype=torch.float64),
    )
    ref = torch.distributions.kl_divergence(
        torch.distributions.Normal(mu_q, ls_q.exp()), torch.distributions.Normal(mu_p, ls_p.exp())
    )
    torch.testing.assert_close(kl_gaussian(mu_q, ls_q, mu_p, ls_p), ref, rtol=1e-12, atol=1e-14)


def test_prediction_error_equals_categorical_kl():
    """e_t is the sum over joints of KL(target || prediction), as torch.distributions has it."""
    g = torch.Generator().manual_seed(1)
    q = torch.softmax(torch.randn(7, 4, 10, generator=g, dtype=torch.float64), -1)
    logp = torch.log_softmax(torch.randn(7, 4, 10, generator=g, dtype=torch.float64), -1)
    ref = torch.distributions.kl_divergence(
        torch.distributions.Categorical(probs=q), torch.distributions.Categorical(logits=logp)
    ).sum(-1)
    torch.testing.assert_close(prediction_error(q, logp), ref, rtol=1e-12, atol=1e-14)


def test_free_energy_weights():
    """F = sum_t e_t + sum_l N_x / N_z(l) * (beta_l r_1 + w_l sum_{t>1} r_t), beta only at the
    start of a sequence."""
    cfg = tiny_config(2)
    params, A_mu, A_sigma, eps, targets = random_inputs(cfg, batch=2, n_post=5, n_total=5)
    tr = forward(params, cfg, A_mu, A_sigma, eps, targets=targets)
    nx = cfg.n_joints
    expected = tr.e.sum(1)
    expected_mid = tr.e.sum(1)
    for i, la in enumerate(cfg.layers):
        expected = expected + nx / la.z * (la.beta * tr.kl[i][:, 0] + la.w * tr.kl[i][:, 1:].sum(1))
        expected_mid = expected_mid + nx / la.z * la.w * tr.kl[i].sum(1)
    torch.testing.assert_close(free_energy(tr, cfg), expected, rtol=1e-12, atol=1e-14)
    torch.testing.assert_close(
        free_energy(tr, cfg, at_start=False), expected_mid, rtol=1e-12, atol=1e-14
    )
    w = [0.3, 0.7]
    custom = tr.e.sum(1) + sum(
        nx / la.z * (la.beta * tr.kl[i][:, 0] + w[i] * tr.kl[i][:, 1:].sum(1))
        for i, la in enumerate(cfg.layers)
    )
    torch.testing.assert_close(free_energy(tr, cfg, w=w), custom, rtol=1e-12, atol=1e-14)


def test_gradients_match_finite_differences():
    """Gradients of the loss with respect to every weight and A equal central finite
    differences (float64, tiny network, posterior then prior steps)."""
    cfg = tiny_config(2)
    params, A_mu, A_sigma, eps, targets = random_inputs(
        cfg, batch=2, n_post=4, n_total=4, scale=0.5
    )
    names = list(params)

    def loss(*tensors):
        p = dict(zip(names, tensors[: len(names)], strict=True))
        k = len(names)
        am, asg = list(tensors[k : k + 2]), list(tensors[k + 2 : k + 4])
        tr = forward(p, cfg, am, asg, eps, targets=targets)
        return free_energy(tr, cfg).sum()

    inputs = tuple(t.clone().requires_grad_(True) for t in [*params.values(), *A_mu, *A_sigma])
    assert torch.autograd.gradcheck(loss, inputs, eps=1e-6, atol=1e-6, rtol=1e-5)


def test_no_nan_from_extreme_finite_inputs():
    """Huge A, noise and weights give finite outputs, losses and gradients (bounded sigma,
    log-softmax, KL from log-sigmas)."""
    cfg = tiny_config(2)
    for dtype in (torch.float32, torch.float64):
        params, A_mu, A_sigma, eps, targets = random_inputs(
            cfg, batch=2, n_post=5, n_total=8, dtype=dtype, scale=50.0
        )
        A_mu = [a * 1e6 for a in A_mu]
        A_sigma = [torch.where(a > 0, 1e6, -1e6).to(dtype) for a in A_sigma]
        eps = [e * 1e3 for e in eps]
        targets = torch.zeros_like(targets)
        targets[..., 0] = 1.0  # one-hot targets: 0 log 0 terms
        leaves = [*params.values(), *A_mu, *A_sigma]
        for t in leaves:
            t.requires_grad_(True)
        tr = forward(params, cfg, A_mu, A_sigma, eps, targets=targets)
        F = free_energy(tr, cfg).sum()
        grads = torch.autograd.grad(F, leaves)
        assert torch.isfinite(F)
        assert torch.isfinite(tr.log_p).all()
        assert all(torch.isfinite(g).all() for g in grads)
        for s in tr.sigma_p + tr.sigma_q:
            assert s.min() >= math.exp(LOG_SIGMA_MIN) * (1 - 1e-6)
            assert s.max() <= math.exp(LOG_SIGMA_MAX) * (1 + 1e-6)


def test_wrong_shapes_are_rejected():
    """Noise or A of the wrong shape for the config raises ModelConfigError naming the layer."""
    cfg = tiny_config(2)
    params, A_mu, A_sigma, eps, _ = random_inputs(cfg, batch=2, n_post=3, n_total=3)
    with pytest.raises(ModelConfigError, match="layer 2 eps has shape"):
        forward(params, cfg, A_mu, A_sigma, [eps[0], eps[1][..., :1]])
    with pytest.raises(ModelConfigError, match="posterior steps but noise for only"):
        forward(params, cfg, A_mu, A_sigma, [e[:, :2] for e in eps])
    bad = {k: v.numpy() for k, v in params.items()}
    bad["layer1.W_dd"] = np.zeros((3, 3))
    with pytest.raises(
        ModelConfigError, match=r"layer1.W_dd has shape \(3, 3\), expected \(5, 5\)"
    ):
        check_params(bad, cfg)
