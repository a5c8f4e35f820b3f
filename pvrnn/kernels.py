"""The PV-RNN's forward and backward pass written out by hand and compiled with numba.

The same mathematics as the reference, `torobo.pvrnn.model.forward` + `free_energy` on torch
autograd (tests hold the two equal), for any number of layers and a part of B sequences at a
time (training runs the batch as two fixed halves, error regression one sequence).

Layout: time-major, (T, B, n), so that step t of all B sequences is one contiguous (B, n)
block. Per layer l (0 = bottom) the non-recurrent input x = [z_t ; d^{l+1}_t] is stored per
step in XI[l] and its weights stacked as Win[l] = [W_zd | W_td] (d_l, z_l + d_{l+1}); the
prior's as Wp[l] = [W_dmu ; W_dsigma] (2 z_l, d_l); d is stored as [d, 1] so that the biases
ride along as an extra weight row. Only the recurrence h_{t-1} -> h_t is sequential, and on
posterior steps z depends on A and the noise alone; so everything but the recurrent product
W_dd d_{t-1} is computed for many steps at once as one BLAS product (`np.dot`): the drive
Win x_t of a chunk of steps, the priors and the output of all steps in the forward pass; the
output's and the prior's gradients, Win's transpose applied to dF/du and the weight gradients
in the backward pass. The recurrent product of the B sequences is one small product per step
(for one sequence a loop here: faster than a BLAS call at that size).

Chunks: the drive of the forward pass and every per-step gradient of the backward pass live
in buffers of C steps, the weight gradients summed chunk by chunk, so that training's memory
does not grow with them over all T steps; error regression takes its window as one chunk.

Two rules keep the loops fast. Per step nothing creates an array view (numba counts each
view's references with atomic operations, which cost more than a step's arithmetic): arrays
are flattened once per chunk and indexed with offsets. And a loop that writes an array reads
no other part of that array (the compiler would not vectorize it).

Numerical safety as in the reference: log-sigmas clamped to [ln 1e-4, ln 10] (gradient passed
inside the bounds, inclusive), KL from log-sigmas, log-softmax output.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import TYPE_CHECKING

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, overload

from torobo.pvrnn.params import LOG_SIGMA_MAX, LOG_SIGMA_MIN

if TYPE_CHECKING:
    from numba.core.decorators import _JITOptions  # numba's type of its options (its stubs)

# Of fast math only the flags that change no finite result (no NaN or infinity reaches these
# loops, and the sign of a zero does not matter), and numpy's error model: a float division is
# not checked for a zero divisor, which would keep every loop that divides from vectorizing.
# Reassociation and fused multiply-adds are left out: with them the compiled code, and so the
# numbers, depended on how the kernels were built (a session just compiled and the same session
# loaded from numba's cache differed from the first planner step on; the ray sweep's table
# then differed from the serial one whenever one side compiled); they gained ~10 % per step.
_FAST: _JITOptions = {"fastmath": {"nnan", "ninf", "nsz"}, "error_model": "numpy"}
_inline = njit(**(_FAST | {"inline": "always"}))
_kernel = njit(cache=True, **(_FAST | {"nogil": True}))


def _strip(context, builder, typ, value):
    """`value` of numba type `typ` with every array's meminfo and parent set to null."""
    if isinstance(typ, types.Array):
        ary = context.make_array(typ)(context, builder, value=value)
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        ary.parent = cgutils.get_null_value(ary.parent.type)
        return ary._getvalue()
    if isinstance(typ, types.BaseTuple):
        out = value
        for i, t in enumerate(typ.types):
            item = _strip(context, builder, t, builder.extract_value(value, i))
            out = builder.insert_value(out, item, i)
        return out
    return value


@intrinsic
def _borrow(typingctx, x):
    """x (arrays, nested in tuples) as borrowed arrays: without the handle numba counts their
    references on, so that views of them cost no atomic operations. The caller keeps the
    arrays alive for the call."""

    def codegen(context, builder, sig, args):
        return _strip(context, builder, sig.args[0], args[0])

    return x(x), codegen


Net = namedtuple("Net", "WinT Win WddbT Wdd WpbT Wp WobT Wo inv_tau n_soft")
"""The network in one dtype: per layer tuples of the matrices the backward pass applies,
Win (d_l, z_l + d_{l+1}), W_dd, Wp (2 z_l, d_l), and for the forward pass their transposes
with the bias as an extra row: WinT = Win^T, WddbT = [W_dd^T; b_h] (d_l + 1, d_l),
WpbT = [Wp^T; b_mu, b_sigma] (d_l + 1, 2 z_l); then WobT = [W_o^T; b_o] (d_1 + 1, n_out),
Wo = W_o; inv_tau (L,) = 1 / tau; n_soft."""

Forward = namedtuple(
    "Forward", "XI DX H U HB AP MUP LSP SP MUQ LSQ SQ PROB E KL F R S SI SF SW"
)
"""What the forward pass writes, for a part of B sequences over T steps (Tq posterior ones)
in chunks of C steps, per layer tuples: XI (T, B, z_l + d_{l+1}) the inputs [z_t, d^{l+1}_t];
DX (T + 1, B, d_l + 1) [d, 1], DX[0] the state before the first step, DX[t + 1] = [d_t, 1]
(the ones set once); H (C + 1, B, d_l) h over the last chunk, H[0] the h before it; U (C, B,
d_l) the drive Win x_t of the chunk; HB (B, d_l) h_{t-1}; AP (T, B, 2 z_l) prior
pre-activations; MUP, LSP, SP (T, B, z_l) prior mean, log-sigma, sigma; MUQ, LSQ, SQ (Tq, B,
z_l) posterior; PROB (T, B, n_out) the softmax of each joint's n_soft units; E (Tq, B) e_t;
KL (Tq, B) r_t; F (B,) each sequence's loss; R (1, B, d_l) and S ((T + Tq) B J,) scratch;
SI (c,) int64 or int32 as the dtype's width, SF = SI viewed as floats, SW (c,) floats: the
vectorized functions' scratch."""

Backward = namedtuple("Backward", "GO GD GU GAP GP GX gH gA_mu gA_ls")
"""The backward pass's buffers, with C steps: GO (C, B, n_out) = dF/do; GD (C, B, d_1) the
output's gradient of d^1; per layer GU (C + 1, B, d_l) = dF/du (u the layer input before
1/tau, bias included) and GAP (C + 1, B, 2 z_l) = dF/d(prior pre-activations), row C that of
the step after the chunk; GP (C, B, d_l) the prior's gradient of d_t; GX (C, B, z_l +
d_{l+1}) = dF/dx; gH (B, d_l) dF/dh of the step after the chunk; gA_mu, gA_ls (batch, Tq,
z_l) the gradients of A, rows b0 .. b0 + B - 1 written."""

Targets = namedtuple("Targets", "Q qlogq mask kl_weight")
"""A part's targets, time-major: Q (Tq, B, n_out) target softmax, qlogq (Tq, B) the sum of
Q ln Q per step, mask (Tq, B), kl_weight (Tq, L) the weight of each step's KL term
(N_x / N_z(l) w_l, beta_l at t = 1)."""

# -- vectorizable exp, tanh and log --------------------------------------------------------
# libm's exp, tanh and log are scalar calls that stop the compiler from vectorizing a loop.
# exp: range reduction x = k ln2 + r, a polynomial for exp(r) and 2^k written into the
# exponent bits: relative error ~1e-16 in float64 (Taylor to degree 13), ~1e-7 in float32
# (Cephes). tanh: a rational function in float32 (`_tanh32`), from exp in float64. log
# (x > 0, normal): x = m 2^e with m in [sqrt(1/2), sqrt(2)), ln x = e ln2 + ln(1 + (m - 1)),
# Cephes' rational approximation (float64) or polynomial (float32). They read x[xo:xo + n],
# write out[oo:oo + n] (out may be x) and use the scratch SI, SF, SW (n <= c).

_LOG2E = 1.4426950408889634
_LN2 = 0.6931471805599453
_C = tuple(1.0 / math.factorial(k) for k in range(14))
_C0, _C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8, _C9, _C10, _C11, _C12, _C13 = _C
_F32 = np.float32
_SQRTH = 0.70710678118654752440
_LP = (
    1.01875663804580931796e-4,
    4.97494994976747001425e-1,
    4.70579119878881725854e0,
    1.44989225341610930846e1,
    1.79368678507819816313e1,
    7.70838733755885391666e0,
)
_LQ = (
    1.12873587189167450590e1,
    4.52279145837532221105e1,
    8.29875266912776603211e1,
    7.11544750618563894466e1,
    2.31251620126765340583e1,
)


@_inline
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


@_inline
def _exp_poly32(r):
    p = _F32(1.9875691500e-4)
    p = p * r + _F32(1.3981999507e-3)
    p = p * r + _F32(8.3334519073e-3)
    p = p * r + _F32(4.1665795894e-2)
    p = p * r + _F32(1.6666665459e-1)
    p = p * r + _F32(5.0000001201e-1)
    return p * r * r + r + _F32(1.0)


def _exp_stage(v, i, SI, SW):
    """The first half of exp(v), for element i: the polynomial of the reduced argument into
    SW[i], 2^k as float bits into SI[i] (exp(v) = SW[i] * SF[i] then); elementwise, so that a
    caller's loop vectorizes."""
    raise NotImplementedError("compiled only")


@overload(_exp_stage, jit_options=_FAST, inline="always")
def _exp_stage_typed(v, i, SI, SW):
    if SW.dtype == types.float32:

        def impl(v, i, SI, SW):
            xi = min(max(v, _F32(-87.0)), _F32(88.0))
            k = np.floor(xi * _F32(_LOG2E) + _F32(0.5))
            r = xi - k * _F32(0.693359375) - k * _F32(-2.12194440e-4)
            SW[i] = _exp_poly32(r)
            SI[i] = (np.int32(k) + np.int32(127)) << np.int32(23)

    else:

        def impl(v, i, SI, SW):
            xi = min(max(v, -700.0), 700.0)
            k = np.floor(xi * _LOG2E + 0.5)
            SW[i] = _exp_poly64(xi - k * _LN2)
            SI[i] = (np.int64(k) + 1023) << 52

    return impl


@_inline
def _exp2(x, xo, out, oo, n, two, SI, SF, SW):
    """out = exp(two x) (two = 1 or 2); the first loop writes only scratch, so that out may
    be x and both loops vectorize."""
    for i in range(n):
        _exp_stage(two * x[xo + i], i, SI, SW)
    for i in range(n):
        out[oo + i] = SW[i] * SF[i]


def _log64(x, xo, out, oo, n, SI, SF, SW):
    for i in range(n):
        SF[i] = x[xo + i]
    for i in range(n):
        ix = SI[i]
        SW[i] = ((ix >> 52) & 0x7FF) - 1022  # the exponent e, m = x 2^-e in [0.5, 1)
        SI[i] = (ix & 0x000FFFFFFFFFFFFF) | 0x3FE0000000000000
    for i in range(n):
        m = SF[i]
        e = SW[i]
        low = m < _SQRTH
        e = e - 1.0 if low else e
        r = (m + m if low else m) - 1.0
        z = r * r
        p = ((((_LP[0] * r + _LP[1]) * r + _LP[2]) * r + _LP[3]) * r + _LP[4]) * r + _LP[5]
        q = ((((r + _LQ[0]) * r + _LQ[1]) * r + _LQ[2]) * r + _LQ[3]) * r + _LQ[4]
        y = r * (z * p / q) - e * 2.121944400546905827679e-4 - 0.5 * z
        out[oo + i] = r + y + e * 0.693359375


def _log32(x, xo, out, oo, n, SI, SF, SW):
    for i in range(n):
        SF[i] = x[xo + i]
    for i in range(n):
        ix = SI[i]
        SW[i] = ((ix >> np.int32(23)) & np.int32(0xFF)) - np.int32(126)
        SI[i] = (ix & np.int32(0x007FFFFF)) | np.int32(0x3F000000)
    for i in range(n):
        m = SF[i]
        e = SW[i]
        low = m < _F32(_SQRTH)
        e = e - _F32(1.0) if low else e
        r = (m + m if low else m) - _F32(1.0)
        z = r * r
        y = _F32(7.0376836292e-2)
        y = y * r + _F32(-1.1514610310e-1)
        y = y * r + _F32(1.1676998740e-1)
        y = y * r + _F32(-1.2420140846e-1)
        y = y * r + _F32(1.4249322787e-1)
        y = y * r + _F32(-1.6668057665e-1)
        y = y * r + _F32(2.0000714765e-1)
        y = y * r + _F32(-2.4999993993e-1)
        y = y * r + _F32(3.3333331174e-1)
        y = y * r * z - e * _F32(2.12194440e-4) - _F32(0.5) * z
        out[oo + i] = r + y + e * _F32(0.693359375)


def _vexp(x, xo, out, oo, n, SI, SF, SW):
    """out[oo:oo + n] = exp(x[xo:xo + n]), vectorized; n <= len(SI)."""
    raise NotImplementedError("compiled only")


def _vtanh(x, xo, out, oo, n, SI, SF, SW):
    """out = tanh(x), vectorized, as `_vexp`: `_tanh32` in float32, 1 - 2 / (exp(2x) + 1) in
    float64."""
    raise NotImplementedError("compiled only")


def _vlog(x, xo, out, oo, n, SI, SF, SW):
    """out = ln(x) for positive normal x, vectorized, as `_vexp`."""
    raise NotImplementedError("compiled only")


@overload(_vexp, jit_options=_FAST)
def _vexp_typed(x, xo, out, oo, n, SI, SF, SW):
    one = _F32(1.0) if x.dtype == types.float32 else 1.0

    def impl(x, xo, out, oo, n, SI, SF, SW):
        _exp2(x, xo, out, oo, n, one, SI, SF, SW)

    return impl


@overload(_vtanh, jit_options=_FAST)
def _vtanh_typed(x, xo, out, oo, n, SI, SF, SW):
    if x.dtype == types.float32:  # a rational function: no scratch, one vectorized loop

        def impl32(x, xo, out, oo, n, SI, SF, SW):
            for i in range(n):
                out[oo + i] = _tanh32(x[xo + i])

        return impl32

    def impl(x, xo, out, oo, n, SI, SF, SW):
        _exp2(x, xo, out, oo, n, 2.0, SI, SF, SW)
        for i in range(n):
            out[oo + i] = 1.0 - 2.0 / (out[oo + i] + 1.0)

    return impl


@_inline
def _tanh32(x):
    """tanh of a float32 as Eigen computes it (`generic_fast_tanh_float`): x p(x^2) / q(x^2),
    degrees 13 and 6, on |x| < 7.9053111, +-1 beyond; error below 2.8e-7, and, unlike
    1 - 2 / (exp(2x) + 1), none near 0. Plain arithmetic and a select, so that loops of it
    vectorize."""
    if x >= _F32(7.90531110763549805):
        return _F32(1.0)
    if x <= _F32(-7.90531110763549805):
        return _F32(-1.0)
    x2 = x * x
    p = _F32(-2.76076847742355e-16)
    p = p * x2 + _F32(2.00018790482477e-13)
    p = p * x2 + _F32(-8.60467152213735e-11)
    p = p * x2 + _F32(5.12229709037114e-08)
    p = p * x2 + _F32(1.48572235717979e-05)
    p = p * x2 + _F32(6.37261928875436e-04)
    p = p * x2 + _F32(4.89352455891786e-03)
    q = _F32(1.19825839466702e-06)
    q = q * x2 + _F32(1.18534705686654e-04)
    q = q * x2 + _F32(2.26843463243900e-03)
    q = q * x2 + _F32(4.89352518554385e-03)
    return x * p / q


def _tanh(x):
    """tanh of one value: `_tanh32` for float32 (as `_vtanh`), libm's for float64."""
    raise NotImplementedError("compiled only")


@overload(_tanh, jit_options=_FAST, inline="always")
def _tanh_typed(x):
    if x == types.float32:
        return lambda x: _tanh32(x)
    return lambda x: np.tanh(x)


@overload(_vlog, jit_options=_FAST)
def _vlog_typed(x, xo, out, oo, n, SI, SF, SW):
    log = njit(_log32 if x.dtype == types.float32 else _log64, **_FAST, inline="always")

    def impl(x, xo, out, oo, n, SI, SF, SW):
        log(x, xo, out, oo, n, SI, SF, SW)

    return impl


_EXP, _TANH, _LOG = 0, 1, 2


@_inline
def _apply(fn, x, xo, out, oo, n, fw):
    """out[oo:oo + n] = fn(x[xo:xo + n]) for any n, fn one of _EXP, _TANH, _LOG (a constant
    at every call, so the branch folds away), in pieces of the scratch's length."""
    c = fw.SI.shape[0]
    for s in range(0, n, c):
        m = min(c, n - s)
        if fn == _EXP:
            _vexp(x, xo + s, out, oo + s, m, fw.SI, fw.SF, fw.SW)
        elif fn == _TANH:
            _vtanh(x, xo + s, out, oo + s, m, fw.SI, fw.SF, fw.SW)
        else:
            _vlog(x, xo + s, out, oo + s, m, fw.SI, fw.SF, fw.SW)


# -- small dense algebra -------------------------------------------------------------------


@_inline
def _product(X, x, t, W, Y, y, r):
    """Row block t of X (T, B, m) times W (m, n) into row block r of Y (R, B, n); x, y are X
    and Y flattened. One BLAS product; for B = 1 W's rows scaled and added, four at a time,
    on the flat arrays (faster than a BLAS call at this size, and no views)."""
    if X.shape[1] > 1:
        np.dot(X[t], W, Y[r])
        return
    m, n = W.shape
    xo = t * X.shape[2]
    yo = r * Y.shape[2]
    for j in range(n):
        y[yo + j] = 0.0
    i = 0
    while i + 4 <= m:
        g0 = x[xo + i]
        g1 = x[xo + i + 1]
        g2 = x[xo + i + 2]
        g3 = x[xo + i + 3]
        for j in range(n):
            y[yo + j] += W[i, j] * g0 + W[i + 1, j] * g1 + W[i + 2, j] * g2 + W[i + 3, j] * g3
        i += 4
    while i < m:
        gi = x[xo + i]
        for j in range(n):
            y[yo + j] += W[i, j] * gi
        i += 1


@_inline
def _add_product(X, Y, tmp, out):
    """out += X.T @ Y for row blocks X (R, m), Y (R, n); tmp (m, n) is scratch."""
    np.dot(X.T, Y, tmp)
    o = out.reshape(out.size)
    s = tmp.reshape(tmp.size)
    for i in range(o.shape[0]):
        o[i] += s[i]


@_inline
def _copy(src, so, dst, do, n):
    """dst[do:do + n] = src[so:so + n], a loop (numba's array assignment compares the arrays'
    reference-counting handles to detect overlap, which borrowed arrays do not have)."""
    for i in range(n):
        dst[do + i] = src[so + i]


@_inline
def _clamp(x):
    return min(max(x, LOG_SIGMA_MIN), LOG_SIGMA_MAX)


@_inline
def _inside(x):
    """Where the clamp passes the gradient: inside the bounds, inclusive."""
    return LOG_SIGMA_MIN <= x <= LOG_SIGMA_MAX


@_inline
def _zoff(MUQ):
    """Where each layer's units start on the noise's last axis."""
    L = len(MUQ)
    out = np.zeros(L, np.int64)
    for l in range(1, L):
        out[l] = out[l - 1] + MUQ[l - 1].shape[2]
    return out


# -- the forward pass ----------------------------------------------------------------------


@_kernel
def forward(net, post, eps, k, b0, at_start, state, targets, fw, losses=True):
    """Run a part of B sequences (b0 .. b0 + B - 1 of the batch) over T steps with noise
    sample k: the first Tq steps on the posterior, later ones on the prior; with `losses`,
    e_t, r_t and each sequence's loss sum_t mask_t (e_t + sum_l kl_weight[t, l] r^l_t)
    (# Eq. LossFunction) into fw.E, fw.KL, fw.F.

    net: `Net`; post: (A_mu, A_ls), per layer (batch, Tq, z_l); eps (K, batch, >= T, sum z)
    the noise, layer l's units after those of the layers below; state: (h0, d0), per layer
    (B, d_l), the state before the first step; at_start: the first step is t = 1 of a
    sequence (prior N(0, 1)); targets: `Targets`; fw: `Forward`.
    """
    net, post, eps, state, targets, fw = _borrow((net, post, eps, state, targets, fw))
    L = len(fw.DX)
    T = fw.DX[0].shape[0] - 1
    B = fw.DX[0].shape[1]
    Tq = fw.MUQ[0].shape[0]
    C = fw.H[0].shape[0] - 1
    zoff = _zoff(fw.MUQ)
    h0, d0 = state
    for l in range(L):
        nd = fw.HB[l].shape[1]
        h = h0[l].reshape(B * nd)
        d = d0[l].reshape(B * nd)
        dx = fw.DX[l].reshape(fw.DX[l].size)
        _copy(h, 0, fw.H[l].reshape(fw.H[l].size), 0, B * nd)
        _copy(h, 0, fw.HB[l].reshape(B * nd), 0, B * nd)
        for b in range(B):
            _copy(d, b * nd, dx, b * (nd + 1), nd)
        _posterior(l, k, b0, zoff[l], post, eps, fw)
    for t0 in range(0, T, C):  # Eq. hiddenlayer, chunk by chunk
        t1 = min(t0 + C, T)
        if t0 > 0:
            for l in range(L):
                h = fw.H[l].reshape(fw.H[l].size)
                n = fw.HB[l].size
                _copy(h, C * n, h, 0, n)
        q1 = min(t1, Tq)
        if q1 > t0:
            for l in range(L - 1, -1, -1):  # posterior steps, the top layer first
                _posterior_chunk(l, t0, q1, net, fw)
        for t in range(max(t0, Tq), t1):
            _prior_step(t, t - t0, k, b0, at_start, zoff, net, eps, fw)
    for l in range(L):  # Eq. p of the posterior steps, from d_{t-1}
        if Tq > 0:
            _priors(l, Tq, at_start, net, fw)
    _output(T, Tq, net, targets, fw, losses)
    if losses:
        _kl_and_loss(targets, fw)


@_inline
def _posterior(l, k, b0, zo, post, eps, fw):
    """Layer l's posterior of every step, mu = tanh(A_mu), sigma = exp(A_sigma), and its
    samples z = mu + sigma eps into XI: A and the noise only."""
    Tq, B, nz = fw.MUQ[l].shape
    n = Tq * B * nz
    ni = fw.XI[l].shape[2]
    mq = fw.MUQ[l].reshape(n)
    lq = fw.LSQ[l].reshape(n)
    sq = fw.SQ[l].reshape(n)
    x = fw.XI[l].reshape(fw.XI[l].size)
    a_mu = post[0][l].reshape(post[0][l].size)
    a_ls = post[1][l].reshape(post[1][l].size)
    _, nb, Te, zs = eps.shape
    e = eps.reshape(eps.size)
    for b in range(B):  # (batch, Tq, z) -> (Tq, B, z)
        for t in range(Tq):
            ao = ((b0 + b) * Tq + t) * nz
            qo = (t * B + b) * nz
            for i in range(nz):
                mq[qo + i] = a_mu[ao + i]
                lq[qo + i] = _clamp(a_ls[ao + i])
    _apply(_TANH, mq, 0, mq, 0, n, fw)
    _apply(_EXP, lq, 0, sq, 0, n, fw)
    for b in range(B):
        for t in range(Tq):
            xo = (t * B + b) * ni
            qo = (t * B + b) * nz
            eo = ((k * nb + b0 + b) * Te + t) * zs + zo
            for i in range(nz):
                x[xo + i] = mq[qo + i] + sq[qo + i] * e[eo + i]


@_inline
def _copy_up(l, t0, t1, fw):
    """The layer above's d_t into layer l's inputs x_t, steps t0 .. t1 - 1."""
    B = fw.DX[l].shape[1]
    nz = fw.MUQ[l].shape[2]
    ni = fw.XI[l].shape[2]
    wu = fw.DX[l + 1].shape[2]
    x = fw.XI[l].reshape(fw.XI[l].size)
    up = fw.DX[l + 1].reshape(fw.DX[l + 1].size)
    for t in range(t0, t1):
        for b in range(B):
            xo = (t * B + b) * ni + nz
            uo = ((t + 1) * B + b) * wu
            for j in range(ni - nz):
                x[xo + j] = up[uo + j]


@_inline
def _posterior_chunk(l, t0, t1, net, fw):
    """Layer l over the posterior steps t0 .. t1 - 1 of one chunk: the drive Win x_t of all
    its steps as one product, then the recurrence. # Eq. hiddenlayer"""
    XI, DX, U, R = fw.XI[l], fw.DX[l], fw.U[l], fw.R[l]
    WddbT = net.WddbT[l]
    B, nd = fw.HB[l].shape
    ni = XI.shape[2]
    n = t1 - t0
    if l < len(fw.DX) - 1:  # the layer above at the same step
        _copy_up(l, t0, t1, fw)
    np.dot(XI[t0:t1].reshape(n * B, ni), net.WinT[l], U[:n].reshape(n * B, nd))
    flat = _flat_state(l, fw)
    for t in range(t0, t1):
        _product(DX, flat[4], t, WddbT, R, flat[3], 0)  # W_dd d_{t-1} + b_h
        _h_and_d(t, t - t0, net.inv_tau[l], flat, fw)


@_inline
def _flat_state(l, fw):
    """Layer l's HB, H, U, R, DX flattened, for the steps of `_h_and_d`."""
    return (
        fw.HB[l].reshape(fw.HB[l].size),
        fw.H[l].reshape(fw.H[l].size),
        fw.U[l].reshape(fw.U[l].size),
        fw.R[l].reshape(fw.R[l].size),
        fw.DX[l].reshape(fw.DX[l].size),
    )


@_inline
def _h_and_d(t, r, a, flat, fw):
    """h_t = (1 - a) h_{t-1} + a u_t, u_t = the drive (U row r) + R (W_dd d_{t-1} + b_h),
    into HB and H row r + 1; then d_t = tanh(h_t) into DX row t + 1. Two loops, so that each
    vectorizes (one loop writing h, d and the scratch did not). # Eq. hiddenlayer"""
    hb, h, u, rr, dx = flat
    B = fw.F.shape[0]
    n = hb.shape[0]  # B d_l
    nd = n // B
    keep = fw.F.dtype.type(1.0) - a
    uo = r * n
    ho = (r + 1) * n
    for i in range(n):
        v = keep * hb[i] + a * (u[uo + i] + rr[i])
        hb[i] = v
        h[ho + i] = v
    for b in range(B):
        _apply(_TANH, hb, b * nd, dx, ((t + 1) * B + b) * (nd + 1), nd, fw)


@_inline
def _priors(l, Tq, at_start, net, fw):
    """Eq. p of the posterior steps of layer l as one product, from d_{t-1}."""
    B = fw.DX[l].shape[1]
    nz = fw.MUP[l].shape[2]
    nd1 = fw.DX[l].shape[2]
    AP = fw.AP[l]
    np.dot(fw.DX[l][:Tq].reshape(Tq * B, nd1), net.WpbT[l], AP[:Tq].reshape(Tq * B, 2 * nz))
    ap = AP.reshape(AP.size)
    mp = fw.MUP[l].reshape(fw.MUP[l].size)
    lp = fw.LSP[l].reshape(fw.LSP[l].size)
    if at_start:  # the prior at t = 1 is N(0, 1)
        for i in range(B * 2 * nz):
            ap[i] = 0.0
    for row in range(Tq * B):
        for i in range(nz):
            mp[row * nz + i] = ap[row * 2 * nz + i]
            lp[row * nz + i] = _clamp(ap[row * 2 * nz + nz + i])
    n = Tq * B * nz
    _apply(_TANH, mp, 0, mp, 0, n, fw)
    _apply(_EXP, lp, 0, fw.SP[l].reshape(fw.SP[l].size), 0, n, fw)


@_inline
def _prior_step(t, r, k, b0, at_start, zoff, net, eps, fw):
    """Step t (row r of the chunk) of every layer, the top first, with z from the prior."""
    L = len(fw.DX)
    B = fw.DX[0].shape[1]
    _, nb, Te, zs = eps.shape
    e = eps.reshape(eps.size)
    for l in range(L - 1, -1, -1):
        nz = fw.MUP[l].shape[2]
        ni = fw.XI[l].shape[2]
        AP, DX, XI, U, R = fw.AP[l], fw.DX[l], fw.XI[l], fw.U[l], fw.R[l]
        ap = AP.reshape(AP.size)
        dx = DX.reshape(DX.size)
        if t == 0 and at_start:  # N(0, 1)
            for i in range(B * 2 * nz):
                ap[t * B * 2 * nz + i] = 0.0
        else:  # Eq. p
            _product(DX, dx, t, net.WpbT[l], AP, ap, t)
        mp = fw.MUP[l].reshape(fw.MUP[l].size)
        lp = fw.LSP[l].reshape(fw.LSP[l].size)
        sp = fw.SP[l].reshape(fw.SP[l].size)
        x = XI.reshape(XI.size)
        for b in range(B):
            po = (t * B + b) * nz
            eo = ((k * nb + b0 + b) * Te + t) * zs + zoff[l]
            for i in range(nz):  # few units: scalar calls
                mp[po + i] = _tanh(ap[2 * po + i])
                lp[po + i] = _clamp(ap[2 * po + nz + i])
                sp[po + i] = np.exp(lp[po + i])
                x[(t * B + b) * ni + i] = mp[po + i] + sp[po + i] * e[eo + i]
        if l < L - 1:
            _copy_up(l, t, t + 1, fw)
        flat = _flat_state(l, fw)
        _product(XI, x, t, net.WinT[l], U, flat[2], r)
        _product(DX, dx, t, net.WddbT[l], R, flat[3], 0)
        _h_and_d(t, r, net.inv_tau[l], flat, fw)


@_inline
def _output(T, Tq, net, targets, fw, losses):
    """Eq. output of all steps as one product, a log-softmax per joint, and (with `losses`)
    e_t of the posterior steps. # Eq. negativeLog: e_t = sum_joints KL(Q || P)"""
    n_soft = net.n_soft
    PROB, S = fw.PROB, fw.S
    B = PROB.shape[1]
    n_out = PROB.shape[2]
    nj = n_out // n_soft
    one = PROB.dtype.type(1.0)
    D = fw.DX[0]
    np.dot(D[1 : T + 1].reshape(T * B, D.shape[2]), net.WobT, PROB.reshape(T * B, n_out))
    p = PROB.reshape(PROB.size)
    for g in range(T * B * nj):  # logits less each joint's max
        base = g * n_soft
        m = p[base]
        for i in range(1, n_soft):
            m = max(m, p[base + i])
        for i in range(n_soft):
            p[base + i] -= m
    q = targets.Q.reshape(targets.Q.size)
    qlogq = targets.qlogq.reshape(targets.qlogq.size)
    e = fw.E.reshape(fw.E.size)
    if losses:  # e_t = sum Q ln Q - sum_c Q_c x_c + sum_j (sum_i Q_ji) ln s_j
        for row in range(Tq * B):
            acc = qlogq[row]
            for c in range(n_out):
                acc -= q[row * n_out + c] * p[row * n_out + c]
            e[row] = acc
    _apply(_EXP, p, 0, p, 0, T * B * n_out, fw)
    for g in range(T * B * nj):  # normalise, keeping each joint's sum s_j
        base = g * n_soft
        sj = p[base]
        for i in range(1, n_soft):
            sj += p[base + i]
        S[g] = sj
        inv = one / sj
        for i in range(n_soft):
            p[base + i] *= inv
    if losses and Tq > 0:
        ls = T * B * nj  # ln s_j after the sums
        _apply(_LOG, S, 0, S, ls, Tq * B * nj, fw)
        for row in range(Tq * B):
            acc = e[row]
            for j in range(nj):
                base = row * n_out + j * n_soft
                qs = q[base]
                for i in range(1, n_soft):
                    qs += q[base + i]
                acc += qs * S[ls + row * nj + j]
            e[row] = acc


@_inline
def _kl_and_loss(targets, fw):
    """r_t of every layer and posterior step (# Eq. KLD, from log-sigmas), and the loss of
    each sequence."""
    L = len(fw.MUQ)
    Tq, B, _ = fw.MUQ[0].shape
    F = fw.F
    one = F.dtype.type(1.0)
    half = F.dtype.type(0.5)
    mask, kl_weight, E = targets.mask, targets.kl_weight, fw.E
    F[:] = 0.0
    for l in range(L):
        nz = fw.MUQ[l].shape[2]
        mq = fw.MUQ[l].reshape(fw.MUQ[l].size)
        lq = fw.LSQ[l].reshape(fw.LSQ[l].size)
        sq = fw.SQ[l].reshape(fw.SQ[l].size)
        mp = fw.MUP[l].reshape(fw.MUP[l].size)
        lp = fw.LSP[l].reshape(fw.LSP[l].size)
        sp = fw.SP[l].reshape(fw.SP[l].size)
        kl = fw.KL[l]
        for t in range(Tq):
            for b in range(B):
                o = (t * B + b) * nz
                r = F.dtype.type(0.0)
                for i in range(nz):
                    dm = mq[o + i] - mp[o + i]
                    isp = one / sp[o + i]
                    ratio = sq[o + i] * isp
                    r += lp[o + i] - lq[o + i]
                    r += half * (ratio * ratio + dm * dm * isp * isp) - half
                kl[t, b] = r
                F[b] += mask[t, b] * kl_weight[t, l] * r
    for t in range(Tq):
        for b in range(B):
            F[b] += mask[t, b] * E[t, b]


# -- the backward pass ---------------------------------------------------------------------


@_kernel
def backward(net, post, eps, k, b0, at_start, targets, fw, bw, grads):
    """Back-propagate the loss of `forward` (all T steps on the posterior, T = Tq) through
    time, chunk by chunk from the end; write the gradients of A and, unless grads is None,
    the weight gradients. bw: `Backward`; grads: None, or (gW, scratch): gW = (gWin, gU, gP,
    gO), per layer gWin (d_l, z_l + d_{l+1}) = Win's gradient, gU (d_l, d_l + 1) = [W_dd |
    b_h]'s, gP (2 z_l, d_l + 1) = [Wp | b_p]'s, and gO (n_out, d_1 + 1) = [W_o | b_o]'s,
    overwritten with the gradients of sum_b F[b]; scratch of the same shapes.
    """
    net, post, eps, targets, fw, bw = _borrow((net, post, eps, targets, fw, bw))
    n_soft = net.n_soft
    L = len(fw.DX)
    T = fw.DX[0].shape[0] - 1
    B = fw.DX[0].shape[1]
    C = bw.GU[0].shape[0] - 1
    n_out = bw.GO.shape[2]
    nj = n_out // n_soft
    zoff = _zoff(fw.MUQ)
    for l in range(L):
        bw.gH[l][...] = 0.0
        bw.GU[l][C] = 0.0
        bw.GAP[l][C] = 0.0
    if grads is not None:
        for l in range(L):
            grads[0][0][l][...] = 0.0
            grads[0][1][l][...] = 0.0
            grads[0][2][l][...] = 0.0
        grads[0][3][...] = 0.0
    q = targets.Q.reshape(targets.Q.size)
    mask = targets.mask.reshape(targets.mask.size)
    p = fw.PROB.reshape(fw.PROB.size)
    go = bw.GO.reshape(bw.GO.size)
    for t0 in range(((T - 1) // C) * C, -1, -C):
        t1 = min(t0 + C, T)
        n = t1 - t0
        for g in range(n * B * nj):  # d KL(Q || softmax(o)) / do = P sum(Q) - Q, per joint
            base = g * n_soft
            src = t0 * B * n_out + base  # the row of (t0, b) onwards
            mb = mask[t0 * B + g // nj]
            sq = q[src]
            for i in range(1, n_soft):
                sq += q[src + i]
            for i in range(n_soft):
                go[base + i] = mb * (p[src + i] * sq - q[src + i])
        go2 = bw.GO[:n].reshape(n * B, n_out)
        np.dot(go2, net.Wo, bw.GD[:n].reshape(n * B, bw.GD.shape[2]))
        if grads is not None:
            gw, tmp = grads
            d1 = fw.DX[0][t0 + 1 : t1 + 1].reshape(n * B, fw.DX[0].shape[2])
            _add_product(go2, d1, tmp[3], gw[3])
        for l in range(L):  # bottom up: a layer's gradient reaches the layer above at step t
            _backward_chunk(l, t0, t1, k, b0, zoff[l], at_start, net, post, eps, targets, fw, bw)
            if grads is not None:
                gw, tmp = grads
                gu = bw.GU[l][:n].reshape(n * B, bw.GU[l].shape[2])
                gap = bw.GAP[l][:n].reshape(n * B, bw.GAP[l].shape[2])
                x = fw.XI[l][t0:t1].reshape(n * B, fw.XI[l].shape[2])
                dprev = fw.DX[l][t0:t1].reshape(n * B, fw.DX[l].shape[2])
                _add_product(gu, x, tmp[0][l], gw[0][l])
                _add_product(gu, dprev, tmp[1][l], gw[1][l])
                _add_product(gap, dprev, tmp[2][l], gw[2][l])
        for l in range(L):  # the chunk's first step is the next chunk's step after
            for G in (bw.GU[l], bw.GAP[l]):
                g = G.reshape(G.size)
                _copy(g, 0, g, C * (G.size // (C + 1)), G.size // (C + 1))


@_inline
def _backward_chunk(l, t0, t1, k, b0, zo, at_start, net, post, eps, targets, fw, bw):
    """Layer l over the steps t1 - 1 down to t0: the KL term's gradient of the priors and
    the prior's gradient of d_t as products over the chunk, the recurrence of dF/dh, dF/dx of
    all the chunk's steps as one product, the gradients of A."""
    kl_weight = targets.kl_weight
    mask = targets.mask.reshape(targets.mask.size)
    B, nd = fw.HB[l].shape
    C = bw.GU[l].shape[0] - 1
    Tq, _, nz = fw.MUQ[l].shape
    n = t1 - t0
    one = fw.F.dtype.type(1.0)
    zero = fw.F.dtype.type(0.0)
    mp = fw.MUP[l].reshape(fw.MUP[l].size)
    sp = fw.SP[l].reshape(fw.SP[l].size)
    ap = fw.AP[l].reshape(fw.AP[l].size)
    mq = fw.MUQ[l].reshape(fw.MUQ[l].size)
    sq = fw.SQ[l].reshape(fw.SQ[l].size)
    GAP, GU, GP = bw.GAP[l], bw.GU[l], bw.GP[l]
    gap = GAP.reshape(GAP.size)
    for t in range(t0, t1):  # the prior pre-activations' gradient (KL term)
        for b in range(B):
            go = ((t - t0) * B + b) * 2 * nz
            if t == 0 and at_start:  # N(0, 1): no prior parameters
                for i in range(2 * nz):
                    gap[go + i] = zero
                continue
            c = kl_weight[t, l] * mask[t * B + b]
            o = (t * B + b) * nz
            for i in range(nz):
                isp = one / sp[o + i]
                ip2 = isp * isp
                dm = mq[o + i] - mp[o + i]
                gap[go + i] = -c * dm * ip2 * (one - mp[o + i] * mp[o + i])
                ratio = sq[o + i] * sq[o + i] * ip2
                inside = _inside(ap[2 * o + nz + i])
                gap[go + nz + i] = c * (one - ratio - dm * dm * ip2) if inside else zero
    # d_t feeds the prior of step t + 1: rows 1 .. n - 1 of the chunk, then the step after
    Wp = net.Wp[l]
    if n > 1:
        rows = (n - 1) * B
        np.dot(GAP[1:n].reshape(rows, 2 * nz), Wp, GP[: n - 1].reshape(rows, nd))
    _product(GAP, gap, C, Wp, GP, GP.reshape(GP.size), n - 1)
    a = net.inv_tau[l]
    keep = one - a
    src = bw.GD if l == 0 else bw.GX[l - 1]  # through the output, or the layer below's W_td
    off = 0 if l == 0 else fw.MUQ[l - 1].shape[2]
    ws = src.shape[2]
    gs = src.reshape(src.size)
    gp = GP.reshape(GP.size)
    gh = bw.gH[l].reshape(B * nd)
    R = fw.R[l]
    rr = R.reshape(B * nd)
    dx = fw.DX[l].reshape(fw.DX[l].size)
    gu = GU.reshape(GU.size)
    Wdd = net.Wdd[l]
    for t in range(t1 - 1, t0 - 1, -1):
        r = t - t0
        _product(GU, gu, r + 1 if t < t1 - 1 else C, Wdd, R, rr, 0)  # through u_{t+1}
        for b in range(B):  # dF/dd_t: the output or the layer below, the prior, u_{t+1}
            so = (r * B + b) * ws + off
            do = ((t + 1) * B + b) * (nd + 1)
            uo = (r * B + b) * nd
            for j in range(nd):
                d = dx[do + j]
                rr[b * nd + j] = (gs[so + j] + gp[uo + j] + rr[b * nd + j]) * (one - d * d)
        uo = r * B * nd
        for i in range(B * nd):  # dF/dh_t, dF/du_t
            v = rr[i] + gh[i] * keep
            gh[i] = v
            gu[uo + i] = v * a
    GX = bw.GX[l]
    ni = GX.shape[2]
    np.dot(GU[:n].reshape(n * B, nd), net.Win[l], GX[:n].reshape(n * B, ni))
    gz = GX.reshape(GX.size)
    _, nb, Te, zs = eps.shape
    e = eps.reshape(eps.size)
    a_ls = post[1][l].reshape(post[1][l].size)
    gm = bw.gA_mu[l].reshape(bw.gA_mu[l].size)
    gl = bw.gA_ls[l].reshape(bw.gA_ls[l].size)
    for b in range(B):  # z = mu_q + sigma_q eps and the KL term
        for t in range(t0, t1):
            c = kl_weight[t, l] * mask[t * B + b]
            zi = ((t - t0) * B + b) * ni
            o = (t * B + b) * nz
            ao = ((b0 + b) * Tq + t) * nz
            eo = ((k * nb + b0 + b) * Te + t) * zs + zo
            for i in range(nz):
                isp = one / sp[o + i]
                ip2 = isp * isp
                m = mq[o + i]
                s = sq[o + i]
                dm = m - mp[o + i]
                gm[ao + i] = (gz[zi + i] + c * dm * ip2) * (one - m * m)
                g_lsq = gz[zi + i] * e[eo + i] * s + c * (s * s * ip2 - one)
                gl[ao + i] = g_lsq if _inside(a_ls[ao + i]) else zero


# -- drivers -------------------------------------------------------------------------------


@_kernel
def train_part(net, post, eps, b0, state, targets, fw, bw, grads):
    """Forward, loss and backward of one part of the batch with noise sample 0: the loss of
    each of its sequences in fw.F, the gradients of A and of the weights."""
    forward(net, post, eps, 0, b0, True, state, targets, fw, True)
    backward(net, post, eps, 0, b0, True, targets, fw, bw, grads)


@_kernel
def regress(
    net, post, eps, at_start, state, targets, adam_settings, iterations, fw, bw, moments, fw_next
):
    """Online error regression at one observation, for one sequence (B = 1): `iterations` of
    forward, backward and an Adam update of A alone (adam_settings = (lr, beta1, beta2, eps);
    moments = (m_mu, v_mu, m_ls, v_ls), reset to zero here, at every observation); then the
    prediction pass with its losses into fw_next (the window on the posterior, then one step
    on the prior) with noise sample `iterations`. eps (iterations + 1, 1, W + 1, sum z)."""
    net, post, eps, state, targets, fw, bw = _borrow((net, post, eps, state, targets, fw, bw))
    moments, fw_next = _borrow((moments, fw_next))
    lr, beta1, beta2, adam_eps = adam_settings
    A_mu, A_ls = post
    m_mu, v_mu, m_ls, v_ls = moments
    L = len(A_mu)
    for moment in moments:
        for l in range(L):
            moment[l][...] = 0.0
    for k in range(iterations):
        forward(net, post, eps, k, 0, at_start, state, targets, fw, False)
        backward(net, post, eps, k, 0, at_start, targets, fw, bw, None)
        step = adam_constants(lr, beta1, beta2, adam_eps, k + 1, 1.0, A_mu[0].dtype)
        for l in range(L):
            n = A_mu[l].size
            gm = bw.gA_mu[l].reshape(n)
            gs = bw.gA_ls[l].reshape(n)
            adam(A_mu[l].reshape(n), gm, m_mu[l].reshape(n), v_mu[l].reshape(n), step)
            adam(A_ls[l].reshape(n), gs, m_ls[l].reshape(n), v_ls[l].reshape(n), step)
    forward(net, post, eps, iterations, 0, at_start, state, targets, fw_next, True)


@njit(cache=True)
def adam_constants(lr, beta1, beta2, eps, k, scale, dtype):
    """The constants of Adam's step k (1-based) in `dtype`, so that the update runs in the
    parameters' precision, for gradients given times 1 / scale: (lr, beta1, (1 - beta1)
    scale, beta2, (1 - beta2) scale^2, eps, 1 - beta1^k, 1 - beta2^k)."""
    out = np.empty(8, dtype)
    out[0] = lr
    out[1] = beta1
    out[2] = (1.0 - beta1) * scale
    out[3] = beta2
    out[4] = (1.0 - beta2) * scale * scale
    out[5] = eps
    out[6] = 1.0 - beta1**k
    out[7] = 1.0 - beta2**k
    return out


@_kernel
def adam(p, g, m, v, step):
    """In place, for flat arrays: the update of `torobo.pvrnn.adam.adam_step`; step =
    `adam_constants(...)` in p's dtype."""
    lr, beta1, c1, beta2, c2 = step[0], step[1], step[2], step[3], step[4]
    eps, bc1, bc2 = step[5], step[6], step[7]
    for i in range(p.shape[0]):
        m[i] = beta1 * m[i] + c1 * g[i]
        v[i] = beta2 * v[i] + c2 * g[i] * g[i]
        p[i] -= lr * (m[i] / bc1) / (np.sqrt(v[i] / bc2) + eps)
