"""Teaching spec: the joints, the cyclic movement patterns and the PFSM that strings them together.

A spec is a plain dict (JSON or YAML on disk, see docs/pvrnn.md); `paper_spec()` is the bundled
default (`pvrnn/specs/paper.json`): four patterns A-D of 20 steps (2 s) on the paper's four
planner joints, every cycle leaving from and returning to the rest posture with zero velocity.

A pattern is either
  {joint name: [bump, ...], ...}: offsets from the rest posture, each bump
      {"amplitude": a [rad], "from": s0, "to": s1} a raised cosine
      a (1 - cos(2 pi (s - s0) / (s1 - s0))) / 2 over the cycle phase s in [s0, s1]
      (0 <= s0 < s1 <= 1), zero elsewhere; joints not named stay at rest; or
  {"samples": [[angle per joint] * cycle_length]}: the absolute angles [rad] of every step.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torobo.files import clip, quote, read_text
from torobo.pvrnn.errors import DataError
from torobo.pvrnn.pfsm import Pfsm

SPEC_FORMAT = "torobo-pvrnn-teaching-spec"
SPEC_VERSION = 1
PAPER_SPEC_PATH = Path(__file__).parent / "specs" / "paper.json"


@dataclass(frozen=True)
class TeachingSpec:
    """A validated teaching spec.

    joint_names (J,); joint_ranges (J, 2) [lo, hi] rad; rest (J,) rad, the shared posture;
    cycle_length: steps per cycle; step_s: duration of one step [s]; margin: minimum distance
    [rad] of every angle from its range's ends; max_speed [rad/s] of any joint between steps;
    patterns: name -> (cycle_length, J) angles [rad] of one cycle (step 0 is the cycle's start);
    pfsm: the state machine; source: the dict it was read from.
    """

    joint_names: tuple[str, ...]
    joint_ranges: np.ndarray
    rest: np.ndarray
    cycle_length: int
    step_s: float
    margin: float
    max_speed: float
    patterns: dict[str, np.ndarray]
    pfsm: Pfsm
    source: dict

    @property
    def pattern_names(self) -> tuple[str, ...]:
        return tuple(self.patterns)

    def templates(self) -> np.ndarray:
        """(P, cycle_length, J) the patterns' angles in `pattern_names` order."""
        return np.stack([self.patterns[p] for p in self.pattern_names])

    def to_dict(self) -> dict:
        return json.loads(json.dumps(self.source))

    @staticmethod
    def from_dict(data: dict) -> TeachingSpec:
        return _parse(data)

    @staticmethod
    def load(path: str | Path, decode: Callable[[str], object] = json.loads) -> TeachingSpec:
        """From a file: JSON, or any text format `decode` reads into a mapping (the command
        line passes a YAML reader for .yaml files)."""
        path = Path(path)
        text = read_text(path, DataError)  # bounded in size, UTF-8
        try:
            data = decode(text)
        except Exception as exc:  # the decoder's own error type
            problem = clip(str(exc), 200)
            raise DataError(f"{path}: cannot read the teaching spec: {problem}") from exc
        try:
            return _parse(data)
        except DataError as exc:
            raise DataError(f"{path}: {exc}") from exc


def paper_spec() -> TeachingSpec:
    """The bundled default: the paper's four patterns and PFSM."""
    return TeachingSpec.load(PAPER_SPEC_PATH)


def bump(phase: np.ndarray, start: float, end: float) -> np.ndarray:
    """Raised cosine over the phase interval [start, end], 0 outside; peak 1 at its middle."""
    s = (phase - start) / (end - start)
    return np.where((s >= 0) & (s <= 1), 0.5 * (1.0 - np.cos(2.0 * np.pi * s)), 0.0)


def _parse(data: object) -> TeachingSpec:
    if not isinstance(data, dict):
        raise DataError("a teaching spec is a mapping; see docs/pvrnn.md")
    if (
        data.get("format", SPEC_FORMAT) != SPEC_FORMAT
        or data.get("version", SPEC_VERSION) != SPEC_VERSION
    ):
        raise DataError(
            f"format {data.get('format')!r} version {data.get('version')!r}: this code reads "
            f"{SPEC_FORMAT!r} version {SPEC_VERSION}"
        )
    known = {
        "format",
        "version",
        "joint_names",
        "joint_ranges",
        "rest",
        "cycle_length",
        "step_s",
        "margin",
        "max_speed",
        "patterns",
        "pfsm",
        "description",
    }
    unknown = sorted(set(data) - known)
    if unknown:
        raise DataError(f"unknown keys {unknown}; known: {sorted(known)}")
    for key in ("joint_names", "joint_ranges", "rest", "cycle_length", "patterns", "pfsm"):
        if key not in data:
            raise DataError(f"{key}: missing")
    names = data["joint_names"]
    if not isinstance(names, list) or not all(isinstance(x, str) for x in names):
        raise DataError(f"joint_names: give a list of names, got {quote(names)}")
    names = tuple(names)
    n = len(names)
    ranges = _array(data["joint_ranges"], "joint_ranges", (n, 2))
    rest = _array(data["rest"], "rest", (n,))
    if n == 0 or len(set(names)) != n:
        raise DataError(f"joint_names: give distinct names, got {list(names)}")
    if np.any(ranges[:, 1] <= ranges[:, 0]):
        raise DataError("joint_ranges: each range must be [lo, hi] with lo < hi")
    cycle_length = data["cycle_length"]
    if not isinstance(cycle_length, int) or cycle_length < 2:
        raise DataError(f"cycle_length: an integer >= 2 steps, got {cycle_length!r}")
    step_s = _positive(data.get("step_s", 0.1), "step_s")
    margin = _positive(data.get("margin", 0.15), "margin", zero=True)
    max_speed = _positive(data.get("max_speed", 1.5), "max_speed")
    if not isinstance(data["patterns"], dict) or not data["patterns"]:
        raise DataError("patterns: give at least one pattern {name: definition}")
    patterns = {p: _pattern(p, d, names, rest, cycle_length) for p, d in data["patterns"].items()}
    pfsm = Pfsm.from_dict(data["pfsm"], tuple(patterns))
    _check_limits(patterns, names, ranges, margin, max_speed * step_s, pfsm, rest)
    return TeachingSpec(
        names, ranges, rest, cycle_length, step_s, margin, max_speed, patterns, pfsm, data
    )


def _pattern(
    name: str, d: dict, joints: tuple[str, ...], rest: np.ndarray, length: int
) -> np.ndarray:
    key = f"patterns.{name}"
    if not isinstance(d, dict):
        raise DataError(f'{key}: give {{joint: [bumps]}} or {{"samples": [...]}}')
    if "samples" in d:
        if len(d) != 1:
            raise DataError(f'{key}: "samples" stands alone')
        return _array(d["samples"], f"{key}.samples", (length, len(joints)))
    angles = np.tile(rest, (length, 1))
    phase = np.arange(length) / length
    for joint, bumps in d.items():
        if joint not in joints:
            raise DataError(f"{key}: unknown joint {joint!r}; joints: {list(joints)}")
        if not isinstance(bumps, list):
            raise DataError(f"{key}.{joint}: give a list of bumps {{amplitude, from, to}}")
        for k, b in enumerate(bumps):
            where = f"{key}.{joint}[{k}]"
            if not isinstance(b, dict) or set(b) != {"amplitude", "from", "to"}:
                raise DataError(
                    f'{where}: a bump is {{"amplitude": rad, "from": phase, "to": phase}}'
                )
            if not all(_number(b[k2]) for k2 in ("amplitude", "from", "to")):
                raise DataError(f"{where}: amplitude, from and to are numbers, got {quote(b)}")
            a, s0, s1 = (float(b[k2]) for k2 in ("amplitude", "from", "to"))
            if not (math.isfinite(a) and 0.0 <= s0 < s1 <= 1.0 and s1 - s0 >= 1.0 / length):
                raise DataError(
                    f"{where}: need a finite amplitude and 0 <= from < to <= 1, at least one "
                    f"step apart (1/cycle_length), got {quote(b)}"
                )
            angles[:, joints.index(joint)] += a * bump(phase, s0, s1)
    return angles


def _check_limits(patterns, names, ranges, margin, max_step, pfsm: Pfsm, rest) -> None:
    lo, hi = ranges[:, 0] + margin, ranges[:, 1] - margin
    if np.any(rest < lo) or np.any(rest > hi):
        raise DataError(
            f"rest: {rest.tolist()} must lie inside the joint ranges by margin {margin} rad"
        )
    for p, x in patterns.items():
        bad = np.argwhere((x < lo) | (x > hi))
        if bad.size:
            k, j = bad[0]
            raise DataError(
                f"patterns.{p}: step {k} puts {names[j]} at {x[k, j]:.4f} rad, outside "
                f"[{lo[j]:.4f}, {hi[j]:.4f}] (range with margin {margin} rad)"
            )
    # Speeds inside each cycle and across every transition the PFSM allows (incl. staying).
    for s, nxt in pfsm.transitions.items():
        for t, prob in nxt.items():
            if prob <= 0:
                continue
            a, b = patterns[pfsm.states[s]], patterns[pfsm.states[t]]
            steps = np.abs(np.diff(np.vstack([a, b[:1]]), axis=0))
            k, j = np.unravel_index(int(np.argmax(steps)), steps.shape)
            if steps[k, j] > max_step + 1e-12:
                raise DataError(
                    f"patterns.{pfsm.states[s]}: {names[j]} moves {steps[k, j]:.4f} rad in one "
                    "step "
                    f"(step {k}, then into {pfsm.states[t]}); at most {max_step:.4f} rad "
                    "(max_speed * step_s); slow the pattern down or lower its amplitude"
                )


def _array(value, key: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        x = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{key}: expected numbers of shape {shape}") from exc
    if x.shape != shape:
        raise DataError(f"{key}: shape {x.shape}, expected {shape}")
    if not np.all(np.isfinite(x)):
        raise DataError(f"{key}: contains NaN or inf")
    return x


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _positive(value, key: str, zero: bool = False) -> float:
    """A finite number > 0 (>= 0 with `zero`)."""
    if not (_number(value) and math.isfinite(value) and (value > 0 or (zero and value == 0))):
        what = "a number >= 0" if zero else "a positive number"
        raise DataError(f"{key}: must be {what}, got {quote(value)}")
    return float(value)
