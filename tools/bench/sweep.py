"""Wall time of a sweep of sessions, one by one in this process vs on a local Ray.

The same sweep (the bundled default model, w^i x condition x seeds, a short schedule) runs
`--repeats` times each way, alternating serial and Ray so that both see the same load, each
into a fresh folder (nothing skipped). Reported: every run's wall time [s], the medians, the
ratio of the medians (serial / Ray), the load average before and after, and whether every run
gave the same attempts table. A Ray run includes starting and stopping the local Ray and its
workers' imports, as `torobo sweep` pays them; the serial runs share this process's imports.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from torobo.configs import DEFAULT_MODEL
from torobo.tools.bench.errors import BenchmarkError
from torobo.tools.sweep.experiments import model_names
from torobo.tools.sweep.runner import backend, run_sweep
from torobo.tools.sweep.spec import SessionGrid, session_tasks


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=int, default=3, help="seeds per w^i and condition (3: 12)")
    p.add_argument("--steps", type=int, default=120, help="planner steps per session (120)")
    p.add_argument("--repeats", type=int, default=3, help="runs each way (3)")
    p.add_argument("--workers", type=int, default=None, help="Ray's CPUs (this machine's)")


def run(args: argparse.Namespace) -> dict:
    if args.seeds < 1 or args.repeats < 1 or args.steps < 50:
        raise BenchmarkError("--seeds and --repeats must be >= 1, --steps >= 50")
    grid = SessionGrid.model_validate(
        {
            "models": model_names([str(DEFAULT_MODEL)]),
            "w": [0.01, 0.1],
            "condition": ["trained", "untrained"],
            "seed": list(range(args.seeds)),
            "first": 20,
            "every": 31,
            "duration": 30,
            "steps": args.steps,
        }
    )
    tasks = session_tasks(grid, None, Path.cwd())
    seconds: dict[str, list[float]] = {"serial": [], "ray": []}
    tables, workers = [], 1
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            for way in ("serial", "ray"):
                out = Path(tmp) / f"{way}{i}"
                t0 = time.perf_counter()
                with backend(out, serial=way == "serial", workers=args.workers) as b:
                    run_sweep(tasks, out, "attempts", b)
                    workers = max(workers, b.workers)
                seconds[way].append(time.perf_counter() - t0)
                tables.append((out / "attempts.csv").read_bytes())
    median = {k: float(np.median(v)) for k, v in seconds.items()}
    return {
        "sessions": len(tasks),
        "steps": args.steps,
        "ray_workers": workers,
        "seconds": seconds,
        "median_s": median,
        "serial_over_ray": median["serial"] / median["ray"],
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "same_table": all(t == tables[0] for t in tables),
    }
