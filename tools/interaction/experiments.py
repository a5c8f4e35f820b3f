"""The paper's Experiments 1 and 2 as grids of sessions: running them, the per-attempt table,
and the summary with its tests (`statistics.py`) and the figures (`figures.py`) beside it.

Experiment 1: every model x w^i in {0.01, 0.05, 0.1} x one session of 10 trained attempts.
Experiment 2: w^i = 0.01, every model x {trained, untrained} x one session of 10 attempts.
"""

from __future__ import annotations

import csv
import datetime
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.metrics import measure
from torobo.tools.interaction.session import (
    SessionSettings,
    load_session_model,
    run_session,
    session_key,
)
from torobo.tools.interaction.statistics import summarize


@dataclass(frozen=True)
class Condition:
    """One cell of an experiment's grid: a model, a meta-prior w^i and a transition condition.

    Args:
        model: checkpoint path; model_name: its name in the tables.
        model_index: 0, 1, ...: a model's sessions share its seed (base seed + index), so that
            its conditions differ in the condition only, not in the noise.
    """

    model: str
    model_name: str
    model_index: int
    w: float
    condition: str

    @property
    def key(self) -> str:
        return session_key(self.model_name, self.w, self.condition)


def grid(
    experiment: int, models: dict[str, str], ws: tuple[float, ...] | None = None
) -> list[Condition]:
    """The sessions of Experiment 1 or 2 for `models` (name: checkpoint).

    Raises:
        InteractionError: an unknown experiment, repeated w^i values, or several for
            Experiment 2 (it compares trained and untrained at one w^i).
    """
    if ws is not None and len(set(ws)) != len(ws):
        raise InteractionError(f"--w {list(ws)}: each value once")
    named = list(enumerate(models.items()))
    if experiment == 1:
        ws = ws or (0.01, 0.05, 0.1)
        return [Condition(p, n, i, w, "trained") for i, (n, p) in named for w in ws]
    if experiment == 2:
        if ws is not None and len(ws) != 1:
            raise InteractionError(f"experiment 2 runs at one w^i, got {list(ws)}")
        w = (ws or (0.01,))[0]
        return [Condition(p, n, i, w, c) for i, (n, p) in named for c in ("trained", "untrained")]
    raise InteractionError(f"experiment {experiment}: the paper has experiments 1 and 2")


def model_names(paths: list[str]) -> dict[str, str]:
    """Table names of checkpoints: the run folder's name where those differ, else model1.."""
    names = [Path(p).name if Path(p).is_dir() else Path(p).stem for p in paths]
    if len(set(names)) != len(names):
        names = [f"model{i}" for i in range(1, len(paths) + 1)]
    if len(set(paths)) != len(paths):
        raise InteractionError(f"a model is given twice: {paths}")
    return dict(zip(names, paths, strict=True))


def run_experiment(
    experiment: int,
    conditions: list[Condition],
    base: SessionSettings,
    out: str | Path,
    progress: Callable[[str], None] = print,
    extra_hooks: Callable[[int, object, object], list] | None = None,
    loop_progress: Callable[[int], Callable | None] | None = None,
) -> dict:
    """Run every session, measure the attempts and write attempts.csv (after every session,
    so that an interrupted experiment keeps what it measured), then summary.json (means,
    standard deviations, tests) and the figures into `out`. A model's sessions all use the
    seed base.seed + its index. `extra_hooks(index, robot, experimenter)` may add loop hooks
    to session `index`; `loop_progress(index)` may give its loop's progress callback. Every
    model is checked before the first session runs."""
    out = Path(out)
    config = base.robot_config()
    for model in dict.fromkeys(c.model for c in conditions):
        load_session_model(model, config)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    t0 = time.perf_counter()
    for i, c in enumerate(conditions):
        seed = base.seed + c.model_index
        settings = replace(base, model=c.model, w=c.w, condition=c.condition, seed=seed)
        progress(f"[{i + 1}/{len(conditions)}] {c.key} (seed {settings.seed}) ...")
        hooks = (lambda r, e, i=i: extra_hooks(i, r, e)) if extra_hooks else None
        result = run_session(
            settings,
            out / "sessions" / c.key,
            progress=loop_progress(i) if loop_progress else None,
            extra_hooks=hooks,
        )
        if result.run.status != "completed":
            progress(f"  session ended early: {result.run.status}: {result.run.reason}")
        done = [
            {"model": c.model_name, "w": c.w, "condition": c.condition, **m.as_row()}
            for m in measure(result.folder, result.attempts, result.spec, base.schedule.duration)
        ]
        rows += done
        write_csv(rows, out / "attempts.csv")
        progress(f"  {_brief(done)}; {time.perf_counter() - t0:.0f} s so far")
    summary = summarize(experiment, rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    from torobo.tools.interaction.figures import comparison, time_development  # matplotlib

    comparison(experiment, rows, out / f"experiment{experiment}.png", summary["tests"])
    time_development(out / "sessions", rows, out / "time_development.png", base.schedule.duration)
    return summary


def stamped(name: str) -> Path:
    """A new output folder `out/<name>-<date>-<time>` (runs never overwrite each other)."""
    return Path("out") / f"{name}-{datetime.datetime.now():%Y%m%d-%H%M%S}"


def _brief(rows: list[dict]) -> str:
    made = [r for r in rows if r["transition"]]
    ok = sum(bool(r["success"]) for r in made)
    tau = np.mean([r["excess_torque"] for r in made]) if made else float("nan")
    return f"{ok}/{len(made)} transitions succeeded, mean excess torque {tau:.2f} N m"


def write_csv(rows: list[dict], path: Path) -> None:
    if not rows:
        path.write_text("")
        return
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
