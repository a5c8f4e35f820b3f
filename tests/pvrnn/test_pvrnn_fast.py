"""The fast path of the PV-RNN equals the reference (torch autograd): losses and gradients of a
training pass, and whole error-regression trajectories, on networks of several shapes; and
neither depends on the number of threads."""

from __future__ import annotations

import ast
import os
import subprocess
import sys

import numpy as np
import pytest
from numba import njit

from torobo.pvrnn import kernels, noise
from torobo.pvrnn.checkpoint import PvrnnModel
from torobo.pvrnn.config import LayerConfig, PvrnnConfig
from torobo.pvrnn.fast import DTYPES, FastTraining
from torobo.pvrnn.params import init_params
from torobo.pvrnn.reference import ReferenceTraining
from torobo.pvrnn.regression import ErrorRegression, RegressionSettings

SHAPES = {
    "one layer": ((7, 3, 1.0),),
    "paper": ((60, 6, 3.0), (30, 3, 9.0)),
    "three layers": ((9, 2, 2.0), (6, 2, 4.0), (4, 1, 8.0)),
}
TOL = {"float64": 1e-10, "float32": 1e-4}


def _config(layers, joints: int = 3) -> PvrnnConfig:
    return PvrnnConfig(
        layers=tuple(LayerConfig(d, z, tau, w=0.02, beta=0.5) for d, z, tau in layers),
        joint_names=tuple(f"j{i}" for i in range(joints)),
        joint_ranges=tuple((-1.0, 1.0 + i) for i in range(joints)),
        n_soft=5,
    )


def _params(cfg: PvrnnConfig, seed: int, dtype=np.float64) -> dict[str, np.ndarray]:
    """Glorot weights with non-zero biases, so that every term of the loss is exercised."""
    rng = np.random.default_rng(seed)
    params = init_params(cfg, seed, np.float64)
    return {k: (v + 0.2 * rng.standard_normal(v.shape)).astype(dtype) for k, v in params.items()}


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-30))


# every (layers, dtype) compiles the kernels anew (about 90 s each for one and three layers in
# float64 on a fresh cache): the paper's shape in both dtypes and one layer in float32 by
# default, the other shapes in float64 with `pytest -m slow`
CASES = [
    ("paper", "float64"),
    pytest.param("one layer", "float64", marks=pytest.mark.slow),
    pytest.param("three layers", "float64", marks=pytest.mark.slow),
    ("paper", "float32"),
    ("one layer", "float32"),
]


@pytest.mark.parametrize(("shape", "dtype"), CASES)
def test_training_pass_equals_reference(shape, dtype):
    """Loss per sequence and the gradients of every weight and of A match autograd (sequences
    of unequal length via the mask; random A, targets and noise), on one thread and on two."""
    cfg = _config(SHAPES[shape])
    dt = DTYPES[dtype]
    B, T = 3, 17
    rng = np.random.default_rng(3)
    params = _params(cfg, 1, dt)
    A_mu = [(0.5 * rng.standard_normal((B, T, la.z))).astype(dt) for la in cfg.layers]
    A_ls = [(0.5 * rng.standard_normal((B, T, la.z)) - 1).astype(dt) for la in cfg.layers]
    x = np.exp(2 * rng.standard_normal((B, T, cfg.n_joints, cfg.n_soft)))
    targets = (x / x.sum(-1, keepdims=True)).astype(dt)
    mask = np.ones((B, T), dt)
    mask[1, 12:] = 0
    mask[2, 5:] = 0
    eps = noise.draw(np.random.default_rng(4), cfg, B, T)

    F_ref, ref = ReferenceTraining(cfg, targets, mask, dt).run(params, A_mu, A_ls, eps)
    one = FastTraining(cfg, targets, mask, dt, threads=1).run(params, A_mu, A_ls, eps)
    F_fast, g_fast = (one[0].copy(), {k: v.copy() for k, v in one[1].items()})
    assert _rel(F_fast, F_ref) < TOL[dtype]
    assert set(g_fast) == set(ref)
    for name, g_ref in ref.items():
        assert _rel(g_fast[name], g_ref) < TOL[dtype], name
    F_two, g_two = FastTraining(cfg, targets, mask, dt, threads=2).run(params, A_mu, A_ls, eps)
    assert np.array_equal(F_two, F_fast)  # the thread count changes nothing, bit for bit
    for name, g in g_fast.items():
        assert np.array_equal(g_two[name], g), name


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_error_regression_trajectories_equal(dtype):
    """For one seed, fast and reference error regression give the same predictions and
    diagnostics step after step, through window growth, sliding and a change of w."""
    cfg = _config(SHAPES["paper"], joints=4)
    model = PvrnnModel(cfg, _params(cfg, 2))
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


def test_vectorized_exp_tanh_and_log_are_accurate():
    """The kernels' vectorizable exp, tanh and log match numpy to ~1e-15 (float64) and ~1e-6
    (float32) over the range the network meets, exp and tanh saturating cleanly beyond it."""

    @njit
    def run(x, a, b, c, SI, SF, SW):
        n = x.size
        for s in range(0, n, SI.size):
            m = min(SI.size, n - s)
            kernels._vexp(x, s, a, s, m, SI, SF, SW)
            kernels._vtanh(x, s, b, s, m, SI, SF, SW)
        for s in range(0, n, SI.size):
            m = min(SI.size, n - s)
            kernels._vlog(a, s, c, s, m, SI, SF, SW)

    for dtype, itype, tol in ((np.float64, np.int64, 1e-15), (np.float32, np.int32, 1e-6)):
        SI = np.zeros(256, itype)
        scratch = (SI, SI.view(dtype), np.zeros(256, dtype))
        x = np.linspace(-30, 30, 20001).astype(dtype)
        a, b, c = np.empty_like(x), np.empty_like(x), np.empty_like(x)
        run(x, a, b, c, *scratch)
        ref = x.astype(np.float64)
        assert np.max(np.abs(a / np.exp(ref) - 1)) < 4 * tol
        assert np.max(np.abs(b - np.tanh(ref))) < 2 * tol
        log_ref = np.log(a.astype(np.float64))
        assert np.max(np.abs(c - log_ref) / np.maximum(1, np.abs(log_ref))) < 4 * tol
        big = np.array([-1e4, 1e4], dtype)
        out, th, lg = np.empty_like(big), np.empty_like(big), np.empty_like(big)
        run(big, out, th, lg, *scratch)
        assert np.all(np.isfinite(out))
        assert th.tolist() == [-1.0, 1.0]


def test_same_seed_repeats_bit_for_bit_wherever_numpy_allocates():
    """Float32 error regression with one seed repeats its predictions bit for bit, with other
    small arrays allocated between the runs (before the kernels' arrays were kept apart, the
    compiled loops took a scalar or a vector path by the arrays' distance: up to 4e-4 apart)."""
    cfg = _config(SHAPES["paper"], joints=4)
    model = PvrnnModel(cfg, _params(cfg, 2))
    angles = np.cumsum(np.random.default_rng(0).normal(0, 0.1, (40, 4)), axis=0) + 0.5
    settings = RegressionSettings(iterations=10, lr=0.1, seed=7, proposal=0.1)
    runs, kept = [], []
    for size in (1, 37, 500, 3000):
        kept.append(np.ones(size, np.float32))  # moves where the next arrays land
        er = ErrorRegression(model, settings)
        runs.append(np.stack([er.step(q).prediction_softmax for q in angles]))
    for other in runs[1:]:
        np.testing.assert_array_equal(other, runs[0])


def test_the_one_thread_limit_reaches_the_blas_numba_calls():
    """In a fresh process, inside training's BLAS limit every BLAS library has one thread,
    SciPy's among them (numba's products call it; when the limit was made before it was
    loaded, it kept a thread per core)."""
    code = (
        "import threadpoolctl\nfrom torobo.pvrnn import fast\n"
        "with fast._BLAS.limit(limits=1, user_api='blas'):\n"
        "    info = threadpoolctl.threadpool_info()\n"
        "print(sorted((i['filepath'].rsplit('/', 1)[-1], i['num_threads']) for i in info))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True, timeout=120
    ).stdout
    libraries = ast.literal_eval(out)
    assert any("scipy_openblas" in f and "64" not in f for f, _ in libraries), libraries
    assert all(n == 1 for _, n in libraries), libraries


_BUILD_AND_RUN = """
import hashlib, numpy as np
from tests.pvrnn.test_pvrnn_fast import SHAPES, _config, _params
from torobo.pvrnn.checkpoint import PvrnnModel
from torobo.pvrnn.regression import ErrorRegression, RegressionSettings
cfg = _config(SHAPES["paper"], joints=4)
model = PvrnnModel(cfg, _params(cfg, 2))
angles = np.cumsum(np.random.default_rng(0).normal(0, 0.1, (12, 4)), axis=0) + 0.5
er = ErrorRegression(model, RegressionSettings(window=8, iterations=5, seed=7, proposal=0.1))
out = np.stack([er.step(q).prediction_softmax for q in angles])
print(hashlib.sha256(out.tobytes()).hexdigest())
"""


@pytest.mark.slow
def test_kernels_just_compiled_and_loaded_from_the_cache_give_the_same_bits(tmp_path):
    """A float32 error regression in a process that compiles the kernels (an empty cache) and
    in one that loads them from that cache: the same predictions, bit for bit (with fast
    math's reassociation and fused multiply-adds they differed from the first step on)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    runs = [
        subprocess.run(
            [sys.executable, "-c", _BUILD_AND_RUN],
            check=True,
            capture_output=True,
            text=True,
            timeout=900,
            env=env,
        ).stdout
        for _ in range(2)
    ]
    assert any(tmp_path.rglob("*.nbi")), "the first process wrote no cache"
    assert runs[0] == runs[1]
