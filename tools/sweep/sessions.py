"""Interaction sessions as sweep tasks: a session's settings as flat parameters (the columns
of the attempts table), its task and key, and running it: the session recorded in
`OUT/sessions/<name>`, its attempts measured into rows."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

from torobo.configs import INTERACTION
from torobo.controllers.recording.recorder import FORMAT
from torobo.pvrnn.checkpoint import resolve
from torobo.tools.interaction.metrics import measure
from torobo.tools.interaction.schedule import Schedule
from torobo.tools.interaction.session import SessionSettings, run_session
from torobo.tools.sweep.errors import SessionFaultError, SweepError, TaskInterruptedError
from torobo.tools.sweep.tasks import Task, file_digest, task_key

SCHEDULE = tuple(f.name for f in fields(Schedule))
PATHS = ("model_path", "robot")
"""Parameters that name files: their contents enter the key, not their paths."""


def session_params(settings: SessionSettings, model_name: str) -> dict:
    """A session's settings as flat, JSON-ready parameters: the model's table name, w^i, the
    condition and the seed first, then the schedule, the error regression, the
    experimenter, the files and the overrides (as JSON text)."""
    d = settings.as_dict()
    schedule, overrides = d.pop("schedule"), d.pop("overrides")
    model_path, robot = d.pop("model"), d.pop("robot")
    head = {k: d.pop(k) for k in ("w", "condition", "seed")}
    return {
        "model": model_name,
        **head,
        **schedule,
        **d,
        "model_path": str(model_path),
        "robot": str(robot),
        "overrides": json.dumps(overrides, sort_keys=True),
    }


def settings_of(params: dict) -> SessionSettings:
    """The `SessionSettings` of flat parameters (`session_params`)."""
    p = dict(params)
    schedule = Schedule(**{k: p.pop(k) for k in SCHEDULE})
    p.pop("model")
    return SessionSettings(
        model=p.pop("model_path"),
        schedule=schedule,
        overrides=json.loads(p.pop("overrides")),
        **p,
    )


def session_task(settings: SessionSettings, model_name: str, name: str) -> Task:
    """The task of one session, recorded in `sessions/<name>`; its key covers the settings
    and the contents of the model, the robot YAML and the interaction's overlay."""
    params = session_params(settings, model_name)
    inputs = {
        "model": file_digest(resolve(settings.model)),
        "robot": file_digest(settings.robot),
        "interaction": file_digest(INTERACTION),
    }
    keyed = {k: v for k, v in params.items() if k not in PATHS}
    return Task("session", name, params, task_key("session", keyed, inputs))


def _remove_earlier_try(folder: Path) -> None:
    """Remove what an earlier try of the session recorded in `folder`, and nothing else: a
    folder there that is not a run folder (run.json of this format) is not ours to remove.

    Raises:
        SweepError: `folder` holds something else (or is a link).
    """
    if not os.path.lexists(folder):
        return
    try:
        ours = (
            not folder.is_symlink()
            and json.loads((folder / "run.json").read_text()).get("format") == FORMAT
        )
    except (OSError, ValueError, AttributeError):
        ours = False
    if not ours:
        raise SweepError(
            f"{folder} exists and is not a session's recording; it is not removed: move it, "
            "or choose another --out"
        )
    shutil.rmtree(folder)


def run_session_task(task: Task, out: Path, extra_hooks: Callable | None = None) -> list[dict]:
    """Run the session of `task` (any recording of an earlier try is replaced) and measure
    its attempts: one row per attempt, the task's parameters first, then its key, its
    folder (`session`), the session's status and the attempt's measures.

    Raises:
        TaskInterruptedError: a signal stopped the session (not a result).
        SessionFaultError: the session's run ended in a fault (not a result either).
    """
    settings = settings_of(task.params)
    folder = out / "sessions" / task.name
    _remove_earlier_try(folder)
    result = run_session(settings, folder, extra_hooks=extra_hooks)
    if result.run.status == "interrupted":
        raise TaskInterruptedError(f"{task.name}: {result.run.reason}")
    if result.run.status == "fault":
        at = result.run.fault_time
        when = f" at t={at:.3f} s" if at is not None else ""
        raise SessionFaultError(
            f"the session ended in a fault{when}: {result.run.reason} (recorded in {folder})"
        )
    head = {**task.params, "key": task.key, "session": task.name, "status": result.run.status}
    attempts = measure(folder, result.attempts, result.spec, settings.schedule.duration)
    return [{**head, **m.as_row()} for m in attempts]
