"""PV-RNN cost against the work: error-regression step and training epoch, fast float32.

The step against window and iterations, the epoch against layer sizes and sequence count.

One thread (and one CPU with `--pin`). Error regression: the paper network, steady state
(window full), median of `--er-steps` steps per point; one axis varies, the other stays at 30.
Training: the paper's patterns, 4000 steps per sequence, median of `--epochs` epochs after one
warm-up; layer sizes scale d (and z, at least 1) of both layers by the factor at 10 sequences,
the sequence count varies at the paper's sizes. Each series gets a power-law fit t = a x^k
(least squares in log-log) and a polynomial one (affine; quadratic for the layer sizes) and,
with `--plot`, a figure of all four.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from torobo.tools.bench.errors import BenchmarkError

WINDOWS = (5, 10, 20, 30, 50, 100)
ITERATIONS = (5, 10, 20, 30, 50, 100)
SCALES = (0.5, 1.0, 2.0, 4.0)
SEQUENCES = (1, 4, 12, 24, 48)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--er-steps", type=int, default=10, help="timed steps per point (10)")
    p.add_argument("--epochs", type=int, default=3, help="timed epochs per point (3)")
    p.add_argument("--pin", type=int, default=None, metavar="CPU", help="run on this one CPU")
    p.add_argument("--plot", default=None, metavar="PNG", help="draw the four series here")


def run(args: argparse.Namespace) -> dict:
    allowed = sorted(os.sched_getaffinity(0))
    if args.pin is not None and args.pin not in allowed:
        raise BenchmarkError(f"--pin {args.pin}: this process may run on CPUs {allowed} only")
    for name in ("er_steps", "epochs"):
        if getattr(args, name) < 1:
            raise BenchmarkError(f"--{name.replace('_', '-')} must be at least 1")
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})
    import numba
    from threadpoolctl import threadpool_limits

    import torobo.pvrnn.fast  # noqa: F401  (loads the BLAS numba calls, so the limit reaches it)

    numba.set_num_threads(1)
    load = os.getloadavg()
    with threadpool_limits(1):
        series = {
            "er_step_s_vs_window": _er(args, [(w, 30) for w in WINDOWS], WINDOWS),
            "er_step_s_vs_iterations": _er(args, [(30, k) for k in ITERATIONS], ITERATIONS),
            "train_epoch_s_vs_layer_scale": _epochs(args, [(s, 10) for s in SCALES], SCALES),
            "train_epoch_s_vs_sequences": _epochs(args, [(1.0, n) for n in SEQUENCES], SEQUENCES),
        }
    for name, s in series.items():
        s["fit_power"] = _power_fit(s["x"], s["median_s"])
        degree = 2 if name == "train_epoch_s_vs_layer_scale" else 1
        s["fit_polynomial_s"] = _polynomial_fit(s["x"], s["median_s"], degree)
    if args.plot:
        _plot(series, args.plot)
    return {
        "engine": "fast",
        "dtype": "float32",
        "threads": 1,
        "pinned_cpu": args.pin,
        "load_average": {"start": load, "end": os.getloadavg()},
        "series": series,
    }


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _er(args, points, xs) -> dict:
    from torobo.pvrnn import dataset
    from torobo.pvrnn.checkpoint import PvrnnModel
    from torobo.pvrnn.config import paper_config
    from torobo.pvrnn.params import init_params
    from torobo.pvrnn.regression import ErrorRegression, RegressionSettings
    from torobo.pvrnn.spec import paper_spec

    spec, cfg = paper_spec(), paper_config()
    observed = dataset.generate(spec, sequences=1, cycles=30, seed=0).sequence(0)
    model = PvrnnModel(cfg, init_params(cfg, 0, np.float64), spec.to_dict())
    medians = []
    for window, iterations in points:
        er = ErrorRegression(model, RegressionSettings(window=window, iterations=iterations))
        for x in observed[:window]:
            er.step(x)
        steps = observed[window : window + args.er_steps]
        medians.append(float(np.median([_timed(lambda er=er, x=x: er.step(x)) for x in steps])))
    return {"x": list(xs), "median_s": medians}


def _epochs(args, points, xs) -> dict:
    from dataclasses import replace

    from torobo.pvrnn import dataset
    from torobo.pvrnn.config import paper_config
    from torobo.pvrnn.spec import paper_spec
    from torobo.pvrnn.training import Trainer, TrainSettings

    spec, paper = paper_spec(), paper_config()
    medians = []
    for scale, sequences in points:
        layers = tuple(
            replace(la, d=max(1, round(la.d * scale)), z=max(1, round(la.z * scale)))
            for la in paper.layers
        )
        cfg = replace(paper, layers=layers)
        data = dataset.generate(spec, sequences=sequences, cycles=200, seed=0)
        trainer = Trainer(cfg, data, TrainSettings(seed=0))
        trainer.run_epoch()  # warm-up
        medians.append(float(np.median([_timed(trainer.run_epoch) for _ in range(args.epochs)])))
    return {"x": list(xs), "median_s": medians}


def _power_fit(x, t) -> dict:
    """t = a x^k by least squares on log t against log x."""
    k, log_a = np.polyfit(np.log(x), np.log(t), 1)
    return {"exponent": float(k), "a_s": float(np.exp(log_a))}


def _polynomial_fit(x, t, degree: int) -> list[float]:
    """Coefficients c_0, c_1[, c_2] [s] of t = c_0 + c_1 x (+ c_2 x^2), least squares: a cost
    per unit of work above a fixed one (steps, sequences), or per d^2 (layer sizes)."""
    return [float(c) for c in np.polyfit(x, t, degree)[::-1]]


def _plot(series: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {
        "er_step_s_vs_window": ("window [steps] (30 iterations)", "error-regression step [ms]"),
        "er_step_s_vs_iterations": ("iterations (window 30)", "error-regression step [ms]"),
        "train_epoch_s_vs_layer_scale": ("layer sizes / paper's (10 sequences)", "epoch [ms]"),
        "train_epoch_s_vs_sequences": ("sequences of 4000 steps (paper's sizes)", "epoch [ms]"),
    }
    fig, axes = plt.subplots(2, 2, figsize=(9, 7))
    for ax, (name, s) in zip(axes.flat, series.items(), strict=True):
        x, t = np.array(s["x"], float), 1e3 * np.array(s["median_s"])
        fit = s["fit_power"]
        grid = np.geomspace(x.min(), x.max(), 50)
        ax.loglog(x, t, "o", label="measured (median)")
        power = 1e3 * fit["a_s"] * grid ** fit["exponent"]
        ax.loglog(grid, power, ":", label=f"power fit ~ x^{fit['exponent']:.2f}")
        poly = s["fit_polynomial_s"]
        terms = " + ".join(f"{1e3 * c:.3g}" + ("", " x", " x^2")[i] for i, c in enumerate(poly))
        ax.loglog(grid, 1e3 * np.polynomial.polynomial.polyval(grid, poly), "-", label=terms)
        ax.set_xticks(x, [f"{v:g}" for v in x])
        ax.minorticks_off()
        ax.set_xlabel(labels[name][0])
        ax.set_ylabel(labels[name][1])
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle("PV-RNN fast path, float32, one thread")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
