"""A sweep file (`torobo sweep SWEEP.yaml`): a grid of interaction sessions or of training
runs, read strictly and validated like the robot YAML, and expanded into its tasks.

    sessions:                  # or `trainings:` (then `data:` names the teaching data)
      models: [run/model1, run/model2]   # or {name: path}; default the paper's three
      w: [0.01, 0.05, 0.1]     # any parameter: one value, or a list to sweep over
      seed: [0, 1, 2]
      steps: 420
    name: "{model}_w{w}_seed{seed}"      # optional: the tasks' folders, from their parameters

Every combination of the listed values is one task, in the file's order (the models
outermost, then the parameters as `SESSION_PARAMS` / `TRAINING_PARAMS` list them). A task's
folder is `name` filled in with its parameters; by default its model, w^i and condition (a
session) or `run` (a training), then every parameter swept over more than one value.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    create_model,
    model_validator,
)

from torobo.config import _format_validation_error
from torobo.configs import PAPER_MODELS
from torobo.controllers.recording.levels import LEVELS as RECORD_LEVELS
from torobo.errors import ToroboError
from torobo.files import read_yaml
from torobo.pvrnn.fast import DTYPES, ENGINES
from torobo.tools.interaction.session import EXPERIMENTERS, SessionSettings
from torobo.tools.sweep.errors import SweepError
from torobo.tools.sweep.experiments import model_names
from torobo.tools.sweep.sessions import session_task, settings_of
from torobo.tools.sweep.tasks import Task
from torobo.tools.sweep.training import DEFAULTS, training_task

Positive = Annotated[float, Field(gt=0)]
AtLeast0 = Annotated[float, Field(ge=0)]
Count = Annotated[int, Field(ge=1)]
Index = Annotated[int, Field(ge=0)]
Text = Annotated[str, BeforeValidator(lambda v: str(v) if isinstance(v, int | float) else v)]
"""A training's `w`, `beta` or `layers`: one number or per-layer values as text."""

_SESSION = SessionSettings(model="")
SESSION_PARAMS: dict[str, tuple[object, object]] = {
    "w": (Positive, _SESSION.w),
    "condition": (Literal["trained", "untrained"], _SESSION.condition),
    "seed": (Index, _SESSION.seed),
    "first": (Index, _SESSION.schedule.first),
    "every": (Count, _SESSION.schedule.every),
    "duration": (Count, _SESSION.schedule.duration),
    "steps": (Count, _SESSION.schedule.steps),
    "window": (Count, _SESSION.window),
    "iterations": (Count, _SESSION.iterations),
    "lr": (Positive, _SESSION.lr),
    "proposal": (Annotated[float, Field(gt=0, lt=1)] | None, _SESSION.proposal),
    "experimenter": (Literal[EXPERIMENTERS], _SESSION.experimenter),
    "stiffness": (AtLeast0, _SESSION.stiffness),
    "damping": (AtLeast0, _SESSION.damping),
    "force_limit": (Positive, _SESSION.force_limit),
    "release_force": (AtLeast0, _SESSION.release_force),
    "release_cycles": (Count, _SESSION.release_cycles),
    "record": (Literal[RECORD_LEVELS], _SESSION.record),
}
"""A session's parameters a sweep may vary: type and default (`SessionSettings`')."""
TRAINING_PARAMS: dict[str, tuple[object, object]] = {
    "layers": (Text, DEFAULTS["layers"]),
    "w": (Text, DEFAULTS["w"]),
    "beta": (Text, DEFAULTS["beta"]),
    "n_soft": (Count, DEFAULTS["n_soft"]),
    "soft_sigma": (Positive, DEFAULTS["soft_sigma"]),
    "lr": (Positive, DEFAULTS["lr"]),
    "seed": (Index, DEFAULTS["seed"]),
    "dtype": (Literal[tuple(DTYPES)], DEFAULTS["dtype"]),
    "engine": (Literal[tuple(ENGINES)], DEFAULTS["engine"]),
    "threads": (Count, DEFAULTS["threads"]),
    "epochs": (Count, DEFAULTS["epochs"]),
    "checkpoint_every": (Count, DEFAULTS["checkpoint_every"]),
    "generate_steps": (Index, DEFAULTS["generate_steps"]),
    "generate_seed": (Index, DEFAULTS["generate_seed"]),
}
"""A training's parameters a sweep may vary: type and default (`torobo train`'s)."""
MAX_TASKS = 10_000
"""Most tasks of a grid run without `--max-tasks`: a grid is the product of its lists, so a
few lists too many make millions of tasks (a session is seconds of a core, a training hours),
and the tables are rewritten from the journal after each task, so the bookkeeping alone
grows with the square of the tasks (a million would be 10^12 rows written)."""


def _listed(value: object) -> object:
    return value if isinstance(value, list) else [value]


def _distinct(values: list) -> list:
    if len({repr(v) for v in values}) != len(values):
        raise ValueError("each value once")
    return values


def _grid_model(
    name: str, params: dict[str, tuple[object, object]], **fixed: Any
) -> type[BaseModel]:
    """A pydantic model whose fields are `params`, each one value or a non-empty list of
    distinct values, plus the `fixed` fields (single values)."""
    fields = {
        k: (
            Annotated[
                list[t],
                BeforeValidator(_listed),
                Field(min_length=1),
                AfterValidator(_distinct),
            ],
            [default],
        )
        for k, (t, default) in params.items()
    }
    strict = ConfigDict(extra="forbid")
    return create_model(name, __config__=strict, **fields, **fixed)


SessionGrid = _grid_model(
    "SessionGrid",
    SESSION_PARAMS,
    models=(
        list[str] | dict[str, str],
        Field(default_factory=lambda: {k: str(p) for k, p in PAPER_MODELS.items()}),
    ),
    robot=(str, _SESSION.robot),
    overrides=(dict[str, Any], Field(default_factory=dict)),
)
TrainingGrid = _grid_model("TrainingGrid", TRAINING_PARAMS, data=(str, ...))


class SweepFile(BaseModel):
    """The top level of a sweep file: one grid, and optionally the tasks' folder names."""

    model_config = ConfigDict(extra="forbid")
    sessions: SessionGrid | None = None
    trainings: TrainingGrid | None = None
    name: str | None = None

    @model_validator(mode="after")
    def _one_grid(self) -> SweepFile:
        if (self.sessions is None) == (self.trainings is None):
            raise ValueError("give one of `sessions:` or `trainings:`")
        return self


def load_sweep(path: str | Path, max_tasks: int = MAX_TASKS) -> tuple[str, list[Task]]:
    """The tasks of the sweep file `path` and their table's name (`attempts` for sessions,
    `trainings`); relative paths in it are taken from the file's folder.

    Raises:
        SweepError: the file is not a valid sweep (each problem with its key path), its grid
            makes more than `max_tasks` tasks (counted before any is made), a combination is
            not a valid session, a name repeats, or an input file is missing.
    """
    path = Path(path)
    raw = read_yaml(path, SweepError)
    if not isinstance(raw, dict):
        raise SweepError(f"{path}: expected a mapping with `sessions:` or `trainings:`")
    try:
        sweep = SweepFile.model_validate(raw)
    except ValidationError as exc:
        raise SweepError(_format_validation_error(path, exc)) from None
    size = grid_size(sweep)
    if size > max_tasks:
        raise SweepError(
            f"{path}: its grid makes {size:,} tasks, more than {max_tasks:,}; shorten its lists, "
            f"or give --max-tasks {size} to run them all"
        )
    try:
        if sweep.sessions is not None:
            return "attempts", session_tasks(sweep.sessions, sweep.name, path.parent)
        return "trainings", training_tasks(sweep.trainings, sweep.name, path.parent)
    except (ToroboError, OSError) as exc:
        raise SweepError(f"{path}: {exc}") from None


def grid_size(sweep: SweepFile) -> int:
    """The number of tasks of the sweep's grid: the product of its lists' lengths (and of
    the models, for sessions)."""
    if sweep.sessions is not None:
        grid = sweep.sessions
        return len(grid.models) * math.prod(len(getattr(grid, k)) for k in SESSION_PARAMS)
    return math.prod(len(getattr(sweep.trainings, k)) for k in TRAINING_PARAMS)


def combinations(grid: BaseModel, params: dict) -> tuple[list[dict], list[str]]:
    """Every combination of the grid's values of `params`, in order, and the parameters
    swept over more than one value."""
    lists = {k: getattr(grid, k) for k in params}
    varied = [k for k, v in lists.items() if len(v) > 1]
    return [dict(zip(lists, c, strict=True)) for c in itertools.product(*lists.values())], varied


def session_tasks(grid: BaseModel, name: str | None, base: Path) -> list[Task]:
    """The sessions of a grid: every model x every combination of its parameters."""
    paths = grid.models if isinstance(grid.models, list) else list(grid.models.values())
    paths = [str(_within(base, p)) for p in paths]
    names = (
        model_names(paths)
        if isinstance(grid.models, list)
        else dict(zip(grid.models, paths, strict=True))
    )
    combos, varied = combinations(grid, SESSION_PARAMS)
    template = name or "_".join(
        [
            "{model}_w{w}_{condition}",
            *(f"{k}{{{k}}}" for k in varied if k not in ("w", "condition")),
        ]
    )
    tasks = []
    robot, overrides = str(_within(base, grid.robot)), json.dumps(grid.overrides)
    for model, model_path in names.items():
        for c in combos:
            flat = {"model": model, "model_path": model_path, "robot": robot, **c}
            settings = settings_of({**flat, "overrides": overrides})
            tasks.append(_named(session_task(settings, model, ""), template))
    return _unique(tasks)


def training_tasks(grid: BaseModel, name: str | None, base: Path) -> list[Task]:
    """The training runs of a grid: every combination of its parameters, on its data."""
    combos, varied = combinations(grid, TRAINING_PARAMS)
    template = name or "_".join(["run", *(f"{k}{{{k}}}" for k in varied)])
    data = str(_within(base, grid.data))
    return _unique([_named(training_task({**c, "data": data}, ""), template) for c in combos])


def _within(base: Path, path: str) -> Path:
    p = Path(path).expanduser()
    return p if p.is_absolute() else base / p


def _named(task: Task, template: str) -> Task:
    shown = {k: f"{v:g}" if isinstance(v, float) else v for k, v in task.params.items()}
    try:
        name = template.format(**shown)
    except (KeyError, IndexError, ValueError) as exc:
        raise SweepError(
            f"name {template!r}: {exc} is not a parameter; use any of {', '.join(shown)}"
        ) from None
    if not name or "/" in name or name in (".", ".."):
        raise SweepError(f"name {template!r} gives the folder {name!r}: no slashes, not empty")
    return Task(task.kind, name, task.params, task.key, task.cpus)


def _unique(tasks: list[Task]) -> list[Task]:
    seen: dict[str, Task] = {}
    for t in tasks:
        if t.name in seen:
            raise SweepError(
                f"two tasks would share the folder {t.name}: add their differing parameters "
                "to `name:`"
            )
        seen[t.name] = t
    return tasks
