"""Timing helpers shared by the benchmarks: repeated measurement and robust statistics."""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from torobo.tools.bench.errors import BenchmarkError


def repeat(fn: Callable[[], object], n: int, warmup: int = 1) -> np.ndarray:
    """Call `fn` `warmup` times untimed, then `n` times; return each call's duration in s."""
    for _ in range(warmup):
        fn()
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out


def machine() -> dict[str, object]:
    """What the numbers were measured on."""
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
    }


def write_json(result: dict, path: str | Path | None) -> str:
    """Serialize a benchmark result; write it to `path` when given. Returns the JSON text."""
    text = json.dumps(result, indent=2, sort_keys=False)
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")
    return text


def add_pin_argument(parser: argparse.ArgumentParser) -> None:
    """`--pin CPU`: the measuring processes on one CPU."""
    parser.add_argument(
        "--pin",
        type=int,
        default=None,
        metavar="CPU",
        help="run every measuring process on this one CPU (default: not pinned)",
    )


def allowed_cpus(pin: int | None) -> list[int]:
    """The CPUs this process may run on; `pin` must be one of them.

    Raises:
        BenchmarkError: `pin` is not one of them.
    """
    allowed = sorted(os.sched_getaffinity(0))
    if pin is not None and pin not in allowed:
        raise BenchmarkError(f"--pin {pin}: this process may run on CPUs {allowed} only")
    return allowed


def single_thread(pin: int | None) -> None:
    """One thread everywhere (and one CPU when pinned), in a measuring process before it
    runs anything: numba's and every loaded BLAS's threads through threadpoolctl (numpy is
    loaded by then, so an OMP_NUM_THREADS set now would not reach its OpenBLAS), torch's,
    where a reference loads it later, through OMP_NUM_THREADS."""
    if pin is not None:
        os.sched_setaffinity(0, {pin})
    os.environ["OMP_NUM_THREADS"] = "1"
    import numba
    from threadpoolctl import threadpool_limits

    import torobo.pvrnn.fast  # noqa: F401  (loads the BLAS numba calls, so the limit reaches it)

    numba.set_num_threads(1)
    threadpool_limits(1)
