"""Movements of the planner joints as the PV-RNN tools store them, read alike: teaching data
(`.npz` of `torobo dataset` or `torobo teach`, or a `.csv` recording) and prior generations
(`.npz` of `torobo generate`). Light: no torch."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torobo.files import read_npz
from torobo.pvrnn import dataset
from torobo.pvrnn.errors import DataError
from torobo.pvrnn.spec import TeachingSpec

GENERATED_FORMAT = "torobo-pvrnn-generated"


@dataclass
class Movement:
    """Sequences of joint angles.

    Args:
        sequences: each (steps, joints) [rad], joints in `joint_names` order.
        joint_names: the joints.
        spec: the teaching spec stored with the movement, or None.
        labels: teaching data's pattern label of every cycle (sequences, cycles), or None.
    """

    sequences: list[np.ndarray]
    joint_names: tuple[str, ...]
    spec: TeachingSpec | None
    labels: np.ndarray | None

    def sequence(self, k: int, joints: tuple[str, ...] | None = None) -> np.ndarray:
        """Sequence `k` (steps, joints) [rad], its columns in the order of `joints` (default:
        the movement's own).

        Raises:
            DataError: no sequence `k`, or a joint the movement does not have.
        """
        if not 0 <= k < len(self.sequences):
            raise DataError(
                f"sequence {k}: the movement has sequences 0 to {len(self.sequences) - 1}"
            )
        if joints is None:
            return self.sequences[k]
        missing = [j for j in joints if j not in self.joint_names]
        if missing:
            raise DataError(f"the movement has joints {list(self.joint_names)}, not {missing}")
        return self.sequences[k][:, [self.joint_names.index(j) for j in joints]]


def load_movement(path: str | Path) -> Movement:
    """A generated `.npz`, a teaching-data `.npz` or a `.csv` recording.

    Raises:
        DataError: a file of neither kind, or one that misses what its kind needs.
    """
    path = Path(path)
    arrays = read_npz(path, DataError) if path.suffix.lower() == ".npz" else {}
    if str(arrays.get("format", "")) != GENERATED_FORMAT:
        data = dataset.load(path)
        sequences = [data.sequence(n) for n in range(data.n_sequences)]
        return Movement(sequences, tuple(data.joint_names), data.spec, data.cycle_labels)
    for key in ("angles", "joint_names"):
        if key not in arrays:
            raise DataError(f"{path}: missing array {key!r}")
    try:
        spec = dataset.stored_spec(arrays)
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from None
    sequences = list(np.asarray(arrays["angles"], dtype=float))
    return Movement(sequences, tuple(str(s) for s in arrays["joint_names"]), spec, None)
