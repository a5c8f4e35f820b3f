"""The PV-RNN's forward and backward pass written out by hand and compiled with numba.

The same mathematics as the reference, `torobo.pvrnn.model.forward` + `free_energy` on torch
autograd (tests hold the two equal), for any number of layers: one sequence at a time, so that
sequences of a batch run in parallel threads (`train_pass`) and a single sequence runs without
any thread overhead (`regress`, the online error regression). The backward pass gives the
gradients of the adaptive variables A and, per step, the input gradients from which the weight
gradients follow as matrix products over all steps (`torobo.pvrnn.fast`).

Arrays are batch-major like the reference: (B, T, n). Per layer l (0 = bottom) the input
weights are stacked as `Wc[l]` = [W_dd | W_zd | W_td] of shape (d_l, d_l + z_l + d_{l+1})
(no W_td in the top layer), applied to x = [d^l_{t-1}; z^l_t; d^{l+1}_t], which is stored per
step in X[l]; the prior weights as `Wp[l]` = [W_dmu; W_dsigma], (2 z_l, d_l). The forward pass
takes the transposes of the wide matrices (`WcT`, `WoT`) so that their matrix-vector products
are sequences of contiguous multiply-adds, and the short prior matrices `Wp` as they are (dot
products); the backward pass takes the matrices themselves.

Numerical safety as in the reference: log-sigmas clamped to [ln 1e-4, ln 10] (gradient passed
inside the bounds, inclusive), KL from log-sigmas, log-softmax output.
"""

from __future__ import annotations

import math
import os

import numba
import numpy as np
from numba import njit, prange, types
from numba.extending import overload

if "NUMBA_THREADING_LAYER" not in os.environ:
    # numba's own thread pool for the parallel training pass: with torch loaded, numba would
    # pick its OpenMP layer, whose thread count torch.set_num_threads also sets (measured: no
    # gain from a second thread); the workqueue layer scales 2x on two cores.
    numba.config.THREADING_LAYER = "workqueue"

from torobo.pvrnn.model import LOG_SIGMA_MAX, LOG_SIGMA_MIN  # the reference's bounds, one place

# -- vectorizable exp and tanh -------------------------------------------------------------
# libm's exp and tanh are scalar calls that stop the compiler from vectorizing a loop; these
# are range reduction x = k ln2 + r, a polynomial for exp(r) and 2^k written into the exponent
# bits: relative error ~1e-16 in float64 (Taylor to degree 13), ~1e-7 in float32 (Cephes).

_LOG2E = 1.4426950408889634
_LN2 = 0.6931471805599453
_C = tuple(1.0 / math.factorial(k) for k in range(14))
_C0, _C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8, _C9, _C10, _C11, _C12, _C13 = _C
_F32 = np.float32


@njit(fastmath=True, inline="always")
def _exp_poly64(r):
    p = _C13
    p = p * r + _C12
    p = p * r + _C11
    p = p * r + _C10
    p = p * r + _C9
    p = p * r + _C8
    p = p * r + _C7
    p = p * r + _C6
    p = p * r + _C5
    p = p * r + _C4
    p = p * r + _C3
    p = p * r + _C2
    p = p * r + _C1
    return p * r + _C0


@njit(fastmath=True, inline="always")
def _exp_poly32(r):
    p = _F32(1.9875691500e-4)
    p = p * r + _F32(1.3981999507e-3)
    p = p * r + _F32(8.3334519073e-3)
    p = p * r + _F32(4.1665795894e-2)
    p = p * r + _F32(1.6666665459e-1)
    p = p * r + _F32(5.0000001201e-1)
    return p * r * r + r + _F32(1.0)


def _exp64(x, out, scratch, two):
    """out = exp(two * x) (two = 1 or 2) with a float64 polynomial; scratch: int64 >= len(x)."""
    n = x.shape[0]
    for i in range(n):
        xi = min(max(two * x[i], -700.0), 700.0)
        k = np.floor(xi * _LOG2E + 0.5)
        out[i] = _exp_poly64(xi - k * _LN2)
        scratch[i] = (np.int64(k) + 1023) << 52
    scale = scratch[:n].view(np.float64)
    for i in range(n):
        out[i] = out[i] * scale[i]


def _exp32(x, out, scratch, two):
    n = x.shape[0]
    bits = scratch.view(np.int32)
    for i in range(n):
        xi = min(max(_F32(two) * x[i], _F32(-87.0)), _F32(88.0))
        k = np.floor(xi * _F32(_LOG2E) + _F32(0.5))
        r = xi - k * _F32(0.693359375) - k * _F32(-2.12194440e-4)
        out[i] = _exp_poly32(r)
        bits[i] = (np.int32(k) + np.int32(127)) << np.int32(23)
    scale = bits[:n].view(np.float32)
    for i in range(n):
        out[i] = out[i] * scale[i]


def _vexp(x, out, scratch):
    """out = exp(x) for 1-D arrays, vectorizable; scratch: an int64 array at least len(x)."""
    raise NotImplementedError("compiled only")


def _vtanh(x, out, scratch):
    """out = tanh(x) = 1 - 2 / (exp(2x) + 1), vectorizable; scratch as for _vexp."""
    raise NotImplementedError("compiled only")


@overload(_vexp, fastmath=True)
def _vexp_typed(x, out, scratch):
    exp = njit(_exp32 if x.dtype == types.float32 else _exp64, fastmath=True, inline="always")

    def impl(x, out, scratch):
        exp(x, out, scratch, 1.0)

    return impl


@overload(_vtanh, fastmath=True)
def _vtanh_typed(x, out, scratch):
    f32 = x.dtype == types.float32
    exp = njit(_exp32 if f32 else _exp64, fastmath=True, inline="always")
    one, two = (_F32(1.0), _F32(2.0)) if f32 else (1.0, 2.0)

    def impl(x, out, scratch):
        exp(x, out, scratch, 2.0)
        for i in range(x.shape[0]):
            out[i] = one - two / (out[i] + one)

    return impl


# -- small dense algebra -------------------------------------------------------------------


@njit(fastmath=True, inline="always")
def _matvec_t_add(W, g, y):
    """y += W.T @ g for a row-major W (m, n): rows scaled and added, four at a time."""
    m, n = W.shape
    i = 0
    while i + 4 <= m:
        g0 = g[i]
        g1 = g[i + 1]
        g2 = g[i + 2]
        g3 = g[i + 3]
        for j in range(n):
            y[j] += W[i, j] * g0 + W[i + 1, j] * g1 + W[i + 2, j] * g2 + W[i + 3, j] * g3
        i += 4
    while i < m:
        gi = g[i]
        for j in range(n):
            y[j] += W[i, j] * gi
        i += 1


@njit(fastmath=True, inline="always")
def _matvec_add(W, x, y):
    """y += W @ x for a row-major W (m, n): dot products, four rows at a time (for short m)."""
    m, n = W.shape
    i = 0
    while i + 4 <= m:
        s0 = s1 = s2 = s3 = 0.0
        for j in range(n):
            xj = x[j]
            s0 += W[i, j] * xj
            s1 += W[i + 1, j] * xj
            s2 += W[i + 2, j] * xj
            s3 += W[i + 3, j] * xj
        y[i] += s0
        y[i + 1] += s1
        y[i + 2] += s2
        y[i + 3] += s3
        i += 4
    while i < m:
        s = 0.0
        for j in range(n):
            s += W[i, j] * x[j]
        y[i] += s
        i += 1


@njit(fastmath=True, inline="always")
def _clamp(x):
    return min(max(x, LOG_SIGMA_MIN), LOG_SIGMA_MAX)


@njit(fastmath=True, inline="always")
def _inside(x):
    """Gradient of the clamp: 1 inside the bounds (inclusive), 0 outside."""
    return 1.0 if LOG_SIGMA_MIN <= x <= LOG_SIGMA_MAX else 0.0


# -- one sequence --------------------------------------------------------------------------


@njit(fastmath=True, cache=True)
def forward(b, sample, net, A_mu, A_ls, eps, h0, d0, at_start, fw):
    """Run sequence b of the batch over T = H[0].shape[1] steps with noise sample `sample`.

    The first Tq = A_mu[0].shape[1] steps sample the posterior, later ones the prior.
    net: (WcT, bh, Wp, bp, WoT, bo, Wc, Wo, inv_tau, n_soft), see the module docstring;
    inv_tau (L,) = 1 / tau. Inputs, per layer l (tuples): A_mu[l], A_ls[l] (B, Tq, z_l);
    eps[l] (K, B, >= T, z_l) noise; h0[l], d0[l] (B, d_l) the state before the first step;
    at_start: the first step is t = 1 of a sequence (prior N(0, 1)).
    fw, the outputs (preallocated, row b written): (X, AP, H, D, MUQ, LSQ, SQ, MUP, LSP, SP,
    LOGP, PROB) with X[l] (B, T, d_l + z_l + d_{l+1}) the layer inputs
    [d_{t-1}, z_t, d^{l+1}_t]; AP[l] (B, T, 2 z_l) prior pre-activations; H, D (B, T, d_l);
    MUQ, LSQ, SQ (B, Tq, z_l) posterior mean, log-sigma, sigma; MUP, LSP, SP (B, T, z_l) prior;
    LOGP, PROB (B, T, n_out) log-softmax and softmax of each joint's n_soft units.
    """
    WcT, bh, Wp, bp, WoT, bo, _, _, inv_tau, n_soft = net
    X, AP, H, D, MUQ, LSQ, SQ, MUP, LSP, SP, LOGP, PROB = fw
    L = len(WcT)
    T = H[0].shape[1]
    Tq = A_mu[0].shape[1]
    n_out = bo.shape[0]
    width = n_out
    for l in range(L):
        width = max(width, X[l].shape[2], A_mu[l].shape[1] * A_mu[l].shape[2])
    scratch = np.empty(width, dtype=np.int64)
    u = np.empty(width, dtype=WoT.dtype)
    o = np.empty(n_out, dtype=WoT.dtype)
    eo = np.empty(n_out, dtype=WoT.dtype)
    for l in range(L):  # the posterior depends on A only: all steps at once
        n = A_mu[l].shape[1] * A_mu[l].shape[2]
        lsq = LSQ[l][b].reshape(n)
        a_ls = A_ls[l][b].reshape(n)
        for i in range(n):
            lsq[i] = _clamp(a_ls[i])
        _vtanh(A_mu[l][b].reshape(n), MUQ[l][b].reshape(n), scratch)
        _vexp(lsq, SQ[l][b].reshape(n), scratch)
    for t in range(T):
        for l in range(L - 1, -1, -1):  # top layer first: the layer below takes its d_t
            nd = bh[l].shape[0]
            nz = eps[l].shape[3]
            x = X[l][b, t]
            dprev = d0[l][b] if t == 0 else D[l][b, t - 1]
            hprev = h0[l][b] if t == 0 else H[l][b, t - 1]
            for j in range(nd):
                x[j] = dprev[j]
            if t == 0 and at_start:  # the prior at t = 1 is N(0, 1)
                for i in range(nz):
                    MUP[l][b, t, i] = 0.0
                    LSP[l][b, t, i] = 0.0
                    SP[l][b, t, i] = 1.0
                    AP[l][b, t, i] = 0.0
                    AP[l][b, t, nz + i] = 0.0
            else:  # Eq. p
                ap = AP[l][b, t]
                for i in range(2 * nz):
                    ap[i] = bp[l][i]
                _matvec_add(Wp[l], dprev, ap)
                for i in range(nz):  # few units: scalar calls beat a vector call
                    MUP[l][b, t, i] = np.tanh(ap[i])
                    lsp = _clamp(ap[nz + i])
                    LSP[l][b, t, i] = lsp
                    SP[l][b, t, i] = np.exp(lsp)
            if t < Tq:  # z = mu + sigma * eps, posterior or prior
                for i in range(nz):
                    x[nd + i] = MUQ[l][b, t, i] + SQ[l][b, t, i] * eps[l][sample, b, t, i]
            else:
                for i in range(nz):
                    x[nd + i] = MUP[l][b, t, i] + SP[l][b, t, i] * eps[l][sample, b, t, i]
            if l < L - 1:
                up = D[l + 1][b, t]
                for j in range(up.shape[0]):
                    x[nd + nz + j] = up[j]
            uu = u[:nd]
            for i in range(nd):
                uu[i] = bh[l][i]
            _matvec_t_add(WcT[l], x, uu)
            hh = H[l][b, t]
            a = inv_tau[l]
            for i in range(nd):  # Eq. hiddenlayer
                hh[i] = (1.0 - a) * hprev[i] + a * uu[i]
            _vtanh(hh, D[l][b, t], scratch)
        for i in range(n_out):  # Eq. output, then a log-softmax per joint
            o[i] = bo[i]
        _matvec_t_add(WoT, D[0][b, t], o)
        lp = LOGP[b, t]
        for j in range(n_out // n_soft):
            m = o[j * n_soft]
            for k in range(1, n_soft):
                m = max(m, o[j * n_soft + k])
            for k in range(n_soft):
                lp[j * n_soft + k] = o[j * n_soft + k] - m
        _vexp(lp, eo, scratch)
        for j in range(n_out // n_soft):
            s = 0.0
            for k in range(n_soft):
                s += eo[j * n_soft + k]
            ls = np.log(s)
            for k in range(n_soft):
                lp[j * n_soft + k] -= ls
                PROB[b, t, j * n_soft + k] = eo[j * n_soft + k] / s


@njit(fastmath=True, cache=True)
def losses(b, targets, fw, lo):
    """Prediction error E[b] (Tq,) and KL per layer KL[l][b] (Tq,) of sequence b, into
    lo = (E, KL); returns its loss sum_t mask_t (e_t + sum_l kl_weight[t, l] r^l_t), with
    targets = (Q, qlogq, mask, kl_weight) and fw the forward pass's buffers.
    # Eq. LossFunction

    Q (B, Tq, n_out) target softmax; qlogq (B, Tq) the sum of Q ln Q per step (0 ln 0 = 0);
    mask (B, Tq); kl_weight (Tq, L): N_x / N_z(l) times w_l, or beta_l at t = 1.
    """
    Q, qlogq, mask, kl_weight = targets
    _, _, _, _, MUQ, LSQ, SQ, MUP, LSP, SP, LOGP, _ = fw
    E, KL = lo
    L = len(MUQ)
    Tq = Q.shape[1]
    n_out = Q.shape[2]
    total = 0.0
    for t in range(Tq):
        e = qlogq[b, t]
        for k in range(n_out):  # Eq. negativeLog: KL(Q || P)
            e -= Q[b, t, k] * LOGP[b, t, k]
        E[b, t] = e
        f = e
        for l in range(L):
            r = 0.0
            for i in range(MUQ[l].shape[2]):  # Eq. KLD, from log-sigmas
                dm = MUQ[l][b, t, i] - MUP[l][b, t, i]
                isp = 1.0 / SP[l][b, t, i]
                ratio = SQ[l][b, t, i] * isp
                r += LSP[l][b, t, i] - LSQ[l][b, t, i]
                r += 0.5 * (ratio * ratio + dm * dm * isp * isp) - 0.5
            KL[l][b, t] = r
            f += kl_weight[t, l] * r
        total += mask[b, t] * f
    return total


@njit(fastmath=True, cache=True)
def backward(b, sample, net, A_ls, eps, at_start, targets, fw, bw):
    """Back-propagate the loss of `losses` through time for sequence b.

    Writes into bw = (gA_mu, gA_ls, GU, GAP, GO), row b: gA_mu[l], gA_ls[l] (B, Tq, z_l) the
    gradients of A; for the weight
    gradients GU[l] (B, T, d_l) = dF/du (u the layer input before 1/tau, bias included),
    GAP[l] (B, T, 2 z_l) = dF/d(prior pre-activations), GO (B, T, n_out) = dF/do.
    """
    _, _, Wp, _, _, _, Wc, Wo, inv_tau, n_soft = net
    Q, _, mask, kl_weight = targets
    X, AP, _, D, MUQ, _, SQ, MUP, _, SP, _, PROB = fw
    gA_mu, gA_ls, GU, GAP, GO = bw
    L = len(Wc)
    T = GU[0].shape[1]
    Tq = gA_mu[0].shape[1]
    n_out = Wo.shape[0]
    width = 0
    for l in range(L):
        width = max(width, X[l].shape[2])
    gD = np.zeros((L, width), dtype=Wo.dtype)  # dF/dd^l_t arriving from later steps and above
    gDn = np.zeros((L, width), dtype=Wo.dtype)  # the same for step t - 1, being accumulated
    gH = np.zeros((L, width), dtype=Wo.dtype)  # dF/dh^l_{t+1}
    gx = np.empty(width, dtype=Wo.dtype)
    for t in range(T - 1, -1, -1):
        go = GO[b, t]
        for k in range(n_out):
            go[k] = 0.0
        if t < Tq:  # d KL(Q || softmax(o)) / do = P sum(Q) - Q, per joint
            mb = mask[b, t]
            for j in range(n_out // n_soft):
                sq = 0.0
                for k in range(n_soft):
                    sq += Q[b, t, j * n_soft + k]
                for k in range(n_soft):
                    i = j * n_soft + k
                    go[i] = mb * (PROB[b, t, i] * sq - Q[b, t, i])
            _matvec_t_add(Wo, go, gD[0])
        for l in range(L):  # bottom up: a layer's gradient reaches the layer above at step t
            nd = GU[l].shape[2]
            nz = eps[l].shape[3]
            nin = X[l].shape[2]
            a = inv_tau[l]
            dd = D[l][b, t]
            gu = GU[l][b, t]
            for i in range(nd):
                g = gD[l, i] * (1.0 - dd[i] * dd[i]) + gH[l, i] * (1.0 - a)
                gH[l, i] = g
                gu[i] = g * a
            for j in range(nin):
                gx[j] = 0.0
            _matvec_t_add(Wc[l], gu, gx[:nin])
            for j in range(nd):
                gDn[l, j] += gx[j]
            if l < L - 1:
                for j in range(nin - nd - nz):
                    gD[l + 1, j] += gx[nd + nz + j]
            gap = GAP[l][b, t]
            if t < Tq:  # posterior step: z and the KL term
                c = kl_weight[t, l] * mask[b, t]
                for i in range(nz):
                    gz = gx[nd + i]
                    mq = MUQ[l][b, t, i]
                    sq = SQ[l][b, t, i]
                    mp = MUP[l][b, t, i]
                    isp = 1.0 / SP[l][b, t, i]
                    ip2 = isp * isp
                    ratio = sq * sq * ip2
                    dm = mq - mp
                    gA_mu[l][b, t, i] = (gz + c * dm * ip2) * (1.0 - mq * mq)
                    g_lsq = gz * eps[l][sample, b, t, i] * sq + c * (ratio - 1.0)
                    gA_ls[l][b, t, i] = g_lsq * _inside(A_ls[l][b, t, i])
                    gap[i] = -c * dm * ip2 * (1.0 - mp * mp)
                    gap[nz + i] = c * (1.0 - ratio - dm * dm * ip2)
            else:  # prior step: z = mu_p + sigma_p eps
                for i in range(nz):
                    gz = gx[nd + i]
                    mp = MUP[l][b, t, i]
                    gap[i] = gz * (1.0 - mp * mp)
                    gap[nz + i] = gz * eps[l][sample, b, t, i] * SP[l][b, t, i]
            if t == 0 and at_start:  # N(0, 1): no prior parameters
                for i in range(2 * nz):
                    gap[i] = 0.0
            else:
                for i in range(nz):
                    gap[nz + i] *= _inside(AP[l][b, t, nz + i])
                _matvec_t_add(Wp[l], gap, gDn[l, :nd])
        for l in range(L):
            for j in range(width):
                gD[l, j] = gDn[l, j]
                gDn[l, j] = 0.0


# -- drivers -------------------------------------------------------------------------------


@njit(fastmath=True, parallel=True, cache=True)
def train_pass(net, A_mu, A_ls, eps, h0, d0, at_start, targets, fw, lo, bw):
    """Forward, loss and backward of every sequence of the batch with noise sample 0,
    sequences in parallel threads (numba's thread count). Returns each sequence's loss (B,)."""
    # numba's parallel loop takes arrays and tuples of arrays, not tuples of tuples: unpack
    # the groups here and pack them again inside the loop
    WcT, bh, Wp, bp, WoT, bo, Wc, Wo, inv_tau, n_soft = net
    X, AP, H, D, MUQ, LSQ, SQ, MUP, LSP, SP, LOGP, PROB = fw
    Q, qlogq, mask, kl_weight = targets
    E, KL = lo
    gA_mu, gA_ls, GU, GAP, GO = bw
    B = eps[0].shape[1]
    F = np.empty(B)
    for b in prange(B):
        net_b = (WcT, bh, Wp, bp, WoT, bo, Wc, Wo, inv_tau, n_soft)
        fw_b = (X, AP, H, D, MUQ, LSQ, SQ, MUP, LSP, SP, LOGP, PROB)
        targets_b = (Q, qlogq, mask, kl_weight)
        forward(b, 0, net_b, A_mu, A_ls, eps, h0, d0, at_start, fw_b)
        F[b] = losses(b, targets_b, fw_b, (E, KL))
        backward(b, 0, net_b, A_ls, eps, at_start, targets_b, fw_b, (gA_mu, gA_ls, GU, GAP, GO))
    return F


@njit(fastmath=True, cache=True)
def regress(
    net, A_mu, A_ls, eps, h0, d0, at_start, targets, adam_settings, iterations, fw, lo, bw, moments
):
    """Online error regression at one observation, for one sequence (B = 1): `iterations` of
    forward, loss, backward and an Adam update of A alone (adam_settings = (lr, beta1, beta2,
    eps); moments = (m_mu, v_mu, m_ls, v_ls), reset to zero here, at every observation).
    eps[l] (>= iterations, 1, >= T, z_l): sample k is iteration k's noise. Returns the loss
    before each update."""
    lr, beta1, beta2, adam_eps = adam_settings
    gA_mu, gA_ls, _, _, _ = bw
    m_mu, v_mu, m_ls, v_ls = moments
    n_itr = iterations
    L = len(A_mu)
    out = np.empty(n_itr)
    for moment in moments:
        for l in range(L):
            moment[l][:] = 0.0
    for k in range(n_itr):
        forward(0, k, net, A_mu, A_ls, eps, h0, d0, at_start, fw)
        out[k] = losses(0, targets, fw, lo)
        backward(0, k, net, A_ls, eps, at_start, targets, fw, bw)
        bc1 = 1.0 - beta1 ** (k + 1)
        bc2 = 1.0 - beta2 ** (k + 1)
        step = (lr, beta1, beta2, adam_eps, bc1, bc2)
        for A, g, m, v in ((A_mu, gA_mu, m_mu, v_mu), (A_ls, gA_ls, m_ls, v_ls)):
            for l in range(L):
                n = A[l].size
                adam(A[l].reshape(n), g[l].reshape(n), m[l].reshape(n), v[l].reshape(n), step)
    return out


@njit(fastmath=True, inline="always")
def adam(p, g, m, v, step):
    """In place: the update of `torobo.pvrnn.adam.adam_step`; step = (lr, beta1, beta2, eps,
    bc1, bc2) with the bias corrections bc1, bc2."""
    lr, beta1, beta2, eps, bc1, bc2 = step
    for i in range(p.shape[0]):
        m[i] = beta1 * m[i] + (1.0 - beta1) * g[i]
        v[i] = beta2 * v[i] + (1.0 - beta2) * g[i] * g[i]
        p[i] -= lr * (m[i] / bc1) / (np.sqrt(v[i] / bc2) + eps)
