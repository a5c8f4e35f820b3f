"""The paper's Experiments 1 and 2 as predefined sweeps, and the statistics and figures of
any sweep of sessions, grouped by any of its parameters.

An experiment's sessions are those of `torobo.tools.interaction.experiments.grid`, each
with the seed of its model and replicate (base seed + the condition's seed offset) and
recorded in `sessions/<model>_w<w>_<condition>` (`_r<n>` for replicate n of `--seeds K`), as
before they ran as a sweep: the same attempts, seed for seed, in the same order.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from torobo.tools.interaction.experiments import Condition
from torobo.tools.interaction.session import SessionSettings, load_session_model
from torobo.tools.interaction.statistics import FACTORS, summarize
from torobo.tools.sweep.errors import SweepError
from torobo.tools.sweep.runner import SweepReport, backend, run_sweep
from torobo.tools.sweep.sessions import session_task, settings_of
from torobo.tools.sweep.tasks import Task

SUMMARY = "summary.json"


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
