"""Replay planner: play a given trajectory of the planner joints, one row per planner step."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from torobo.controllers.errors import PlannerError
from torobo.files import read_npy


class ReplayPlanner:
    """Returns row k of `trajectory` at planner step k; after the last row it holds the last
    row (or starts over with `repeat`).

    Args:
        trajectory: target angles [rad], shape (steps, planner joints), planner order.
        repeat: start over after the last row instead of holding it.
    """

    def __init__(self, trajectory: np.ndarray, repeat: bool = False) -> None:
        trajectory = np.asarray(trajectory, dtype=float)
        if trajectory.ndim != 2 or len(trajectory) == 0:
            raise PlannerError(
                f"a replay trajectory is a (steps, joints) array, got shape {trajectory.shape}"
            )
        if not np.all(np.isfinite(trajectory)):
            row = int(np.argmin(np.all(np.isfinite(trajectory), axis=1)))
            raise PlannerError(f"the replay trajectory has a non-finite value in row {row}")
        self.trajectory = trajectory
        self.repeat = repeat
        self.index = 0

    @classmethod
    def from_file(
        cls, path: str | Path, joint_names: Sequence[str], repeat: bool = False
    ) -> ReplayPlanner:
        """Load a trajectory of the planner joints `joint_names` (planner order):

        - `.npy`: an array (steps, joints) in planner order, rad;
        - `.csv`: a header row naming the columns, one row per planner step, rad; columns
          are matched to the planner joints by name (other columns are ignored).
        """
        path = Path(path)
        if not path.is_file():
            raise PlannerError(f"replay trajectory {path} does not exist")
        if path.suffix == ".npy":
            trajectory = read_npy(path, PlannerError)
            if trajectory.dtype.kind not in "fiu":
                raise PlannerError(
                    f"replay trajectory {path} holds {trajectory.dtype}; give angles [rad]"
                )
            with np.errstate(invalid="ignore"):  # a signalling NaN: refused just below
                trajectory = trajectory.astype(float)
        elif path.suffix == ".csv":
            trajectory = _read_csv(path, joint_names)
        else:
            raise PlannerError(f"replay trajectory {path}: use a .npy or .csv file")
        if trajectory.ndim != 2 or trajectory.shape[1] != len(joint_names):
            raise PlannerError(
                f"replay trajectory {path} has shape {trajectory.shape}; expected (steps, "
                f"{len(joint_names)}) for the planner joints {', '.join(joint_names)}"
            )
        return cls(trajectory, repeat)

    def reset(self, theta: np.ndarray) -> None:
        if len(theta) != self.trajectory.shape[1]:
            raise PlannerError(
                f"the replay trajectory has {self.trajectory.shape[1]} joints, the robot "
                f"{len(theta)} planner joints"
            )
        self.index = 0

    def step(self, theta: np.ndarray) -> np.ndarray:
        n = len(self.trajectory)
        row = self.index % n if self.repeat else min(self.index, n - 1)
        self.index += 1
        return self.trajectory[row].copy()

    @property
    def finished(self) -> bool:
        """Every row has been played (never with `repeat`)."""
        return not self.repeat and self.index >= len(self.trajectory)

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        return {"row": float(self.index - 1)}

    def diagnostic_signals(self) -> dict[str, tuple[str, None]]:
        return {"row": ("row of the trajectory played", None)}


def _read_csv(path: Path, joint_names: Sequence[str]) -> np.ndarray:
    """The columns `joint_names` of a CSV file with a header row, as floats (`#` lines are
    comments)."""
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = [
                r
                for r in csv.reader(fh)
                if "".join(r).strip() and not r[0].lstrip().startswith("#")
            ]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise PlannerError(f"replay trajectory {path}: cannot read it as CSV ({exc})") from None
    if len(rows) < 2:
        raise PlannerError(f"replay trajectory {path}: a header row and at least one data row")
    header = [c.strip() for c in rows[0]]
    missing = [j for j in joint_names if j not in header]
    if missing:
        raise PlannerError(
            f"replay trajectory {path}: no column for {', '.join(missing)} "
            f"(columns: {', '.join(header)})"
        )
    columns = [header.index(j) for j in joint_names]
    out = np.empty((len(rows) - 1, len(columns)))
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise PlannerError(
                f"replay trajectory {path}: row {i + 2} has {len(row)} values, the header "
                f"{len(header)}"
            )
        try:
            out[i] = [float(row[c]) for c in columns]
        except ValueError:
            raise PlannerError(f"replay trajectory {path}: row {i + 2}: not a number") from None
    return out
