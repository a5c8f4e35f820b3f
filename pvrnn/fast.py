"""The fast path of the PV-RNN: the compiled kernels of `torobo.pvrnn.kernels` behind the
reference's interfaces. `FastTraining` computes one training pass with all gradients;
`FastWindow` runs the window operations of online error regression; `run_prior` runs the
network free (prior generation). The reference (`torobo.pvrnn.model`, torch autograd) stays
beside it, and tests hold the two equal. Nothing here imports torch.

Training splits the batch into two fixed halves, each a part the kernels run on its own
(with two threads at once, the kernels release the GIL); the weight gradients are the sum of
the halves', so results do not depend on the thread count, bit for bit.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.linalg.cython_blas  # noqa: F401  (see _BLAS)
from threadpoolctl import ThreadpoolController

from torobo.compiling import announced
from torobo.pvrnn import kernels
from torobo.pvrnn.config import PvrnnConfig
from torobo.pvrnn.params import Params

ENGINES = ("fast", "reference")
"""The two implementations: these kernels, or the reference on torch autograd."""
DTYPES = {"float32": np.float32, "float64": np.float64}

TRAIN_CHUNK = 50
"""Steps per chunk of training's backward buffers (`torobo.pvrnn.kernels`): enough rows for
efficient BLAS products, little memory."""
_SCRATCH = 4096  # elements of the kernels' int64 scratch (vectorized exp in pieces)
_BLAS = ThreadpoolController()
"""The BLAS libraries of this process, for one-thread limits. numba's np.dot calls SciPy's
BLAS (`scipy.linalg.cython_blas`), a library apart from numpy's; it is loaded above so that
the controller knows it (made before it was loaded, the controller limited only numpy's:
SciPy's kept one thread per core, so that a "one-thread" epoch ran its large products on
two, and training's two halves on four)."""

_SECOND: list[ThreadPoolExecutor] = []


def second_thread() -> ThreadPoolExecutor:
    """Training's second thread when it runs on two: the first half of the batch, the next
    epoch's noise."""
    if not _SECOND:
        _SECOND.append(ThreadPoolExecutor(1, thread_name_prefix="pvrnn-half"))
    return _SECOND[0]


_GUARD = 4096
"""Bytes of free space around every array the kernels touch (`zeros`). Found by measurement:
with 1 KiB the paper network's float32 error regression still differed from run to run by
up to 7e-5 (the distance the loops compare includes the offsets into the arrays); with 4 KiB
every run repeated (`test_same_seed_repeats_bit_for_bit_wherever_numpy_allocates`)."""


def zeros(shape: tuple[int, ...], dtype) -> np.ndarray:
    """np.zeros, 64-byte aligned, with `_GUARD` bytes of its own memory before and after.
    Why: the compiled loops check at run time how far apart the arrays they write and read
    lie, and run a scalar version when two are close; the scalar and vector versions round
    differently (fast math), so results changed in the last bit with where numpy happened to
    put small arrays (measured: float32 error regression repeated with one seed differed by
    up to 4e-4). Kept apart, every run takes the vector path and repeats bit for bit."""
    dtype = np.dtype(dtype)
    size = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    raw = np.zeros(size + 64 + 2 * _GUARD, np.uint8)
    start = _GUARD + -raw.ctypes.data % 64
    return raw[start : start + size].view(dtype).reshape(shape)


def padded(x: np.ndarray, dtype) -> np.ndarray:
    """A copy of `x` in `dtype` in memory of `zeros`."""
    out = zeros(x.shape, dtype)
    out[...] = x
    return out


def kl_weights(cfg: PvrnnConfig, steps: int, w, beta, at_start: bool, dtype) -> np.ndarray:
    """(steps, L): the weight N_x / N_z(l) w_l of each step's KL term, beta_l on a first step
    that is t = 1.  # Eq. LossFunction"""
    out = np.empty((steps, len(cfg.layers)), dtype=dtype)
    for i, layer in enumerate(cfg.layers):
        out[:, i] = cfg.n_joints / layer.z * float(w[i])
        if at_start and steps:
            out[0, i] = cfg.n_joints / layer.z * float(beta[i])
    return out


def xlogx_sum(q: np.ndarray) -> np.ndarray:
    """Sum over the last axis of q ln q, with 0 ln 0 = 0."""
    return np.where(q > 0, q * np.log(np.where(q > 0, q, 1.0)), 0.0).sum(-1)


class PackedNet:
    """The parameters in the kernels' layout (`net` of `torobo.pvrnn.kernels.forward`), in one
    dtype: per layer Win = [W_zd | W_td], W_dd and Wp = [W_dmu; W_dsigma], and for the forward
    products their transposes with the biases as an extra row."""

    def __init__(self, cfg: PvrnnConfig, dtype) -> None:
        self.cfg, self.dtype = cfg, dtype
        n = len(cfg.layers)
        self.nin = [
            la.z + (cfg.layers[i + 1].d if i < n - 1 else 0) for i, la in enumerate(cfg.layers)
        ]
        z = lambda *shape: zeros(shape, dtype)  # noqa: E731
        layers = list(enumerate(cfg.layers))
        self.Win = tuple(z(la.d, self.nin[i]) for i, la in layers)
        self.Wdd = tuple(z(la.d, la.d) for la in cfg.layers)
        self.Wp = tuple(z(2 * la.z, la.d) for la in cfg.layers)
        self.WinT = tuple(z(self.nin[i], la.d) for i, la in layers)
        self.WddbT = tuple(z(la.d + 1, la.d) for la in cfg.layers)
        self.WpbT = tuple(z(la.d + 1, 2 * la.z) for la in cfg.layers)
        self.Wo = z(cfg.n_out, cfg.layers[0].d)
        self.WobT = z(cfg.layers[0].d + 1, cfg.n_out)
        self.inv_tau = np.array([1.0 / la.tau for la in cfg.layers], dtype)

    def load(self, params: Params) -> PackedNet:
        """Copy the values of `params` (names of `torobo.pvrnn.params.param_shapes`) in."""
        for i, la in enumerate(self.cfg.layers):
            p = f"layer{i + 1}."
            d, z = la.d, la.z
            self.Win[i][:, :z] = params[p + "W_zd"]
            if i < len(self.cfg.layers) - 1:
                self.Win[i][:, z:] = params[p + "W_td"]
            self.Wdd[i][...] = params[p + "W_dd"]
            self.Wp[i][:z] = params[p + "W_dmu"]
            self.Wp[i][z:] = params[p + "W_dsigma"]
            self.WinT[i][...] = self.Win[i].T
            self.WddbT[i][:d] = self.Wdd[i].T
            self.WddbT[i][d] = params[p + "b_h"]
            self.WpbT[i][:d] = self.Wp[i].T
            self.WpbT[i][d, :z] = params[p + "b_mu"]
            self.WpbT[i][d, z:] = params[p + "b_sigma"]
        self.Wo[...] = params["output.W_o"]
        self.WobT[:-1] = self.Wo.T
        self.WobT[-1] = params["output.b_o"]
        return self

    def kernel_net(self) -> kernels.Net:
        return kernels.Net(
            self.WinT,
            self.Win,
            self.WddbT,
            self.Wdd,
            self.WpbT,
            self.Wp,
            self.WobT,
            self.Wo,
            self.inv_tau,
            self.cfg.n_soft,
        )

    def new_grads(self) -> tuple:
        """Weight gradients in the kernels' layout (`gW` of `kernels.backward`), zero."""
        with_bias = lambda w: zeros((w.shape[0], w.shape[1] + 1), self.dtype)  # noqa: E731
        return (
            tuple(zeros(w.shape, self.dtype) for w in self.Win),
            tuple(with_bias(w) for w in self.Wdd),
            tuple(with_bias(w) for w in self.Wp),
            with_bias(self.Wo),
        )

    def named(self, grads: tuple) -> dict[str, np.ndarray]:
        """Weight gradients in the kernels' layout -> by parameter name."""
        gWin, gU, gP, gO = grads
        out: dict[str, np.ndarray] = {}
        for i, la in enumerate(self.cfg.layers):
            p = f"layer{i + 1}."
            d, z = la.d, la.z
            out[p + "W_dd"] = gU[i][:, :d]
            out[p + "b_h"] = gU[i][:, d]
            out[p + "W_zd"] = gWin[i][:, :z]
            if i < len(self.cfg.layers) - 1:
                out[p + "W_td"] = gWin[i][:, z:]
            out[p + "W_dmu"] = gP[i][:z, :d]
            out[p + "W_dsigma"] = gP[i][z:, :d]
            out[p + "b_mu"] = gP[i][:z, d]
            out[p + "b_sigma"] = gP[i][z:, d]
        out["output.W_o"] = gO[:, :-1]
        out["output.b_o"] = gO[:, -1]
        return out


class Workspace:
    """Every array the kernels write for a part of B sequences over T steps, of which the
    first Tq sample the posterior (the rest the prior), in chunks of C steps: `forward` (a
    `kernels.Forward`) and, when `backward`, `backward(gA_mu, gA_ls)` (a `kernels.Backward`)."""

    def __init__(
        self, net: PackedNet, B: int, T: int, Tq: int, C: int, backward: bool = False
    ) -> None:
        cfg, dtype = net.cfg, net.dtype
        self.B, self.T, self.Tq = B, T, Tq
        z = lambda *shape: zeros(shape, dtype)  # noqa: E731
        layers = cfg.layers
        DX = tuple(z(T + 1, B, la.d + 1) for la in layers)
        for dx in DX:
            dx[..., -1] = 1.0  # [d, 1]: the biases ride along as a weight row
        SI = zeros((_SCRATCH,), np.int64 if np.dtype(dtype).itemsize == 8 else np.int32)
        self.forward = kernels.Forward(
            XI=tuple(z(T, B, n) for n in net.nin),
            DX=DX,
            H=tuple(z(C + 1, B, la.d) for la in layers),
            U=tuple(z(C, B, la.d) for la in layers),
            HB=tuple(z(B, la.d) for la in layers),
            AP=tuple(z(T, B, 2 * la.z) for la in layers),
            MUP=tuple(z(T, B, la.z) for la in layers),
            LSP=tuple(z(T, B, la.z) for la in layers),
            SP=tuple(z(T, B, la.z) for la in layers),
            MUQ=tuple(z(Tq, B, la.z) for la in layers),
            LSQ=tuple(z(Tq, B, la.z) for la in layers),
            SQ=tuple(z(Tq, B, la.z) for la in layers),
            PROB=z(T, B, cfg.n_out),
            E=z(Tq, B),
            KL=tuple(z(Tq, B) for _ in layers),
            F=z(B),
            R=tuple(z(1, B, la.d) for la in layers),
            S=z((T + Tq) * B * cfg.n_joints),
            SI=SI,
            SF=SI.view(dtype),
            SW=z(_SCRATCH),
        )
        if backward:
            self._backward = (
                z(C, B, cfg.n_out),
                z(C, B, layers[0].d),
                tuple(z(C + 1, B, la.d) for la in layers),
                tuple(z(C + 1, B, 2 * la.z) for la in layers),
                tuple(z(C, B, la.d) for la in layers),
                tuple(z(C, B, n) for n in net.nin),
                tuple(z(B, la.d) for la in layers),
            )

    def backward(self, gA_mu: tuple, gA_ls: tuple) -> kernels.Backward:
        """The backward buffers, with the arrays (batch, Tq, z) the gradients of A go to."""
        return kernels.Backward(*self._backward, gA_mu, gA_ls)

    @property
    def d(self) -> list[np.ndarray]:
        """Per layer d (T + 1, B, d_l): row 0 the state before the first step."""
        return [x[..., :-1] for x in self.forward.DX]


def time_major(x: np.ndarray, dtype) -> np.ndarray:
    """(B, T, ...) -> a contiguous (T, B, ...) copy in `dtype`, in memory of `zeros`."""
    return padded(np.swapaxes(x, 0, 1), dtype)


class FastTraining:
    """One training pass of `torobo.pvrnn.training.Trainer` on the kernels: the loss of Eq.
    LossFunction over all sequences (from t = 1, zero initial state) and its gradients.

    targets (B, T, J, n_soft) target softmax, mask (B, T); both fixed for the run. threads:
    1, or 2 and more for the two halves of the batch at once (the result is the same).
    """

    def __init__(
        self, cfg: PvrnnConfig, targets: np.ndarray, mask: np.ndarray, dtype, threads: int = 1
    ) -> None:
        B, T = mask.shape
        self.cfg, self.dtype, self.threads = cfg, dtype, threads
        self.net = PackedNet(cfg, dtype)
        Q = targets.reshape(B, T, cfg.n_out)
        w, beta = [la.w for la in cfg.layers], [la.beta for la in cfg.layers]
        kl_weight = padded(kl_weights(cfg, T, w, beta, True, dtype), dtype)
        A = lambda: tuple(zeros((B, T, la.z), dtype) for la in cfg.layers)  # noqa: E731
        self.gA_mu, self.gA_ls = A(), A()
        self._post = (A(), A())
        self._eps = zeros((1, B, T, sum(cfg.z_sizes)), dtype)
        half = B // 2
        chunk = min(TRAIN_CHUNK, T)
        self._parts = []
        for b0, b1 in ((0, half), (half, B)) if B > 1 else ((0, B),):
            q = Q[b0:b1]
            self._parts.append(
                _Part(
                    b0,
                    Workspace(self.net, b1 - b0, T, T, chunk, backward=True),
                    kernels.Targets(
                        time_major(q, dtype),
                        time_major(xlogx_sum(q), dtype),
                        time_major(mask[b0:b1], dtype),
                        kl_weight,
                    ),
                    self.net,
                )
            )

    def run(
        self, params: Params, A_mu: list[np.ndarray], A_sigma: list[np.ndarray], eps: np.ndarray
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Loss per sequence (B,) and the gradients of the summed loss, by parameter name and
        `A_mu<l>` / `A_sigma<l>` (l = 0 bottom). A_mu, A_sigma: per layer (B, T, z) in the
        engine's dtype; eps: (B, T, sum z) noise."""
        net = self.net.load(params).kernel_net()
        post, noise = self._post, self._eps  # copied into memory of `zeros`
        for src, dst in zip((*A_mu, *A_sigma), (*post[0], *post[1]), strict=True):
            dst[...] = src
        noise[0] = eps

        def run_part(part: _Part) -> None:
            ws = part.ws
            kernels.train_part(
                net,
                post,
                noise,
                part.b0,
                part.state,
                part.targets,
                ws.forward,
                ws.backward(self.gA_mu, self.gA_ls),
                part.grads,
            )

        with _BLAS.limit(limits=1, user_api="blas"):  # the threads are the halves'
            if self.threads > 1 and len(self._parts) > 1:
                pending = second_thread().submit(run_part, self._parts[0])
                run_part(self._parts[1])
                pending.result()
            else:
                for part in self._parts:
                    run_part(part)
        grads = self.net.named(self._parts[0].grads[0])
        for part in self._parts[1:]:
            for name, g in self.net.named(part.grads[0]).items():
                grads[name] = grads[name] + g
        for i in range(len(self.cfg.layers)):
            grads[f"A_mu{i}"] = self.gA_mu[i]
            grads[f"A_sigma{i}"] = self.gA_ls[i]
        return np.concatenate([p.ws.forward.F for p in self._parts]), grads

    def masked_sums(self) -> tuple[float, list[float]]:
        """Of the last pass: the prediction error and each layer's KL summed over the valid
        sequence-steps."""
        e = 0.0
        kl = [0.0] * len(self.cfg.layers)
        for part in self._parts:
            mask = part.targets[2]
            e += float((part.ws.forward.E * mask).sum())
            for i, k in enumerate(part.ws.forward.KL):
                kl[i] += float((k * mask).sum())
        return e, kl


@dataclass
class _Part:
    """One fixed part of the batch: its first sequence, workspace, time-major targets, zero
    start state and weight gradients (with their scratch)."""

    b0: int
    ws: Workspace
    targets: tuple
    net: PackedNet

    def __post_init__(self) -> None:
        start = tuple(zeros((self.ws.B, la.d), self.net.dtype) for la in self.net.cfg.layers)
        self.state = (start, start)
        self.grads = (self.net.new_grads(), self.net.new_grads())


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


class _WindowSpace:
    """What one window length needs: the regression's workspace (its window in one chunk),
    the prediction's, the gradients of A and Adam's moments."""

    def __init__(self, net: PackedNet, W: int) -> None:
        cfg, dtype = net.cfg, net.dtype
        self.W = W
        self.fit = Workspace(net, 1, W, W, W, backward=True)
        self.predict = Workspace(net, 1, W + 1, W, W + 1)
        shapes = [(1, W, la.z) for la in cfg.layers]
        self.gA = tuple(tuple(zeros(s, dtype) for s in shapes) for _ in range(2))
        self.moments = tuple(tuple(zeros(s, dtype) for s in shapes) for _ in range(4))
        self.mask = padded(np.ones((W, 1)), dtype)
        self.kl_weight: dict[tuple, np.ndarray] = {}
        self._inputs: dict[tuple, _WindowInputs] = {}
        self._net = net

    def inputs(self, eps_shape: tuple[int, ...]) -> _WindowInputs:
        """The buffers the window's inputs are copied into, per noise shape."""
        found = self._inputs.get(eps_shape)
        if found is None:
            found = self._inputs[eps_shape] = _WindowInputs(self._net, eps_shape)
        return found


class _WindowInputs:
    """A window's inputs in memory of `zeros`: A (post), the start state, noise and targets;
    `copied` lists A_mu, A_sigma, h0, d0 per layer in the order `FastWindow.run` fills them."""

    def __init__(self, net: PackedNet, eps_shape: tuple[int, ...]) -> None:
        cfg, dtype = net.cfg, net.dtype
        W = eps_shape[2] - 1
        A = lambda: tuple(zeros((1, W, la.z), dtype) for la in cfg.layers)  # noqa: E731
        S = lambda: tuple(zeros((1, la.d), dtype) for la in cfg.layers)  # noqa: E731
        self.post = (A(), A())
        self.state = (S(), S())
        self.copied = (*self.post[0], *self.post[1], *self.state[0], *self.state[1])
        self.eps = zeros(eps_shape, dtype)
        self.Q = zeros((W, 1, cfg.n_out), dtype)
        self.qlogq = zeros((W, 1), dtype)


class FastWindow:
    """Steps 2 and 3 of `torobo.pvrnn.regression.ErrorRegression` on the kernels: all iterations
    (forward, backward and Adam on A), then the window and one prior step, in one compiled
    call. One workspace, for the window's present length (the window grows to its length,
    then keeps it); kept for every length, the 30 of a window of 30 held 30 MiB."""

    def __init__(self, model, dtype) -> None:
        self.model, self.cfg, self.dtype = model, model.cfg, dtype
        self.net = PackedNet(model.cfg, dtype).load(model.params)
        self._kernel_net = self.net.kernel_net()
        self._space: _WindowSpace | None = None
        self._compile()

    def _compile(self) -> None:
        """Compile the kernels for this network's layers and dtype now (or load them from the
        cache), with one iteration on a window of one step of zeros: not in the loop's first
        planner step. The workspace of that run is dropped, so that the first window starts
        from a new one, as it would without this run."""
        cfg, dt = self.cfg, self.dtype
        layers = cfg.layers
        A = lambda: [np.zeros((1, 1, la.z), dt) for la in layers]  # noqa: E731
        S = lambda: [np.zeros((1, la.d), dt) for la in layers]  # noqa: E731
        w = [la.w for la in layers]
        with announced("the PV-RNN kernels"):
            self.run(
                A(),
                A(),
                np.zeros((1, 1, cfg.n_joints, cfg.n_soft)),
                np.zeros((1, 1)),
                np.zeros((2, 1, 2, sum(cfg.z_sizes))),
                (S(), S()),
                True,
                w,
                w,
                0.1,
                1e-4,
            )
        self._space = None

    def __deepcopy__(self, memo) -> FastWindow:
        """A new engine of the same model: the workspaces are scratch, and a copy would lose
        their layout (SF a view of SI, the guards of `zeros`)."""
        return FastWindow(self.model, self.dtype)

    def run(
        self, A_mu, A_sigma, targets, qlogq, eps, state, at_start, w, beta, lr, adam_eps
    ) -> WindowTrace:
        """Regress A_mu, A_sigma in place ((1, W, z) arrays of the engine's dtype) with
        len(eps) - 1 Adam updates on F^int, then predict. targets (1, W, J, n_soft) and qlogq
        (1, W) their sum of Q ln Q; eps (iterations + 1, 1, W + 1, sum z): sample k < iterations
        is iteration k's noise over the window, the last sample the prediction pass's."""
        cfg, dt = self.cfg, self.dtype
        W = targets.shape[1]
        space = self._space
        if space is None or space.W != W:  # the window grew (or restarted)
            space = self._space = _WindowSpace(self.net, W)
        key = (tuple(w), tuple(beta), at_start)
        kl_weight = space.kl_weight.get(key)
        if kl_weight is None:
            kl_weight = padded(kl_weights(cfg, W, w, beta, at_start, dt), dt)
            space.kl_weight[key] = kl_weight
        inputs = space.inputs(eps.shape)  # copied into memory of `zeros`
        for src, dst in zip((*A_mu, *A_sigma, *state[0], *state[1]), inputs.copied, strict=True):
            dst[...] = src
        inputs.eps[...] = eps
        inputs.Q[...] = targets.reshape(W, 1, cfg.n_out)
        inputs.qlogq[...] = qlogq.reshape(W, 1)
        kernels.regress(
            self._kernel_net,
            inputs.post,
            inputs.eps,
            at_start,
            inputs.state,
            kernels.Targets(inputs.Q, inputs.qlogq, space.mask, kl_weight),
            (float(lr), 0.9, 0.999, float(adam_eps)),  # floats: the types compiled for
            eps.shape[0] - 1,
            space.fit.forward,
            space.fit.backward(*space.gA),
            space.moments,
            space.predict.forward,
        )  # Eq. LossFunction_interaction
        for a, b in zip((*A_mu, *A_sigma), inputs.copied, strict=False):
            a[...] = b
        fw = space.predict.forward
        first = lambda xs: [x[:, 0] for x in xs]  # noqa: E731
        return WindowTrace(
            prob=fw.PROB[:, 0].reshape(W + 1, cfg.n_joints, cfg.n_soft),
            e=fw.E[:, 0],
            kl=first(fw.KL),
            mu_q=first(fw.MUQ),
            sigma_q=first(fw.SQ),
            mu_p=first(fw.MUP),
            sigma_p=first(fw.SP),
            h=[x[1:, 0] for x in fw.H],
            d=[x[1:, 0] for x in space.predict.d],
        )


def run_prior(net: PackedNet, eps: np.ndarray, chunk: int = 1024) -> Workspace:
    """Run the network free from t = 1 (zero state, z from the prior at every step) for the
    sequences and steps of eps (B, T, sum z); returns the workspace of that forward pass."""
    B, T, _ = eps.shape
    dtype = net.dtype
    ws = Workspace(net, B, T, 0, min(chunk, T))
    empty = tuple(np.zeros((B, 0, la.z), dtype) for la in net.cfg.layers)
    state = tuple(zeros((B, la.d), dtype) for la in net.cfg.layers)
    no_targets = kernels.Targets(
        np.zeros((0, B, net.cfg.n_out), dtype),
        np.zeros((0, B), dtype),
        np.zeros((0, B), dtype),
        np.zeros((0, len(net.cfg.layers)), dtype),
    )
    with _BLAS.limit(limits=1, user_api="blas"):
        kernels.forward(
            net.kernel_net(),
            (empty, empty),
            padded(eps[None], dtype),
            0,
            0,
            True,
            (state, state),
            no_targets,
            ws.forward,
        )
    return ws
