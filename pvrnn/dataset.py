"""Teaching data: joint-angle sequences with their joints, ranges and (optionally) the pattern
and PFSM state of every cycle.

Files (formats in docs/pvrnn.md):
  .npz  written by `TeachingData.save` (`torobo dataset`), read without unpickling;
  .csv  a recording: `# range <joint> <lo> <hi>` comment lines, a header of joint names
        (optionally preceded by a `sequence` column), one row per step [rad].
"""

from __future__ import annotations

import csv
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torobo.files import read_npz
from torobo.pvrnn.errors import DataError
from torobo.pvrnn.spec import TeachingSpec

DATA_FORMAT = "torobo-pvrnn-data"
DATA_VERSION = 1


@dataclass
class TeachingData:
    """angles: (N, T, J) rad, sequence n valid for steps < lengths[n] (later steps repeat its
    last posture); joint_names (J,); joint_ranges (J, 2) [lo, hi] rad.
    With a spec: cycle_labels and cycle_states (N, C) indices into the spec's pattern and PFSM
    state names (-1 for cycles beyond a sequence's end)."""

    angles: np.ndarray
    lengths: np.ndarray
    joint_names: tuple[str, ...]
    joint_ranges: np.ndarray
    spec: TeachingSpec | None = None
    cycle_labels: np.ndarray | None = None
    cycle_states: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.angles = np.asarray(self.angles, dtype=float)
        self.lengths = np.asarray(self.lengths, dtype=np.int64)
        self.joint_ranges = np.asarray(self.joint_ranges, dtype=float)
        self.joint_names = tuple(self.joint_names)
        self.validate()

    @property
    def n_sequences(self) -> int:
        return self.angles.shape[0]

    @property
    def n_steps(self) -> int:
        return self.angles.shape[1]

    def mask(self) -> np.ndarray:
        """(N, T) 1.0 on valid steps, 0.0 on padding."""
        return (np.arange(self.n_steps)[None, :] < self.lengths[:, None]).astype(float)

    def validate(self) -> None:
        x = self.angles
        if x.ndim != 3 or x.shape[0] < 1 or x.shape[1] < 2:
            raise DataError(f"angles of shape {x.shape}: expected (sequences, steps >= 2, joints)")
        j = len(self.joint_names)
        if x.shape[2] != j or self.joint_ranges.shape != (j, 2):
            raise DataError(
                f"angles have {x.shape[2]} joints, joint_names {j}, joint_ranges shape "
                f"{self.joint_ranges.shape}: give one name and one [lo, hi] range per joint"
            )
        bad = np.argwhere(~np.isfinite(x))
        if bad.size:
            n, t, k = bad[0]
            raise DataError(
                f"angles contain {len(bad)} NaN or inf values (first: sequence {n}, step {t}, "
                f"joint {self.joint_names[k]}); remove or interpolate them"
            )
        if (
            self.lengths.shape != (x.shape[0],)
            or np.any(self.lengths < 2)
            or np.any(self.lengths > x.shape[1])
        ):
            raise DataError(
                f"lengths {self.lengths.tolist()}: one per sequence, each in [2, {x.shape[1]}]"
            )
        lo, hi = self.joint_ranges[:, 0], self.joint_ranges[:, 1]
        if not np.all(np.isfinite(self.joint_ranges)) or not np.all(lo < hi):
            raise DataError("joint_ranges: each range must be finite [lo, hi] with lo < hi")
        tol = 1e-9 * (hi - lo)
        out = np.argwhere((x < lo - tol) | (x > hi + tol))
        if out.size:
            n, t, k = out[0]
            raise DataError(
                f"sequence {n}, step {t}: {self.joint_names[k]} = {x[n, t, k]:.6g} rad is "
                "outside its "
                f"range [{lo[k]:.6g}, {hi[k]:.6g}]; fix the data or widen the range"
            )
        self._validate_cycles()

    def _validate_cycles(self) -> None:
        """cycle_labels and cycle_states: (N, C) integer indices into the spec's patterns and
        PFSM states, -1 for cycles past a sequence's end."""
        given = {"cycle_labels": self.cycle_labels, "cycle_states": self.cycle_states}
        if all(v is None for v in given.values()):
            return
        if self.spec is None or any(v is None for v in given.values()):
            raise DataError("cycle_labels and cycle_states come together, with the spec")
        if tuple(self.spec.joint_names) != self.joint_names:
            raise DataError(
                f"joint_names {list(self.joint_names)} differ from the spec's "
                f"{list(self.spec.joint_names)}"
            )
        counts = {
            "cycle_labels": len(self.spec.pattern_names),
            "cycle_states": len(self.spec.pfsm.state_names),
        }
        for name, value in given.items():
            value = np.asarray(value)
            rows = value.shape[0] if value.ndim == 2 else None
            if rows != self.n_sequences or value.dtype.kind not in "iu":
                raise DataError(
                    f"{name} of shape {value.shape} ({value.dtype}): expected integers, one row "
                    f"per sequence ({self.n_sequences})"
                )
            if value.size and (value.min() < -1 or value.max() >= counts[name]):
                raise DataError(
                    f"{name} holds {int(value.min())}..{int(value.max())}: the spec has "
                    f"{counts[name]} (indices 0..{counts[name] - 1}, -1 past the end)"
                )

    def fingerprint(self) -> str:
        """sha256 of the angles (float64, C order), lengths and joint names."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.angles, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(self.lengths, dtype="<i8").tobytes())
        h.update(json.dumps([self.joint_names, self.joint_ranges.tolist()]).encode())
        return h.hexdigest()

    def sequence(self, n: int) -> np.ndarray:
        """(lengths[n], J) the valid steps of sequence n."""
        return self.angles[n, : self.lengths[n]]

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {
            "format": np.array(DATA_FORMAT),
            "version": np.array(DATA_VERSION),
            "angles": self.angles,
            "lengths": self.lengths,
            "joint_names": np.array(self.joint_names),
            "joint_ranges": self.joint_ranges,
        }
        if self.spec is not None:
            # the indices come with the spec (__post_init__ holds it)
            assert self.cycle_labels is not None
            assert self.cycle_states is not None
            arrays["spec"] = np.array(json.dumps(self.spec.to_dict()))
            arrays["cycle_labels"] = self.cycle_labels
            arrays["cycle_states"] = self.cycle_states
        with path.open("wb") as f:
            np.savez_compressed(f, allow_pickle=True, **arrays)  # the default, named: not an array
        return path


def generate(
    spec: TeachingSpec, sequences: int = 10, cycles: int = 200, seed: int = 0
) -> TeachingData:
    """`sequences` sequences of `cycles` cycles each, the states drawn from the spec's PFSM with
    numpy's default generator seeded with `seed` (one generator, sequences in order)."""
    if sequences < 1 or cycles < 1:
        raise DataError(f"need at least one sequence and one cycle, got {sequences} x {cycles}")
    rng = np.random.default_rng(seed)
    names = spec.pattern_names
    state_names = spec.pfsm.state_names
    length = spec.cycle_length
    angles = np.empty((sequences, cycles * length, len(spec.joint_names)))
    labels = np.empty((sequences, cycles), dtype=np.int64)
    states = np.empty((sequences, cycles), dtype=np.int64)
    for n in range(sequences):
        for c, s in enumerate(spec.pfsm.sample(rng, cycles)):
            pattern = spec.pfsm.states[s]
            angles[n, c * length : (c + 1) * length] = spec.patterns[pattern]
            labels[n, c] = names.index(pattern)
            states[n, c] = state_names.index(s)
    return TeachingData(
        angles=angles,
        lengths=np.full(sequences, cycles * length),
        joint_names=spec.joint_names,
        joint_ranges=spec.joint_ranges,
        spec=spec,
        cycle_labels=labels,
        cycle_states=states,
    )


def stored_spec(arrays) -> TeachingSpec | None:
    """The teaching spec an .npz stores (its `spec` array, JSON), or None.

    Raises:
        DataError: a spec that is not JSON or not a valid spec.
    """
    if "spec" not in arrays:
        return None
    try:
        return TeachingSpec.from_dict(json.loads(str(arrays["spec"])))
    except json.JSONDecodeError as exc:
        raise DataError(f"its spec is not JSON ({exc})") from None


def load(path: str | Path) -> TeachingData:
    """Teaching data from a .npz written by `TeachingData.save` or a .csv recording."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such file")
    try:
        if path.suffix.lower() == ".csv":
            return _load_csv(path)
        if path.suffix.lower() == ".npz":
            return _load_npz(path)
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from exc
    raise DataError(f"{path}: unknown format; give a .npz (torobo dataset) or a .csv recording")


def _load_npz(path: Path) -> TeachingData:
    f = read_npz(path, DataError)  # headers and sizes checked before anything is read
    if str(f.get("format", "")) != DATA_FORMAT:
        raise DataError(f"not a teaching-data file (format {DATA_FORMAT!r} expected)")
    version = f.get("version")
    if version is None or version.shape != () or version.dtype.kind not in "iu":
        raise DataError(f"no integer data format version (this code reads {DATA_VERSION})")
    if int(version) != DATA_VERSION:
        raise DataError(
            f"data format version {int(version)}; this code reads version {DATA_VERSION}"
        )
    for key, kinds, ndim in (
        ("angles", "fiu", 3),
        ("lengths", "iu", 1),
        ("joint_names", "U", 1),
        ("joint_ranges", "fiu", 2),
        ("cycle_labels", "iu", 2),
        ("cycle_states", "iu", 2),
    ):
        if key not in f:
            if key.startswith("cycle_"):
                continue
            raise DataError(f"missing array {key!r}")
        if f[key].dtype.kind not in kinds or f[key].ndim != ndim:
            raise DataError(
                f"array {key!r} holds {f[key].dtype} of shape {f[key].shape}; expected "
                f"{ndim} dimensions of {'text' if kinds == 'U' else 'numbers'}"
            )
    spec = stored_spec(f)
    return TeachingData(
        angles=f["angles"],
        lengths=f["lengths"],
        joint_names=tuple(str(s) for s in f["joint_names"]),
        joint_ranges=f["joint_ranges"],
        spec=spec,
        cycle_labels=f.get("cycle_labels"),
        cycle_states=f.get("cycle_states"),
    )


def _load_csv(path: Path) -> TeachingData:
    ranges: dict[str, tuple[float, float]] = {}
    rows: list[list[str]] = []
    header: list[str] | None = None
    with path.open(newline="") as fh:
        for lineno, row in enumerate(csv.reader(fh), start=1):
            if not row or not "".join(row).strip():
                continue
            if row[0].lstrip().startswith("#"):
                words = " ".join(row).lstrip("# ").split()
                if words and words[0] == "range":
                    if len(words) != 4:
                        raise DataError(f"line {lineno}: write '# range <joint> <lo> <hi>'")
                    try:
                        ranges[words[1]] = (float(words[2]), float(words[3]))
                    except ValueError as exc:
                        raise DataError(f"line {lineno}: range bounds must be numbers") from exc
                continue
            if header is None:
                header = [c.strip() for c in row]
                continue
            rows.append(row)
    if header is None or not rows:
        raise DataError("no header or no data rows; see docs/pvrnn.md for the CSV format")
    has_seq = header[0] == "sequence"
    joints = header[1:] if has_seq else header
    missing = [j for j in joints if j not in ranges]
    if missing:
        raise DataError(f"no '# range <joint> <lo> <hi>' line for {missing}")
    ragged = next((i for i, r in enumerate(rows) if len(r) != len(header)), None)
    if ragged is not None:
        raise DataError(
            f"data row {ragged + 1} has {len(rows[ragged])} columns, the header {len(header)}"
        )
    try:
        values = np.array([[float(c) for c in r] for r in rows])
    except ValueError as exc:
        raise DataError(f"non-numeric value: {exc}") from exc
    if has_seq and not np.all(values[:, 0] == np.round(values[:, 0])):
        bad = int(np.argmax(values[:, 0] != np.round(values[:, 0])))
        raise DataError(f"data row {bad + 1}: sequence id {values[bad, 0]:g} is not an integer")
    seq_ids = values[:, 0].astype(int) if has_seq else np.zeros(len(values), dtype=int)
    angles = values[:, 1:] if has_seq else values
    order = list(dict.fromkeys(seq_ids.tolist()))
    seqs = [angles[seq_ids == s] for s in order]
    longest = max(len(s) for s in seqs)
    padded = np.stack([np.vstack([s, np.repeat(s[-1:], longest - len(s), axis=0)]) for s in seqs])
    return TeachingData(
        angles=padded,
        lengths=np.array([len(s) for s in seqs]),
        joint_names=tuple(joints),
        joint_ranges=np.array([ranges[j] for j in joints]),
    )
