"""The paper's Experiments 1 and 2 as grids of sessions; `torobo.tools.sweep.experiments`
runs them as sweeps, then their summary (`statistics.py`) and figures (`figures.py`).

Experiment 1: every model x w^i in {0.01, 0.05, 0.1} x one session of 10 trained attempts.
Experiment 2: w^i = 0.01, every model x {trained, untrained} x one session of 10 attempts.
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


def stamped(name: str) -> Path:
    """A new output folder `out/<name>-<date>-<time>` (runs never overwrite each other)."""
    return Path("out") / f"{name}-{datetime.datetime.now():%Y%m%d-%H%M%S}"
