"""The paper's Experiments 1 and 2 as grids of sessions; `torobo.tools.sweep.experiments`
runs them as sweeps, then their summary (`statistics.py`) and figures (`figures.py`).

Experiment 1: every model x w^i in {0.01, 0.05, 0.1} x one session of 10 trained attempts.
Experiment 2: w^i = 0.01, every model x {trained, untrained} x one session of 10 attempts.
With K replicates (`--seeds K`), every cell has K sessions on K seeds.
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from pathlib import Path

from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.session import session_key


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


def stamped(name: str) -> Path:
    """A new output folder `out/<name>-<date>-<time>` (runs never overwrite each other)."""
    return Path("out") / f"{name}-{datetime.datetime.now():%Y%m%d-%H%M%S}"
