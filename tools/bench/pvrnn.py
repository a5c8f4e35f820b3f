"""PV-RNN: training epoch and error-regression step, fast path and reference side by side.

Training: one epoch as LibPvrnn counts it (forward and backward over all 10 x 4000 steps of
the paper's data, one Adam update), paper network. Error regression: one observation of the
paper network (window x iterations, batch 1) in its steady state (window full).

Each engine runs in its own child process (spawned: its imports, compiled code and memory
are its own; the fast engine's never loads torch), and the parent alternates them
measurement by measurement, so each pair sees the same machine and their ratio holds on a
noisy one. The first call of each kind (compiling or loading the kernels, filling caches) is
reported apart as warm-up. One thread unless stated (numba, BLAS and torch); with `--pin`
both children run on that one CPU (the two-thread epoch on every CPU this process may use).
Peak memory is measured in a fresh child per engine training two epochs, for the planner's
work (fast error regression, 30 x 30) alone, and for the two whole commands the goals name:
`torobo train` (two epochs of the paper's data) and `torobo run --planner pvrnn` (10 s).
`goals` sets each goal beside what this run measured, met or by how much it was missed.
LibPvrnn's and the published figures are printed as reference values measured elsewhere,
never divided by: only what this run timed forms a ratio.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from torobo.controllers.runtime.statistics import summarize_durations
from torobo.tools.bench.errors import BenchmarkError
from torobo.tools.bench.timing import add_pin_argument, allowed_cpus, repeat, single_thread

REFERENCE_VALUES = {
    "source": "measured elsewhere, not in this run: the project's reference facts",
    "libpvrnn_same_machine_kind": {
        "what": "LibPvrnn (C++/Eigen, g++ -O3, one core) built on this 2-core machine kind",
        "train_epoch_median_s": 0.31,
        "train_epoch_best_s": 0.27,
        "er_step_30x30_median_s": 3.4e-3,
        "er_step_15x15_median_s": 0.87e-3,
    },
    "published": {
        "what": "a C++ PV-RNN library's README: 16-DoF Torobo on an i7-8700K",
        "er_step_s": [0.090, 0.093],
        "train_epoch_48x200_s": 0.031,
    },
}
GOALS = {  # one thread, float32, the paper network, this 2-core machine kind, idle
    "train_epoch_s": 0.065,
    "er_step_30x30_s": 1.5e-3,
    "er_step_15x15_s": 0.45e-3,
    "two_threads_over_one_thread": 0.6,
    "train_command_peak_rss_mib": 250.0,
    "run_planner_pvrnn_command_peak_rss_mib": 200.0,
}
"""The speed and memory goals this bench is read against (`goals` in its JSON)."""
ER_VARIANTS = {  # name: (engine, dtype)
    "fast_float32": ("fast", "float32"),
    "fast_float64": ("fast", "float64"),
    "reference_float64": ("reference", "float64"),
}
ENGINES = ("fast", "reference")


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
    add_pin_argument(p)


def run(args: argparse.Namespace) -> dict:
    allowed = allowed_cpus(args.pin)
    _, data, cfg = _paper()
    load = os.getloadavg()
    dtypes = args.dtypes.split(",")
    settings = [tuple(int(v) for v in s.split(":")) for s in args.er.split(",")]
    with _Child("fast", args) as fast, _Child("reference", args) as ref:
        children = {"fast": fast, "reference": ref}
        training = {d: _paired_training(children, d, args.epochs) for d in dtypes}
        regression = {f"{w}x{k}": _paired_regression(children, w, k, args) for w, k in settings}
        two = fast.call("train", "float32", 2, args.epochs, allowed)
        fast_imports_torch = fast.call("torch_imported")
    memory = {}
    if not args.skip_memory:
        memory = {e: _fresh("train_memory", e, args.pin) for e in ENGINES}
        memory["planner_fast_float32_er_30x30"] = _fresh("planner_memory", "fast", args.pin)
        memory.update(_command_peaks(data, args.pin))
    measured = {
        "train_epoch_s": training.get("float32", {}).get("fast", {}).get("median_s"),
        "er_step_30x30_s": regression.get("30x30", {}).get("fast_float32", {}).get("median_s"),
        "er_step_15x15_s": regression.get("15x15", {}).get("fast_float32", {}).get("median_s"),
        "train_command_peak_rss_mib": memory.get("train_command_peak_rss_mib"),
        "run_planner_pvrnn_command_peak_rss_mib": memory.get(
            "run_planner_pvrnn_command_peak_rss_mib"
        ),
    }
    if measured["train_epoch_s"] is not None:
        measured["two_threads_over_one_thread"] = (
            two["times"]["median_s"] / measured["train_epoch_s"]
        )
    return {
        "network": cfg.architecture(),
        "data": {"sequences": data.n_sequences, "steps": data.n_steps},
        "threads": 1,
        "pinned_cpu": args.pin,
        "load_average": {"start": load, "end": os.getloadavg()},
        "train_epoch": training,
        "train_epoch_fast_float32_two_threads": two["times"],
        "train_epoch_fast_float32_two_threads_warmup_s": two["warmup_s"],
        "train_peak_memory": memory,
        "er_step": regression,
        "reference_values": REFERENCE_VALUES,
        "libpvrnn_same_machine": REFERENCE_VALUES["libpvrnn_same_machine_kind"],
        "vs_libpvrnn": "not measured: LibPvrnn was not timed in this run (see reference_values)",
        "fast_engine_imported_torch": fast_imports_torch,
        "goals": goals(measured),
    }


def goals(measured: dict) -> dict:
    """Each goal of `GOALS` with this run's figure: `met`, and `missed_by` (measured / goal -
    1, a fraction) when not; a goal this run did not measure says so."""
    out = {}
    for name, goal in GOALS.items():
        value = measured.get(name)
        if value is None:
            out[name] = {"goal": goal, "measured": "not measured in this run"}
            continue
        met = value <= goal
        out[name] = {"goal": goal, "measured": value, "met": met}
        if not met:
            out[name]["missed_by"] = value / goal - 1.0
    return out


def _command_peaks(data, pin: int | None) -> dict:
    """Peak RSS [MiB] of the whole commands `torobo train` (two epochs of `data`) and
    `torobo run --planner pvrnn` (10 s of the default robot), each a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        path = data.save(Path(tmp) / "data.npz")
        train = ["train", str(path), "--epochs", "2", "--out", f"{tmp}/train", "--quiet"]
        run = ["run", "--planner", "pvrnn", "--duration", "10", "--out", f"{tmp}/run"]
        return {
            "train_command_peak_rss_mib": _peak_rss_mib(train, pin),
            "run_planner_pvrnn_command_peak_rss_mib": _peak_rss_mib([*run, "--quiet"], pin),
        }


def _peak_rss_mib(argv: list[str], pin: int | None) -> float:
    """Run `torobo ARGV` in a fresh interpreter (on CPU `pin`, if given) and return its peak
    RSS, the VmHWM the child reads of itself as it exits (the kernel's accounting of a
    finished child starts from the parent's peak: a child made by fork or vfork inherits it)."""
    with tempfile.TemporaryDirectory() as tmp:
        hwm = Path(tmp) / "hwm"
        code = (
            "import atexit, os\n"
            f"def _hwm():\n    open({str(hwm)!r}, 'w').write(open('/proc/self/status').read())\n"
            "atexit.register(_hwm)\n"
            + (f"os.sched_setaffinity(0, {{{pin}}})\n" if pin is not None else "")
            + f"from torobo.tools.cli import main\nraise SystemExit(main({argv!r}))\n"
        )
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if done.returncode != 0:
            tail = done.stderr.strip()[-500:]
            raise BenchmarkError(f"torobo {' '.join(argv)} failed: {tail}")
        return _status_kib("VmHWM", hwm) / 1024


def _paired_training(children: dict, dtype: str, epochs: int) -> dict:
    """Epochs of both engines, alternating; warm-up (the first epoch) apart."""
    out: dict = {"warmup_s": {}}
    for name, child in children.items():
        out["warmup_s"][name] = child.call("train_setup", dtype)
    times: dict[str, list[float]] = {name: [] for name in children}
    for _ in range(epochs):
        for name, child in children.items():
            times[name].append(child.call("train_epoch", dtype))
    f, r = np.array(times["fast"]), np.array(times["reference"])
    out.update(
        fast=summarize_durations(f),
        reference=summarize_durations(r),
        speedup_reference_over_fast=_ratios(r / f),
    )
    return out


def _paired_regression(children: dict, window: int, iterations: int, args) -> dict:
    """Steady-state steps of every variant, alternating step by step; the reference only for
    the first `reference_er_steps`. Warm-up: the first step (compiling) and filling the window."""
    warmup = {}
    for name, (engine, dtype) in ER_VARIANTS.items():
        warmup[name] = children[engine].call("er_setup", name, dtype, window, iterations)
    times: dict[str, list[float]] = {name: [] for name in ER_VARIANTS}
    for k in range(args.er_steps):
        for name, (engine, _) in ER_VARIANTS.items():
            if engine == "reference" and k >= args.reference_er_steps:
                continue
            times[name].append(children[engine].call("er_step", name, window + k))
    out: dict = {name: summarize_durations(t) for name, t in times.items()}
    out["warmup_s"] = warmup
    n_ref = len(times["reference_float64"])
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


class _Child:
    """One engine's measuring process: it takes calls over a pipe and answers each with the
    seconds it measured (or a dict)."""

    def __init__(self, engine: str, args: argparse.Namespace) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.conn, theirs = ctx.Pipe()
        self.proc = ctx.Process(
            target=_serve, args=(theirs, engine, args.model, args.pin), daemon=True
        )

    def __enter__(self) -> _Child:
        self.proc.start()
        return self

    def __exit__(self, *exc) -> None:
        self.conn.send(None)
        self.proc.join(timeout=30)

    def call(self, *request):
        self.conn.send(request)
        ok, value = self.conn.recv()
        if not ok:
            raise RuntimeError(f"benchmark child failed: {value}")
        return value


def _paper():
    from torobo.pvrnn import dataset
    from torobo.pvrnn.config import paper_config
    from torobo.pvrnn.spec import paper_spec

    spec = paper_spec()
    return spec, dataset.generate(spec, sequences=10, cycles=200, seed=0), paper_config()


def _model(path: str | None, spec, cfg):
    from torobo.pvrnn.checkpoint import PvrnnModel, load_model
    from torobo.pvrnn.params import init_params

    if path:
        return load_model(path)
    return PvrnnModel(cfg, init_params(cfg, 0, np.float64), spec.to_dict())


def _serve(conn, engine: str, model_path: str | None, pin: int | None) -> None:
    single_thread(pin)
    import sys

    from torobo.pvrnn.regression import ErrorRegression, RegressionSettings
    from torobo.pvrnn.training import Trainer, TrainSettings

    spec, data, cfg = _paper()
    model = _model(model_path, spec, cfg)
    observed = data.sequence(0)
    trainers: dict = {}
    ers: dict = {}

    def timed(fn) -> float:
        return float(repeat(fn, 1, warmup=0)[0])

    def train_setup(dtype: str, threads: int = 1) -> float:
        trainers[dtype, threads] = Trainer(
            cfg, data, TrainSettings(seed=0, dtype=dtype, engine=engine, threads=threads)
        )
        return timed(trainers[dtype, threads].run_epoch)

    def train(dtype: str, threads: int, epochs: int, cpus: list[int]) -> dict:
        """`threads` threads on `cpus` (not pinned to one: two threads need two cores)."""
        pinned = os.sched_getaffinity(0)
        os.sched_setaffinity(0, cpus)
        try:
            warmup = train_setup(dtype, threads)
            times = repeat(trainers[dtype, threads].run_epoch, epochs, warmup=0)
        finally:
            os.sched_setaffinity(0, pinned)
        return {"warmup_s": warmup, "times": summarize_durations(times)}

    def er_setup(name: str, dtype: str, window: int, iterations: int) -> dict:
        settings = RegressionSettings(
            window=window, iterations=iterations, seed=0, engine=engine, dtype=dtype
        )
        er = ers[name] = ErrorRegression(model, settings)
        first = timed(lambda: er.step(observed[0]))
        fill = timed(lambda: [er.step(x) for x in observed[1:window]])
        return {"first_step_s": first, "filling_window_s": fill}

    calls: dict[str, Callable[..., object]] = {
        "train_setup": train_setup,
        "train_epoch": lambda dtype: timed(trainers[dtype, 1].run_epoch),
        "train": train,
        "er_setup": er_setup,
        "er_step": lambda name, k: timed(lambda: ers[name].step(observed[k])),
        "torch_imported": lambda: "torch" in sys.modules,
    }
    while (request := conn.recv()) is not None:
        try:
            conn.send((True, calls[request[0]](*request[1:])))
        except Exception as exc:  # reported to the parent, which raises it
            conn.send((False, f"{type(exc).__name__}: {exc}"))


def _fresh(task: str, engine: str, pin: int | None) -> dict:
    """Run `task` in a fresh spawned process (nothing else loaded) and return its result."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        return pool.apply(_task, (task, engine, pin))


def _task(task: str, engine: str, pin: int | None) -> dict:
    single_thread(pin)
    import sys

    from torobo.pvrnn.regression import ErrorRegression, RegressionSettings
    from torobo.pvrnn.training import Trainer, TrainSettings

    spec, data, cfg = _paper()
    before = _status_kib("VmRSS")
    if task == "train_memory":
        trainer = Trainer(cfg, data, TrainSettings(seed=0, engine=engine))
        trainer.run_epoch()
        trainer.run_epoch()
    else:  # the planner's work: 30 x 30 error regression along a sequence
        er = ErrorRegression(_model(None, spec, cfg), RegressionSettings(engine=engine))
        for x in data.sequence(0)[:40]:
            er.step(x)
    peak = _status_kib("VmHWM")
    return {
        "peak_rss_mib": peak / 1024,
        "rss_before_training_mib": before / 1024,
        "training_mib": (peak - before) / 1024,
        "torch_imported": "torch" in sys.modules,
    }


def _status_kib(field: str, path: str | Path = "/proc/self/status") -> float:
    with open(path) as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return float(line.split()[1])
    return float("nan")
