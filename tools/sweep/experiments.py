"""The paper's Experiments 1 and 2: their grids of sessions, run as predefined sweeps, and the
statistics and figures of any sweep of sessions, grouped by any of its parameters.

Experiment 1: every model x w^i in {0.01, 0.05, 0.1} x one session of 10 trained attempts.
Experiment 2: w^i = 0.01, every model x {trained, untrained} x one session of 10 attempts.
With K replicates (`--seeds K`), every cell has K sessions on K seeds.

An experiment's sessions are those of `grid`, each with the seed of its model and replicate
(base seed + the condition's seed offset) and recorded in `sessions/<model>_w<w>_<condition>`
(`_r<n>` for replicate n of `--seeds K`), as before they ran as a sweep: the same attempts,
seed for seed, in the same order.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.session import SessionSettings, load_session_model, session_key
from torobo.tools.interaction.statistics import FACTORS, summarize
from torobo.tools.sweep.errors import SweepError
from torobo.tools.sweep.runner import SweepReport, backend, run_sweep
from torobo.tools.sweep.sessions import session_task, settings_of
from torobo.tools.sweep.tasks import Task

SUMMARY = "summary.json"


@dataclass(frozen=True)
class Condition:
    """One cell of an experiment's grid: a model, a meta-prior w^i and a transition condition.

    Args:
        model: checkpoint path; model_name: its name in the tables.
        seed_offset: the session's seed is the base seed + this: the model's index for the
            first replicate, + the number of models for each further one, so that a model's
            conditions of one replicate share a seed (they differ in the condition only, not
            in the noise) and every replicate of a model has its own.
        replicate: 0, 1, ...: which of the cell's sessions (its folder's suffix `_r<n>`);
            None where the cell has one session.
    """

    model: str
    model_name: str
    seed_offset: int
    w: float
    condition: str
    replicate: int | None = None

    @property
    def key(self) -> str:
        key = session_key(self.model_name, self.w, self.condition)
        return key if self.replicate is None else f"{key}_r{self.replicate}"


def grid(
    experiment: int, models: dict[str, str], ws: tuple[float, ...] | None = None, seeds: int = 1
) -> list[Condition]:
    """The sessions of Experiment 1 or 2 for `models` (name: checkpoint), `seeds` sessions per
    model and level (replicate by replicate; `--seeds 1` gives the sessions, names and seeds
    of an unreplicated run).

    Raises:
        InteractionError: an unknown experiment, repeated w^i values, several for
            Experiment 2 (it compares trained and untrained at one w^i), or fewer than one
            seed.
    """
    if seeds < 1:
        raise InteractionError(f"--seeds {seeds}: at least 1 session per model and condition")
    if ws is not None and len(set(ws)) != len(ws):
        raise InteractionError(f"--w {list(ws)}: each value once")
    if experiment == 1:
        cells = [(w, "trained") for w in ws or (0.01, 0.05, 0.1)]
    elif experiment == 2:
        if ws is not None and len(ws) != 1:
            raise InteractionError(f"experiment 2 runs at one w^i, got {list(ws)}")
        cells = [((ws or (0.01,))[0], c) for c in ("trained", "untrained")]
    else:
        raise InteractionError(f"experiment {experiment}: the paper has experiments 1 and 2")
    return [
        Condition(path, name, r * len(models) + i, w, c, None if seeds == 1 else r)
        for r in range(seeds)
        for i, (name, path) in enumerate(models.items())
        for w, c in cells
    ]


def model_names(paths: list[str]) -> dict[str, str]:
    """Table names of checkpoints: the run folder's name where those differ, else model1.."""
    names = [Path(p).name if Path(p).is_dir() else Path(p).stem for p in paths]
    if len(set(names)) != len(names):
        names = [f"model{i}" for i in range(1, len(paths) + 1)]
    if len(set(paths)) != len(paths):
        raise InteractionError(f"a model is given twice: {paths}")
    return dict(zip(names, paths, strict=True))


def experiment_tasks(conditions: list[Condition], base: SessionSettings) -> list[Task]:
    """The sessions of an experiment's grid on the settings `base`: each on the seed
    base.seed + its condition's seed offset."""
    return [
        session_task(
            replace(
                base,
                model=c.model,
                w=c.w,
                condition=c.condition,
                seed=base.seed + c.seed_offset,
            ),
            c.model_name,
            c.key,
        )
        for c in conditions
    ]


def check_sessions(tasks: list[Task]) -> None:
    """Every model and robot setting of the sessions loads, before the first one runs.

    Raises:
        InteractionError, ConfigError: a model or setting that cannot be used.
    """
    seen = set()
    for t in tasks:
        settings = settings_of(t.params)
        what = (settings.model, settings.robot, json.dumps(settings.overrides, sort_keys=True))
        if what not in seen:
            seen.add(what)
            load_session_model(settings.model, settings.robot_config())


def run_experiment(
    experiment: int,
    conditions: list[Condition],
    base: SessionSettings,
    out: str | Path,
    extra_hooks: Callable[[Task, object, object], list] | None = None,
    fatal: tuple[type[Exception], ...] = (),
    quiet: bool = False,
    **where,
) -> tuple[dict, SweepReport]:
    """Run Experiment `experiment`'s sessions as a sweep into `out` (skipping those done by
    an earlier run there), then write its summary and figures (`finish_sessions`).
    `extra_hooks(task, robot, experimenter)` may add loop hooks to a session (in this
    process: `serial=True`), whose errors of the types `fatal` end the sweep; `quiet`: no
    progress bar; `where` is `backend`'s (serial, address, workers)."""
    tasks = experiment_tasks(conditions, base)
    check_sessions(tasks)
    out = Path(out)
    with backend(out, extra_hooks=extra_hooks, **where) as b:
        report = run_sweep(tasks, out, "attempts", b, describe=brief, fatal=fatal, quiet=quiet)
    factor, title = FACTORS[experiment], f"Experiment {experiment}"
    summary = finish_sessions(out, report.rows, factor, title, f"experiment{experiment}.png")
    return {"experiment": experiment, **summary}, report


def finish_sessions(out: Path, rows: list[dict], factor: str, title: str, figure: str) -> dict:
    """The summary of a sweep's attempts grouped by `factor` (`summary.json`) and its
    figures: the measures per level (`figure`, titled `title`), their means with 95 %
    intervals over sessions (`intervals.png`, only when every model has two sessions or more
    per level) and one transition per level over time (`time_development.png`); the
    summary's `figures` are the paths of those written (none without an attempt that made a
    transition).

    Raises:
        SweepError: `factor` is not a column of the table.
    """
    if rows and factor not in rows[0]:
        params = [k for k in rows[0] if k not in ("key", "session", "status")]
        raise SweepError(f"--by {factor}: not a parameter of the sweep; use one of {params}")
    summary = summarize(rows, factor)
    written = []
    if rows:
        from torobo.tools.interaction.figures import (  # matplotlib
            comparison,
            intervals,
            time_development,
        )

        if comparison(rows, factor, out / figure, title, summary["tests"]):
            written.append(out / figure)
        if intervals(summary, out / "intervals.png", title):
            written.append(out / "intervals.png")
        duration = max(int(r["duration"]) for r in rows)
        development = out / "time_development.png"
        if time_development(out / "sessions", rows, factor, development, duration):
            written.append(development)
    summary["figures"] = [str(p) for p in written]
    (out / SUMMARY).write_text(json.dumps(summary, indent=2))
    return summary


def brief(rows: list[dict]) -> str:
    """A session's attempts in a few words: successes and mean excess torque."""
    made = [r for r in rows if r["transition"]]
    ok = sum(bool(r["success"]) for r in made)
    tau = np.mean([r["excess_torque"] for r in made]) if made else float("nan")
    return f"{ok}/{len(made)} transitions succeeded, mean excess torque {tau:.2f} N m"
