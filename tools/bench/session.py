"""One whole interaction session: wall time, real-time factor, the tick's time by part.

The default session of the studies (the bundled model 1, w^i 0.01, trained transitions,
2200 planner steps, seed 0, compact recording, the person-like experimenter), lockstep, in a
fresh process per run (on one CPU with `--pin`), once with the fast path and once with the
straightforward implementation (`SessionSettings.fast`: the per-tick Python of the robot, the
experimenter, the estimator and the reference; the planner runs on the PV-RNN's compiled
kernels in both, its torch reference is `torobo bench pvrnn`'s), side by side in each repeat.

Per run: wall time, real-time factor (robot time / wall time), the control tick without the
planner step (median, p99: the loop's own timing), the planner step (both regressions of the
proposal), peak RSS of the process. The tick's time by part comes from a second, instrumented
session of `--parts-steps` steps per implementation: every part's calls are timed (a part's
own time, without the parts it calls), `other` is the loop's own code; the instrumentation's
cost is `instrumentation_us` (its mean tick minus the plain run's). Each run first runs a
session of a few steps untimed, so that numba's compilation or cache load is not timed.

Goals (the studies issue): a whole session at >= 10x real time (20x the stretch) and >= 8x
the straightforward implementation measured in the same run; a planner step <= 2.5 ms; the
control tick without the planner step <= 60 us median. Medians over `--repeat` runs.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import sys
import tempfile
import time
from collections.abc import Callable

import numpy as np

from torobo.configs import DEFAULT_MODEL
from torobo.tools.bench.errors import BenchmarkError
from torobo.tools.bench.timing import add_pin_argument, allowed_cpus, single_thread

IMPLEMENTATIONS = {"fast": True, "reference": False}
PARTS = (
    "physics",
    "experimenter",
    "sensors_and_read",
    "estimator",
    "law_and_reference",
    "recording",
    "hooks",
    "planner_step",
)
"""The tick's parts as the instrumented run times them (`other`: the loop's own code)."""
GOALS = {
    "realtime_factor": 10.0,
    "realtime_factor_stretch": 20.0,
    "speedup_over_reference": 8.0,
    "planner_step_median_s": 2.5e-3,
    "control_tick_median_s": 60e-6,
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", default=str(DEFAULT_MODEL), help="PV-RNN checkpoint")
    parser.add_argument("--steps", type=int, default=2200, help="planner steps per session")
    parser.add_argument(
        "--parts-steps", type=int, default=300, help="planner steps of the instrumented session"
    )
    parser.add_argument("--repeat", type=int, default=3, help="runs per implementation (3)")
    add_pin_argument(parser)


def run(args: argparse.Namespace) -> dict:
    allowed_cpus(args.pin)
    for flag, value, least in (
        ("--steps", args.steps, 2),
        ("--parts-steps", args.parts_steps, 2),
        ("--repeat", args.repeat, 1),
    ):
        if value < least:
            raise BenchmarkError(f"{flag} {value}: must be at least {least}")
    load = os.getloadavg()
    runs: dict[str, list[dict]] = {name: [] for name in IMPLEMENTATIONS}
    for _ in range(args.repeat):  # side by side: load changes hit both alike
        for name, fast in IMPLEMENTATIONS.items():
            runs[name].append(_in_child(_plain_run, args.model, args.steps, fast, args.pin))
    parts = {
        name: _in_child(_parts_run, args.model, args.parts_steps, fast, args.pin)
        for name, fast in IMPLEMENTATIONS.items()
    }
    result = {name: _medians(runs[name]) for name in IMPLEMENTATIONS}
    for name in IMPLEMENTATIONS:
        plain_tick = result[name]["mean_tick_s"]
        parts[name]["instrumentation_us"] = 1e6 * (parts[name].pop("mean_tick_s") - plain_tick)
        result[name]["parts"] = parts[name]
    ratio = result["fast"]["realtime_factor"] / result["reference"]["realtime_factor"]
    goals = _goals(result["fast"], ratio)
    print(table(result, ratio, goals), file=sys.stderr)
    return {
        "session": {
            "model": args.model,
            "w": 0.01,
            "condition": "trained",
            "steps": args.steps,
            "seed": 0,
            "record": "compact",
            "experimenter": "person",
        },
        "repeat": args.repeat,
        "pinned_cpu": args.pin,
        "load_average": {"start": load, "end": os.getloadavg()},
        "runs": runs,
        **result,
        "speedup_over_reference": ratio,
        "goals": goals,
    }


def table(result: dict, ratio: float, goals: dict) -> str:
    """The figures of both implementations side by side, and the goals met or missed."""
    rows = [
        ("wall time [s]", "wall_s", 1.0),
        ("real-time factor", "realtime_factor", 1.0),
        ("control tick median [us]", "control_tick_median_s", 1e6),
        ("control tick p99 [us]", "control_tick_p99_s", 1e6),
        ("planner step median [ms]", "planner_step_median_s", 1e3),
        ("planner step p99 [ms]", "planner_step_p99_s", 1e3),
        ("peak RSS [MiB]", "peak_rss_mib", 1.0),
    ]
    fast, ref = result["fast"], result["reference"]
    lines = [f"{'':34}{'fast':>12}{'reference':>12}{'ratio':>8}"]
    for label, key, scale in rows:
        a, b = fast[key] * scale, ref[key] * scale
        lines.append(f"{label:34}{a:12.4g}{b:12.4g}{b / a if a else float('nan'):8.3g}")
    lines.append("tick by part, mean per tick [us]:")
    for part in (*PARTS, "other", "instrumentation"):
        a, b = fast["parts"][f"{part}_us"], ref["parts"][f"{part}_us"]
        lines.append(f"  {part:32}{a:12.4g}{b:12.4g}")
    lines.append(f"speed-up over the reference (real-time factors): {ratio:.3g}")
    for name, g in goals.items():
        verdict = "met" if g["met"] else f"missed by {g['missed_by_factor']:.3g}x"
        lines.append(f"goal {name}: {g['measured']:.4g} against {g['goal']:g}, {verdict}")
    return "\n".join(lines)


def _settings(model: str, steps: int, fast: bool):
    from torobo.tools.interaction.schedule import Schedule
    from torobo.tools.interaction.session import SessionSettings

    duration = min(100, steps // 2)  # the paper's attempts where they fit
    schedule = Schedule(first=min(200, steps - duration), duration=duration, steps=steps)
    return SessionSettings(model=model, w=0.01, seed=0, schedule=schedule, fast=fast)


def _session(model: str, steps: int, fast: bool, wrap: Callable | None = None):
    from torobo.tools.interaction.session import run_session

    with tempfile.TemporaryDirectory() as tmp:
        return run_session(_settings(model, steps, fast), f"{tmp}/s", instrument=wrap)


def _warm(model: str, fast: bool) -> None:
    """A session of a few steps: numba compiles or loads its kernels here, untimed."""
    _session(model, 4, fast)


def _plain_run(model: str, steps: int, fast: bool) -> dict:
    _warm(model, fast)
    t0 = time.perf_counter()
    result = _session(model, steps, fast)
    wall = time.perf_counter() - t0
    stats = result.run.stats
    if result.run.status != "completed":
        raise BenchmarkError(f"the session ended with {result.run.status}: {result.run.reason}")
    return {
        "wall_s": wall,
        "robot_time_s": stats.sim_time_s,
        "realtime_factor": stats.sim_time_s / wall,
        "ticks": stats.ticks,
        "mean_tick_s": stats.wall_time_s / stats.ticks,
        "control_tick_median_s": stats.control_s["median_s"],
        "control_tick_p99_s": stats.control_s["p99_s"],
        "planner_step_median_s": stats.planner_s["median_s"],
        "planner_step_p99_s": stats.planner_s["p99_s"],
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def _parts_run(model: str, steps: int, fast: bool) -> dict:
    _warm(model, fast)
    clock = PartClock()
    result = _session(model, steps, fast, clock.instrument)
    ticks = result.run.stats.ticks
    out = {f"{p}_us": 1e6 * clock.total[p] / ticks for p in PARTS}
    timed = sum(clock.total.values())
    out["other_us"] = 1e6 * (result.run.stats.wall_time_s - timed) / ticks
    out["mean_tick_s"] = result.run.stats.wall_time_s / ticks
    out["steps"] = steps
    return out


class PartClock:
    """Times calls by part: each wrapped call adds its own time (without the wrapped calls it
    makes) to its part."""

    def __init__(self, now: Callable[[], float] = time.perf_counter) -> None:
        self.total = dict.fromkeys(PARTS, 0.0)
        self._now = now
        self._inner: list[float] = []  # time of wrapped calls inside each open call

    def wrap(self, fn: Callable, part: str) -> Callable:
        if part not in self.total:
            raise BenchmarkError(f"unknown part {part!r}: one of {', '.join(PARTS)}")
        total, inner, now = self.total, self._inner, self._now

        def timed(*args, **kwargs):
            t0 = now()
            inner.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                dt = now() - t0
                nested = inner.pop()
                total[part] += dt - nested
                if inner:
                    inner[-1] += dt

        return timed

    def instrument(self, loop, robot, experimenter) -> None:
        """Wrap the parts of a session's loop, robot and experimenter (before the run)."""
        loop.instrument(self.wrap)
        robot.read = self.wrap(robot.read, "sensors_and_read")
        robot.write = self.wrap(robot.write, "physics")  # less the experimenter's share
        experimenter.instrument(self.wrap)


def _medians(runs: list[dict]) -> dict:
    return {k: float(np.median([r[k] for r in runs])) for k in runs[0]}


def _goals(fast: dict, ratio: float) -> dict:
    def judged(measured: float, goal: float, at_least: bool) -> dict:
        met = measured >= goal if at_least else measured <= goal
        out = {"goal": goal, "measured": measured, "met": bool(met)}
        if not met:
            out["missed_by_factor"] = goal / measured if at_least else measured / goal
        return out

    return {
        "realtime_factor": judged(fast["realtime_factor"], GOALS["realtime_factor"], True),
        "realtime_factor_stretch": judged(
            fast["realtime_factor"], GOALS["realtime_factor_stretch"], True
        ),
        "speedup_over_reference": judged(ratio, GOALS["speedup_over_reference"], True),
        "planner_step_median_s": judged(
            fast["planner_step_median_s"], GOALS["planner_step_median_s"], False
        ),
        "control_tick_median_s": judged(
            fast["control_tick_median_s"], GOALS["control_tick_median_s"], False
        ),
    }


def _in_child(fn: Callable, model: str, steps: int, fast: bool, pin: int | None) -> dict:
    """`fn(model, steps, fast)` in a fresh process (its own peak RSS; on CPU `pin`)."""
    context = multiprocessing.get_context("spawn")
    with context.Pool(1, initializer=single_thread, initargs=(pin,)) as pool:
        return pool.apply(fn, (model, steps, fast))
