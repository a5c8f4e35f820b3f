"""PV-RNN: training epoch and error-regression step, fast path and reference side by side.

Training: one epoch as LibPvrnn counts it (forward and backward over all 10 x 4000 steps of
the paper's data, one Adam update), paper network. Error regression: one observation of the
paper network (window x iterations, batch 1) in its steady state (window full). The two
implementations alternate measurement by measurement, so each pair sees the same machine and
their ratio holds on a noisy one. One thread unless stated (numba, BLAS and torch); peak memory
of training is measured in a fresh child process per implementation. LibPvrnn's numbers on
this machine (from the project's reference facts) are included for comparison.
"""

from __future__ import annotations

import argparse
import multiprocessing

import numba
import numpy as np
import torch
from threadpoolctl import threadpool_limits

from torobo.controllers.runtime.statistics import summarize_durations
from torobo.pvrnn import dataset
from torobo.pvrnn.checkpoint import PvrnnModel, load_model
from torobo.pvrnn.config import paper_config
from torobo.pvrnn.model import init_params
from torobo.pvrnn.regression import ErrorRegression, RegressionSettings
from torobo.pvrnn.spec import paper_spec
from torobo.pvrnn.training import Trainer, TrainSettings
from torobo.tools.bench.timing import repeat

LIBPVRNN = {
    "train_epoch_median_s": 0.31,
    "train_epoch_best_s": 0.27,
    "er_step_30x30_median_s": 3.4e-3,
    "er_step_15x15_median_s": 0.87e-3,
}
ER_VARIANTS = {  # name: (engine, dtype)
    "fast_float32": ("fast", "float32"),
    "fast_float64": ("fast", "float64"),
    "reference_float64": ("reference", "float64"),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--epochs", type=int, default=5, help="timed epochs per implementation (5)")
    p.add_argument("--dtypes", default="float32,float64", help="training dtypes")
    p.add_argument("--er", default="30:30,15:15", help="window:iterations settings")
    p.add_argument("--er-steps", type=int, default=50, help="timed fast steps per setting (50)")
    p.add_argument("--reference-er-steps", type=int, default=10, help="timed reference steps (10)")
    p.add_argument("--model", default=None, help="checkpoint (default: untrained paper net)")
    p.add_argument(
        "--skip-memory", action="store_true", help="skip the child processes for peak memory"
    )


def run(args: argparse.Namespace) -> dict:
    torch.set_num_threads(1)
    numba.set_num_threads(1)
    spec = paper_spec()
    data = dataset.generate(spec, sequences=10, cycles=200, seed=0)
    cfg = paper_config()
    model = (
        load_model(args.model)
        if args.model
        else PvrnnModel(cfg, init_params(cfg, 0, torch.float64), spec.to_dict())
    )
    with threadpool_limits(1):
        training = {d: _paired_training(cfg, data, d, args.epochs) for d in args.dtypes.split(",")}
        regression = {
            spec_txt.replace(":", "x"): _paired_regression(model, data, spec_txt, args)
            for spec_txt in args.er.split(",")
        }
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    with threadpool_limits(1):  # BLAS on one thread, as `torobo train` runs it
        trainer = Trainer(cfg, data, TrainSettings(seed=0, dtype="float32"))
        two = summarize_durations(repeat(trainer.run_epoch, args.epochs))
    numba.set_num_threads(1)
    memory = {} if args.skip_memory else {e: _peak_memory(e) for e in ("fast", "reference")}
    return {
        "network": cfg.architecture(),
        "data": {"sequences": data.n_sequences, "steps": data.n_steps},
        "threads": 1,
        "train_epoch": training,
        "train_epoch_fast_float32_two_threads": two,
        "train_peak_memory": memory,
        "er_step": regression,
        "libpvrnn_same_machine": LIBPVRNN,
        "vs_libpvrnn": {
            "train_epoch_fast_float32": training.get("float32", {})
            .get("fast", {})
            .get("median_s", float("nan"))
            / LIBPVRNN["train_epoch_median_s"],
            **{
                f"er_step_{k}_fast_float32": v["fast_float32"]["median_s"]
                / LIBPVRNN[f"er_step_{k}_median_s"]
                for k, v in regression.items()
                if f"er_step_{k}_median_s" in LIBPVRNN
            },
        },
    }


def _once(fn) -> float:
    """The duration of one call of `fn` [s]."""
    return float(repeat(fn, 1, warmup=0)[0])


def _paired_training(cfg, data, dtype: str, epochs: int) -> dict:
    fast = Trainer(cfg, data, TrainSettings(seed=0, dtype=dtype, engine="fast"))
    ref = Trainer(cfg, data, TrainSettings(seed=0, dtype=dtype, engine="reference"))
    fast.run_epoch()  # compile (or load the compiled kernels) and warm up
    ref.run_epoch()
    pairs = [(_once(fast.run_epoch), _once(ref.run_epoch)) for _ in range(epochs)]
    f, r = np.array(pairs).T
    return {
        "fast": summarize_durations(f),
        "reference": summarize_durations(r),
        "speedup_reference_over_fast": _ratios(r / f),
    }


def _paired_regression(model, data, spec_txt: str, args) -> dict:
    window, iterations = (int(v) for v in spec_txt.split(":"))
    observed = data.sequence(0)
    ers = {}
    for name, (engine, dtype) in ER_VARIANTS.items():
        er = ErrorRegression(
            model,
            RegressionSettings(
                window=window, iterations=iterations, seed=0, engine=engine, dtype=dtype
            ),
        )
        for x in observed[:window]:  # fill the window: the steady state is what is timed
            er.step(x)
        ers[name] = er
    times: dict[str, list[float]] = {name: [] for name in ers}
    n_ref = args.reference_er_steps
    for k in range(args.er_steps):
        x = observed[window + k]
        for name, er in ers.items():
            if name.startswith("reference") and k >= n_ref:
                continue
            times[name].append(_once(lambda er=er, x=x: er.step(x)))
    out = {name: summarize_durations(t) for name, t in times.items()}
    ratio = np.array(times["reference_float64"]) / np.array(times["fast_float32"][:n_ref])
    out["speedup_reference_float64_over_fast_float32"] = _ratios(ratio)
    return out


def _ratios(r: np.ndarray) -> dict:
    """Median, min and max of paired ratios (dimensionless)."""
    return {
        "n": int(r.size),
        "median": float(np.median(r)),
        "min": float(r.min()),
        "max": float(r.max()),
    }


def _peak_memory(engine: str) -> dict:
    """Train two epochs of the paper's data in a fresh process; its peak resident memory."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        return pool.apply(_train_two_epochs, (engine,))


def _train_two_epochs(engine: str) -> dict:
    torch.set_num_threads(1)
    numba.set_num_threads(1)
    data = dataset.generate(paper_spec(), sequences=10, cycles=200, seed=0)
    trainer = Trainer(paper_config(), data, TrainSettings(seed=0, engine=engine))
    before = _status_kib("VmRSS")
    with threadpool_limits(1):
        trainer.run_epoch()
        trainer.run_epoch()
    peak = _status_kib("VmHWM")
    return {
        "peak_rss_mib": peak / 1024,
        "rss_before_training_mib": before / 1024,
        "training_mib": (peak - before) / 1024,
    }


def _status_kib(field: str) -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return float(line.split()[1])
    return float("nan")
