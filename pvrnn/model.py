"""The PV-RNN's mathematics as plain functions on named tensors (the reference implementation).

Everything another implementation needs to reproduce a result is an explicit input: the
parameters (`Tensors`, names and shapes in `torobo.pvrnn.params.param_shapes`), the adaptive
variables A^mu, A^sigma ((B, T, z) per layer), the Gaussian noise eps ((B, T, z) per layer,
drawn by the caller, see `torobo.pvrnn.noise`) and the state at the start (`State`). `forward`
runs the network over time and returns a `Trace`; `free_energy` turns a trace into the loss.
The rest of the package holds parameters as numpy arrays (`torobo.pvrnn.params`);
`torobo.pvrnn.reference` converts at the boundary, so torch is imported only when the reference
is chosen.

Layers are indexed bottom first: index 0 is layer 1 (next to the output), index L-1 the top.
Tensor names use the paper's layer numbers: `layer1.W_dd`, ..., `output.W_o`.

Numerical safety: every log-sigma (prior and posterior) is clamped to
[LOG_SIGMA_MIN, LOG_SIGMA_MAX] = [ln 1e-4, ln 10] before use, so sigma in [1e-4, 10]; the KL is
computed from log-sigmas (no log of a small number) and the output from log-softmax; 0 log 0 is
taken as 0. Clamping passes the gradient inside the bounds (inclusive) and stops it outside,
as torch.clamp does. With finite inputs no NaN or inf can arise.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torobo.pvrnn.config import PvrnnConfig
from torobo.pvrnn.errors import ModelConfigError
from torobo.pvrnn.params import LOG_SIGMA_MAX, LOG_SIGMA_MIN

Tensors = dict[str, torch.Tensor]
"""The parameters as tensors, names and shapes of `torobo.pvrnn.params.param_shapes`."""


@dataclass
class State:
    """Internal states at one step: h[l] and d[l] = tanh(h[l]), each (B, d_l), bottom first."""

    h: list[torch.Tensor]
    d: list[torch.Tensor]

    @staticmethod
    def zeros(cfg: PvrnnConfig, batch: int, dtype: torch.dtype = torch.float32) -> State:
        """The state before a sequence starts: h_0 = d_0 = 0."""
        h = [torch.zeros(batch, layer.d, dtype=dtype) for layer in cfg.layers]
        return State(h=h, d=[torch.zeros_like(x) for x in h])

    def detach(self) -> State:
        return State(h=[x.detach() for x in self.h], d=[x.detach() for x in self.d])


@dataclass
class Trace:
    """What `forward` computed, per layer lists bottom first; B batch, T steps run.

    log_p: (B, T, J, n_soft) predicted log-softmax of every step.
    e: (B, Tq) prediction error per posterior step (None without targets).
    kl: per layer (B, Tq) KL divergence r_t of the posterior from the prior.
    mu_p, sigma_p: per layer (B, T, z) prior; mu_q, sigma_q: (B, Tq, z) posterior.
    z: per layer (B, T, z) the sample used. h, d: per layer (B, T, d_l).
    state: the state after the last step.
    Tq is the number of posterior steps (steps T - Tq .. T - 1 ran on the prior).
    """

    log_p: torch.Tensor
    e: torch.Tensor | None
    kl: list[torch.Tensor]
    mu_p: list[torch.Tensor]
    sigma_p: list[torch.Tensor]
    mu_q: list[torch.Tensor]
    sigma_q: list[torch.Tensor]
    z: list[torch.Tensor]
    h: list[torch.Tensor]
    d: list[torch.Tensor]
    state: State

    def state_at(self, t: int) -> State:
        """The state after step t (0-based)."""
        return State(h=[x[:, t] for x in self.h], d=[x[:, t] for x in self.d])


def kl_gaussian(
    mu_q: torch.Tensor, log_sigma_q: torch.Tensor, mu_p: torch.Tensor, log_sigma_p: torch.Tensor
) -> torch.Tensor:
    """Elementwise KL[N(mu_q, sigma_q^2) || N(mu_p, sigma_p^2)] from log-sigmas.  # Eq. KLD

    = ln(sigma_p / sigma_q) + (sigma_q^2 + (mu_q - mu_p)^2) / (2 sigma_p^2) - 1/2
    """
    var_ratio = torch.exp(2.0 * (log_sigma_q - log_sigma_p))
    mean_term = (mu_q - mu_p) ** 2 * torch.exp(-2.0 * log_sigma_p)
    return (log_sigma_p - log_sigma_q) + 0.5 * (var_ratio + mean_term) - 0.5


def prediction_error(target: torch.Tensor, log_p: torch.Tensor) -> torch.Tensor:
    """e_t = sum over joints of KL[Q || P] (target softmax Q, predicted P).  # Eq. negativeLog

    target, log_p: (..., J, n_soft) -> (...). 0 ln 0 counts as 0.
    """
    return (torch.xlogy(target, target) - target * log_p).sum(dim=(-2, -1))


def _log_sigma(pre: torch.Tensor) -> torch.Tensor:
    return torch.clamp(pre, LOG_SIGMA_MIN, LOG_SIGMA_MAX)


def forward(
    params: Tensors,
    cfg: PvrnnConfig,
    A_mu: list[torch.Tensor],
    A_sigma: list[torch.Tensor],
    eps: list[torch.Tensor],
    state: State | None = None,
    at_start: bool = True,
    targets: torch.Tensor | None = None,
) -> Trace:
    """Run the network: posterior steps first (one per row of A), then prior steps.

    A_mu, A_sigma: per layer (B, Tq, z) adaptive variables of the posterior steps.
    eps: per layer (B, T, z) standard-normal noise, T >= Tq; steps Tq..T-1 sample the prior.
    state: the state before the first step (None: zeros, the start of a sequence).
    at_start: the first step is t = 1 of a sequence, whose prior is N(0, 1).
    targets: (B, Tq, J, n_soft) target softmax of the posterior steps, for `Trace.e`.

    Per step and layer (the top layer first: the top-down input is the layer above, same step):
      prior      mu_p = tanh(W_dmu d_{t-1} + b_mu), sigma_p = exp(W_dsigma d_{t-1} + b_sigma)
      posterior  mu_q = tanh(A^mu_t), sigma_q = exp(A^sigma_t)
      sample     z_t = mu + sigma * eps_t (posterior, or prior after the posterior steps)
      MTRNN      h_t = (1 - 1/tau) h_{t-1} + (W_dd d_{t-1} + W_zd z_t + W_td d^{l+1}_t + b_h) / tau
                 d_t = tanh(h_t)
      output     o_t = W_o d^1_t + b_o, softmax over each joint's n_soft units
    On posterior steps nothing but h and d depends on the previous step, so the posterior, its
    samples, the priors and the output are computed for all steps at once around the loop.
    """
    n_layers = len(cfg.layers)
    batch, steps = eps[0].shape[0], eps[0].shape[1]
    n_post = A_mu[0].shape[1]
    _check_inputs(cfg, A_mu, A_sigma, eps, batch, steps, n_post)
    if state is None:
        state = State.zeros(cfg, batch, eps[0].dtype)
    h, d = list(state.h), list(state.d)
    hs: list[list[torch.Tensor]] = [[] for _ in range(n_layers)]
    ds: list[list[torch.Tensor]] = [[] for _ in range(n_layers)]

    # Posterior steps: z_t from A_t and eps_t, known before the recursion.
    mu_q, ls_q, z_q, drive = [], [], [], []
    for i in range(n_layers):
        p = f"layer{i + 1}."
        mu_q.append(torch.tanh(A_mu[i]))
        ls_q.append(_log_sigma(A_sigma[i]))
        z_q.append(mu_q[i] + torch.exp(ls_q[i]) * eps[i][:, :n_post])
        drive.append(z_q[i] @ params[p + "W_zd"].T + params[p + "b_h"])
    drive_t = [x.unbind(dim=1) for x in drive]  # one backward node, not one per step
    for t in range(n_post):
        _mtrnn_step(params, cfg, h, d, [x[t] for x in drive_t])
        for i in range(n_layers):
            hs[i].append(h[i])
            ds[i].append(d[i])

    # The priors of the posterior steps, from d_{t-1}.
    mu_p, ls_p, z = [], [], []
    for i in range(n_layers):
        d_prev = torch.stack([state.d[i], *ds[i][:-1]], dim=1)[:, :n_post]
        m, s = _prior(params, i, d_prev)
        if at_start and n_post:  # the prior at t = 1 is N(0, 1)
            m = torch.cat([torch.zeros_like(m[:, :1]), m[:, 1:]], dim=1)
            s = torch.cat([torch.zeros_like(s[:, :1]), s[:, 1:]], dim=1)
        mu_p.append([m])
        ls_p.append([s])
        z.append([z_q[i]])

    # Prior steps: z_t sampled from the prior of d_{t-1}.
    for t in range(n_post, steps):
        step_drive = []
        for i in range(n_layers):
            p = f"layer{i + 1}."
            if t == 0 and at_start:
                m = torch.zeros_like(eps[i][:, 0])
                s = torch.zeros_like(m)
            else:
                m, s = _prior(params, i, d[i])
            z_t = m + torch.exp(s) * eps[i][:, t]
            step_drive.append(z_t @ params[p + "W_zd"].T + params[p + "b_h"])
            mu_p[i].append(m[:, None])
            ls_p[i].append(s[:, None])
            z[i].append(z_t[:, None])
        _mtrnn_step(params, cfg, h, d, step_drive)
        for i in range(n_layers):
            hs[i].append(h[i])
            ds[i].append(d[i])

    d_seq = [torch.stack(x, dim=1) for x in ds] if steps else [s[:, None, :0] for s in state.d]
    h_seq = [torch.stack(x, dim=1) for x in hs] if steps else [s[:, None, :0] for s in state.h]
    o = d_seq[0] @ params["output.W_o"].T + params["output.b_o"]  # Eq. output
    log_p = torch.log_softmax(o.reshape(batch, steps, cfg.n_joints, cfg.n_soft), dim=-1)
    mu_p_seq = [torch.cat(x, dim=1) for x in mu_p]
    ls_p_seq = [torch.cat(x, dim=1) for x in ls_p]
    kl = [  # Eq. KLD
        kl_gaussian(mu_q[i], ls_q[i], mu_p_seq[i][:, :n_post], ls_p_seq[i][:, :n_post]).sum(-1)
        for i in range(n_layers)
    ]
    e = None
    if targets is not None:
        if tuple(targets.shape) != (batch, n_post, cfg.n_joints, cfg.n_soft):
            raise ModelConfigError(
                f"targets of shape {tuple(targets.shape)}, expected "
                f"{(batch, n_post, cfg.n_joints, cfg.n_soft)}"
            )
        e = prediction_error(targets, log_p[:, :n_post])
    return Trace(
        log_p=log_p,
        e=e,
        kl=kl,
        mu_p=mu_p_seq,
        sigma_p=[torch.exp(x) for x in ls_p_seq],
        mu_q=mu_q,
        sigma_q=[torch.exp(x) for x in ls_q],
        z=[torch.cat(x, dim=1) for x in z],
        h=h_seq,
        d=d_seq,
        state=State(h=h, d=d),
    )


def _prior(params: Tensors, i: int, d_prev: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Prior mean and log-sigma of layer i from its d_{t-1} (..., d).  # Eq. p"""
    p = f"layer{i + 1}."
    mu = torch.tanh(d_prev @ params[p + "W_dmu"].T + params[p + "b_mu"])
    return mu, _log_sigma(d_prev @ params[p + "W_dsigma"].T + params[p + "b_sigma"])


def _mtrnn_step(
    params: Tensors,
    cfg: PvrnnConfig,
    h: list[torch.Tensor],
    d: list[torch.Tensor],
    drive: list[torch.Tensor],
) -> None:
    """One MTRNN step of all layers, top first, updating h and d in place.  # Eq. hiddenlayer

    drive[i] = W_zd z_t + b_h of layer i (B, d_i); d holds d_{t-1} on entry, d_t on return.
    h_t = (1 - 1/tau) h_{t-1} + (1/tau) u_t is written as lerp(h_{t-1}, u_t, 1/tau).
    """
    for i in reversed(range(len(cfg.layers))):
        p = f"layer{i + 1}."
        u = torch.addmm(drive[i], d[i], params[p + "W_dd"].T)
        if i < len(cfg.layers) - 1:
            u = torch.addmm(u, d[i + 1], params[p + "W_td"].T)  # layer above, this step
        h[i] = torch.lerp(h[i], u, 1.0 / cfg.layers[i].tau)
        d[i] = torch.tanh(h[i])


def free_energy(
    trace: Trace,
    cfg: PvrnnConfig,
    w: list[float] | None = None,
    beta: list[float] | None = None,
    at_start: bool = True,
    mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """The loss of each sequence, summed over its posterior steps: (B,).  # Eq. LossFunction

    F = sum_t [ e_t + sum_l (N_x / N_z(l)) w_l r^l_t ], with beta_l instead of w_l at t = 1
    (only when the trace starts at t = 1, `at_start`). N_x is the number of joints.
    w, beta: per layer, bottom first (default: the config's). mask: (B, Tq) 1 for steps that
    count (sequences of unequal length), None for all.
    """
    if trace.e is None:
        raise ModelConfigError("free_energy needs a trace computed with targets")
    w = [la.w for la in cfg.layers] if w is None else list(w)
    beta = [la.beta for la in cfg.layers] if beta is None else list(beta)
    steps = trace.e.shape[1]
    total = trace.e if mask is None else trace.e * mask
    for i, layer in enumerate(cfg.layers):
        weight = torch.full((steps,), float(w[i]), dtype=trace.e.dtype)
        if at_start and steps > 0:
            weight[0] = float(beta[i])
        term = (cfg.n_joints / layer.z) * weight * trace.kl[i]
        total = total + (term if mask is None else term * mask)
    return total.sum(dim=1)


def _check_inputs(cfg, A_mu, A_sigma, eps, batch, steps, n_post) -> None:
    n = len(cfg.layers)
    if not (len(A_mu) == len(A_sigma) == len(eps) == n):
        raise ModelConfigError(f"give A_mu, A_sigma and eps for each of the {n} layers")
    if n_post > steps:
        raise ModelConfigError(f"{n_post} posterior steps but noise for only {steps} steps")
    for i, layer in enumerate(cfg.layers):
        for name, x, length in (
            ("A_mu", A_mu[i], n_post),
            ("A_sigma", A_sigma[i], n_post),
            ("eps", eps[i], steps),
        ):
            if tuple(x.shape) != (batch, length, layer.z):
                raise ModelConfigError(
                    f"layer {i + 1} {name} has shape {tuple(x.shape)}, expected "
                    f"{(batch, length, layer.z)}"
                )
