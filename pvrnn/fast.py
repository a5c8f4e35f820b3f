"""The fast path of the PV-RNN: the compiled kernels of `torobo.pvrnn.kernels` behind the
reference's interfaces. `FastTraining` computes one training pass with all gradients;
`FastWindow` runs the window operations of online error regression. The reference
(`torobo.pvrnn.model`, torch autograd) stays beside it, and tests hold the two equal.

Weight gradients are formed after the time loop as matrix products over all steps of the
per-step input gradients the backward kernel stores (e.g. dW_dd = sum_t dF/du_t d_{t-1}^T),
which BLAS does far faster than accumulating outer products step by step.
"""

from __future__ import annotations

import itertools
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
import torch

from torobo.pvrnn import kernels
from torobo.pvrnn.config import PvrnnConfig
from torobo.pvrnn.model import Params

ENGINES = ("fast", "reference")
"""The two implementations: these kernels, or the reference on torch autograd."""
DTYPES = {"float32": torch.float32, "float64": torch.float64}
NP_DTYPES = {torch.float32: np.float32, torch.float64: np.float64}


_HELPER: list[ThreadPoolExecutor] = []


def helper_thread() -> ThreadPoolExecutor | None:
    """One helper thread for the serial parts of a training epoch (weight gradients, the next
    epoch's noise) while numba runs on more than one thread; None on one thread."""
    if numba.get_num_threads() < 2:
        return None
    if not _HELPER:
        _HELPER.append(ThreadPoolExecutor(1, thread_name_prefix="pvrnn-helper"))
    return _HELPER[0]


def kl_weights(cfg: PvrnnConfig, steps: int, w, beta, at_start: bool, dtype) -> np.ndarray:
    """(steps, L): the weight N_x / N_z(l) w_l of each step's KL term, beta_l on a first step
    that is t = 1.  # Eq. LossFunction"""
    out = np.empty((steps, len(cfg.layers)), dtype=dtype)
    for i, layer in enumerate(cfg.layers):
        out[:, i] = cfg.n_joints / layer.z * float(w[i])
        if at_start and steps:
            out[0, i] = cfg.n_joints / layer.z * float(beta[i])
    return out


class PackedNet:
    """The parameters in the kernels' layout, in one dtype: per layer Wc = [W_dd | W_zd | W_td]
    and its transpose, Wp = [W_dmu; W_dsigma], the output W_o and its transpose."""

    def __init__(self, cfg: PvrnnConfig, dtype) -> None:
        self.cfg, self.dtype = cfg, dtype
        n = len(cfg.layers)
        self.nin = [
            la.d + la.z + (cfg.layers[i + 1].d if i < n - 1 else 0)
            for i, la in enumerate(cfg.layers)
        ]
        self.Wc = tuple(np.zeros((la.d, self.nin[i]), dtype) for i, la in enumerate(cfg.layers))
        self.Wp = tuple(np.zeros((2 * la.z, la.d), dtype) for la in cfg.layers)
        self.WcT = tuple(np.zeros(w.shape[::-1], dtype) for w in self.Wc)
        self.bh = tuple(np.zeros(la.d, dtype) for la in cfg.layers)
        self.bp = tuple(np.zeros(2 * la.z, dtype) for la in cfg.layers)
        self.Wo = np.zeros((cfg.n_out, cfg.layers[0].d), dtype)
        self.WoT = np.zeros(self.Wo.shape[::-1], dtype)
        self.bo = np.zeros(cfg.n_out, dtype)
        self.inv_tau = np.array([1.0 / la.tau for la in cfg.layers])

    def load(self, params: Params) -> PackedNet:
        """Copy the values of `params` (names of `torobo.pvrnn.model.param_shapes`) in."""
        n = len(self.cfg.layers)
        for i, la in enumerate(self.cfg.layers):
            p = f"layer{i + 1}."
            wc, wp = self.Wc[i], self.Wp[i]
            wc[:, : la.d] = _np(params[p + "W_dd"])
            wc[:, la.d : la.d + la.z] = _np(params[p + "W_zd"])
            if i < n - 1:
                wc[:, la.d + la.z :] = _np(params[p + "W_td"])
            wp[: la.z] = _np(params[p + "W_dmu"])
            wp[la.z :] = _np(params[p + "W_dsigma"])
            self.WcT[i][...] = wc.T
            self.bh[i][...] = _np(params[p + "b_h"])
            self.bp[i][: la.z] = _np(params[p + "b_mu"])
            self.bp[i][la.z :] = _np(params[p + "b_sigma"])
        self.Wo[...] = _np(params["output.W_o"])
        self.WoT[...] = self.Wo.T
        self.bo[...] = _np(params["output.b_o"])
        return self

    def kernel_net(self) -> tuple:
        """The network as the kernels take it (`net` of `torobo.pvrnn.kernels.forward`)."""
        return (
            self.WcT,
            self.bh,
            self.Wp,
            self.bp,
            self.WoT,
            self.bo,
            self.Wc,
            self.Wo,
            self.inv_tau,
            self.cfg.n_soft,
        )

    def weight_grads(self, ws: Workspace, seqs: slice = slice(None)) -> dict[str, np.ndarray]:
        """The gradient of every parameter from the per-step gradients of a backward pass, over
        the sequences `seqs` of the batch."""
        cfg, n = self.cfg, len(self.cfg.layers)
        rows = len(range(ws.B)[seqs]) * ws.T
        ones = ws.ones[:rows]
        out: dict[str, np.ndarray] = {}
        for i, la in enumerate(cfg.layers):
            p = f"layer{i + 1}."
            gu = ws.GU[i][seqs].reshape(rows, la.d)
            x = ws.X[i][seqs].reshape(rows, self.nin[i])
            gap = ws.GAP[i][seqs].reshape(rows, 2 * la.z)
            gwc = gu.T @ x
            gwp = (gap.T @ x)[:, : la.d]  # the whole x: a strided slice would be copied
            out[p + "W_dd"] = gwc[:, : la.d]
            out[p + "W_zd"] = gwc[:, la.d : la.d + la.z]
            if i < n - 1:
                out[p + "W_td"] = gwc[:, la.d + la.z :]
            out[p + "b_h"] = ones @ gu  # sums over steps as BLAS products
            out[p + "W_dmu"] = gwp[: la.z]
            out[p + "W_dsigma"] = gwp[la.z :]
            gbp = ones @ gap
            out[p + "b_mu"] = gbp[: la.z]
            out[p + "b_sigma"] = gbp[la.z :]
        go = ws.GO[seqs].reshape(rows, cfg.n_out)
        out["output.W_o"] = go.T @ ws.D[0][seqs].reshape(rows, cfg.layers[0].d)
        out["output.b_o"] = ones @ go
        return out


class Workspace:
    """Every array the kernels write, for B sequences of T steps of which the first Tq sample
    the posterior (the rest the prior), with K noise samples."""

    def __init__(self, cfg: PvrnnConfig, B: int, T: int, Tq: int, dtype, nin: list[int]) -> None:
        self.B, self.T, self.Tq = B, T, Tq
        z = lambda *shape: np.zeros(shape, dtype)  # noqa: E731
        layers = cfg.layers
        self.X = tuple(z(B, T, nin[i]) for i in range(len(layers)))
        self.AP = tuple(z(B, T, 2 * la.z) for la in layers)
        self.H = tuple(z(B, T, la.d) for la in layers)
        self.D = tuple(z(B, T, la.d) for la in layers)
        self.MUQ, self.LSQ, self.SQ = (tuple(z(B, Tq, la.z) for la in layers) for _ in range(3))
        self.MUP, self.LSP, self.SP = (tuple(z(B, T, la.z) for la in layers) for _ in range(3))
        self.LOGP = z(B, T, cfg.n_out)
        self.PROB = z(B, T, cfg.n_out)
        self.E = z(B, Tq)
        self.KL = tuple(z(B, Tq) for _ in layers)
        self.gA_mu = tuple(z(B, Tq, la.z) for la in layers)
        self.gA_ls = tuple(z(B, Tq, la.z) for la in layers)
        self.GU = tuple(z(B, T, la.d) for la in layers)
        self.GAP = tuple(z(B, T, 2 * la.z) for la in layers)
        self.GO = z(B, T, cfg.n_out)
        self.ones = np.ones(B * T, dtype)

    def forward_outputs(self) -> tuple:
        return (
            self.X,
            self.AP,
            self.H,
            self.D,
            self.MUQ,
            self.LSQ,
            self.SQ,
            self.MUP,
            self.LSP,
            self.SP,
            self.LOGP,
            self.PROB,
        )

    def loss_outputs(self) -> tuple:
        return (self.E, self.KL)

    def backward_outputs(self) -> tuple:
        return (self.gA_mu, self.gA_ls, self.GU, self.GAP, self.GO)


def split_noise(eps: np.ndarray, cfg: PvrnnConfig, dtype) -> tuple[np.ndarray, ...]:
    """(K, B, T, sum z) noise of `torobo.pvrnn.noise.draw` -> per layer contiguous
    (K, B, T, z_l)."""
    bounds = np.cumsum((0, *cfg.z_sizes))
    return tuple(
        np.ascontiguousarray(eps[..., a:b], dtype=dtype) for a, b in itertools.pairwise(bounds)
    )


def xlogx_sum(q: np.ndarray) -> np.ndarray:
    """Sum over the last axis of q ln q, with 0 ln 0 = 0."""
    return np.where(q > 0, q * np.log(np.where(q > 0, q, 1.0)), 0.0).sum(-1)


class FastTraining:
    """One training pass of `torobo.pvrnn.training.Trainer` on the kernels: the loss of Eq.
    LossFunction over all sequences (from t = 1, zero initial state) and its gradients.

    targets (B, T, J, n_soft) target softmax, mask (B, T); both fixed for the run.
    """

    def __init__(self, cfg: PvrnnConfig, targets: np.ndarray, mask: np.ndarray, dtype) -> None:
        B, T = mask.shape
        self.cfg, self.dtype = cfg, dtype
        self.net = PackedNet(cfg, dtype)
        self.ws = Workspace(cfg, B, T, T, dtype, self.net.nin)
        self.Q = np.ascontiguousarray(targets.reshape(B, T, cfg.n_out), dtype=dtype)
        self.qlogq = np.ascontiguousarray(xlogx_sum(self.Q), dtype=dtype)
        self.mask = np.ascontiguousarray(mask, dtype=dtype)
        self.h0 = tuple(np.zeros((B, la.d), dtype) for la in cfg.layers)
        self.kl_weight = kl_weights(
            cfg, T, [la.w for la in cfg.layers], [la.beta for la in cfg.layers], True, dtype
        )

    def run(
        self,
        params: Params,
        A_mu: list[torch.Tensor],
        A_sigma: list[torch.Tensor],
        eps: np.ndarray,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Loss per sequence (B,) and the gradients of the summed loss, by parameter name and
        `A_mu<l>` / `A_sigma<l>` (l = 0 bottom). eps: (B, T, sum z) noise."""
        net, ws = self.net.load(params), self.ws
        a_mu = tuple(_np(a) for a in A_mu)
        a_ls = tuple(_np(a) for a in A_sigma)
        targets = (self.Q, self.qlogq, self.mask, self.kl_weight)
        F = kernels.train_pass(
            net.kernel_net(),
            a_mu,
            a_ls,
            split_noise(eps[None], self.cfg, self.dtype),
            self.h0,
            self.h0,
            True,
            targets,
            ws.forward_outputs(),
            ws.loss_outputs(),
            ws.backward_outputs(),
        )
        grads = self._weight_grads(ws)
        for i in range(len(self.cfg.layers)):
            grads[f"A_mu{i}"] = ws.gA_mu[i]
            grads[f"A_sigma{i}"] = ws.gA_ls[i]
        return F, grads

    def _weight_grads(self, ws: Workspace) -> dict[str, np.ndarray]:
        """The weight gradients as the sum of those of the batch's two halves: with more than
        one numba thread the first half runs on a helper thread (BLAS releases the GIL), so
        the cores share this serial part of the epoch too. Always two halves, so the sums and
        the results do not depend on the thread count."""
        half = ws.B // 2
        first, second = slice(0, half), slice(half, ws.B)
        pool = helper_thread()
        if pool is not None:
            pending = pool.submit(self.net.weight_grads, ws, first)
            b = self.net.weight_grads(ws, second)
            a = pending.result()
        else:
            a, b = self.net.weight_grads(ws, first), self.net.weight_grads(ws, second)
        return {name: a[name] + b[name] for name in a}


@dataclass
class WindowTrace:
    """A forward pass over an error-regression window (W posterior steps, then one prior step),
    as numpy arrays without the batch axis: prob (W + 1, J, n_soft) softmax; e (W,) prediction
    error; per layer kl (W,); mu_q, sigma_q (W, z); mu_p, sigma_p (W + 1, z); h, d
    (W + 1, d_l)."""

    prob: np.ndarray
    e: np.ndarray
    kl: list[np.ndarray]
    mu_q: list[np.ndarray]
    sigma_q: list[np.ndarray]
    mu_p: list[np.ndarray]
    sigma_p: list[np.ndarray]
    h: list[np.ndarray]
    d: list[np.ndarray]


class FastWindow:
    """Steps 2 and 3 of `torobo.pvrnn.regression.ErrorRegression` on the kernels: all iterations
    (forward, backward and Adam on A) in one compiled call, then the window and one prior step.
    Workspaces are kept per window length."""

    def __init__(self, model, dtype) -> None:
        self.cfg, self.dtype = model.cfg, dtype
        self.net = PackedNet(model.cfg, dtype).load(model.params)
        self._spaces: dict[tuple[int, int], Workspace] = {}
        self._adam: dict[int, tuple] = {}
        self._constants: dict[tuple, tuple] = {}

    def _step_constants(self, W: int, w, beta, at_start: bool) -> tuple:
        """(mask, KL weights, zero KL weights) of a window: the same from step to step."""
        key = (W, tuple(w), tuple(beta), at_start)
        if key not in self._constants:
            self._constants[key] = (
                np.ones((1, W), self.dtype),
                kl_weights(self.cfg, W, w, beta, at_start, self.dtype),
                np.zeros((W, len(self.cfg.layers)), self.dtype),
            )
        return self._constants[key]

    def _space(self, T: int, Tq: int) -> Workspace:
        if (T, Tq) not in self._spaces:
            self._spaces[T, Tq] = Workspace(self.cfg, 1, T, Tq, self.dtype, self.net.nin)
        return self._spaces[T, Tq]

    def run(
        self, A_mu, A_sigma, targets, qlogq, eps, state, at_start, w, beta, lr, adam_eps
    ) -> WindowTrace:
        """Regress A_mu, A_sigma in place ((1, W, z) arrays of the engine's dtype) with
        len(eps) - 1 Adam updates on F^int, then predict. targets (1, W, J, n_soft) and qlogq
        (1, W) their sum of Q ln Q; eps (iterations + 1, 1, W + 1, sum z): sample k < iterations
        is iteration k's noise over the window, the last sample the prediction pass's."""
        cfg, net, dt = self.cfg, self.net, self.dtype
        W = targets.shape[1]
        iterations = eps.shape[0] - 1
        Q = np.ascontiguousarray(targets.reshape(1, W, cfg.n_out), dtype=dt)
        qlogq = np.ascontiguousarray(qlogq, dtype=dt)
        noise = split_noise(eps, cfg, dt)
        h0, d0 = (tuple(np.ascontiguousarray(x, dtype=dt) for x in xs) for xs in state)
        a_mu, a_ls = tuple(A_mu), tuple(A_sigma)
        mask, kl_weight, no_kl_weight = self._step_constants(W, w, beta, at_start)
        ws = self._space(W, W)
        if W not in self._adam:
            self._adam[W] = tuple(
                tuple(np.zeros_like(a) for a in group) for group in (a_mu, a_mu, a_ls, a_ls)
            )
        targets = (Q, qlogq, mask, kl_weight)
        kernels.regress(
            net.kernel_net(),
            a_mu,
            a_ls,
            noise,
            h0,
            d0,
            at_start,
            targets,
            (lr, 0.9, 0.999, adam_eps),
            iterations,
            ws.forward_outputs(),
            ws.loss_outputs(),
            ws.backward_outputs(),
            self._adam[W],
        )  # Eq. LossFunction_interaction
        ws = self._space(W + 1, W)  # the window on the posterior, then one prior step
        kernels.forward(
            0,
            iterations,
            net.kernel_net(),
            a_mu,
            a_ls,
            noise,
            h0,
            d0,
            at_start,
            ws.forward_outputs(),
        )
        kernels.losses(0, (Q, qlogq, mask, no_kl_weight), ws.forward_outputs(), ws.loss_outputs())
        return WindowTrace(
            prob=ws.PROB[0].reshape(W + 1, cfg.n_joints, cfg.n_soft),
            e=ws.E[0],
            kl=[k[0] for k in ws.KL],
            mu_q=[x[0] for x in ws.MUQ],
            sigma_q=[x[0] for x in ws.SQ],
            mu_p=[x[0] for x in ws.MUP],
            sigma_p=[x[0] for x in ws.SP],
            h=[x[0] for x in ws.H],
            d=[x[0] for x in ws.D],
        )


def _np(t: torch.Tensor | np.ndarray) -> np.ndarray:
    """A tensor's values as a C-contiguous numpy array, shared when possible."""
    a = t.detach().numpy() if isinstance(t, torch.Tensor) else t
    return np.ascontiguousarray(a)
