"""Which pattern each cycle of a movement is, and the PFSM transition probabilities they imply
(the paper's Table TrainEvaluation).

Classification segments the movement by template matching with rejection, so that cycles that
drift in phase (length) and amplitude are still found and stretches matching nothing are
counted, never forced into a class. A dynamic programme splits the trajectory x (T, J) into
  pattern segments: length L in [min_stretch, max_stretch] * cycle_length, compared with the
    pattern's cycle resampled to L steps; the offset from the rest posture may be scaled by an
    amplitude a in [min_amplitude, max_amplitude] (least squares); cost = sum over the
    segment's steps of the mean squared joint error [rad^2];
  unclassified steps: cost tolerance^2 each;
minimising the total cost. A segment is therefore labelled only where it fits its pattern to
better than `tolerance` rad RMS (and better than any other explanation).

Transitions are counted between consecutive labelled segments (no unclassified step between
them) after mapping patterns to the PFSM states that play them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from torobo.pvrnn.errors import AnalysisError
from torobo.pvrnn.spec import TeachingSpec


@dataclass(frozen=True)
class ClassifierSettings:
    """tolerance: RMS joint error [rad] a segment may have and still be labelled;
    min_stretch, max_stretch: segment length relative to the cycle length;
    min_amplitude, max_amplitude: scaling of the pattern's offsets from rest."""

    tolerance: float = 0.12
    min_stretch: float = 0.7
    max_stretch: float = 1.4
    min_amplitude: float = 0.7
    max_amplitude: float = 1.3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise AnalysisError(f"tolerance {self.tolerance}: give a positive RMS error [rad]")
        for what, lo, hi in (
            ("stretch", self.min_stretch, self.max_stretch),
            ("amplitude", self.min_amplitude, self.max_amplitude),
        ):
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise AnalysisError(f"{what} range [{lo}, {hi}]: give 0 < MIN <= MAX")


@dataclass(frozen=True)
class Segment:
    """start step, length [steps], pattern name (None: unclassified), RMS error [rad]."""

    start: int
    length: int
    pattern: str | None
    rms: float


def classify(
    angles: np.ndarray, spec: TeachingSpec, settings: ClassifierSettings | None = None
) -> list[Segment]:
    """Segment and label a trajectory (T, J) rad in the spec's joint order. Consecutive
    unclassified steps are merged into one segment."""
    s = settings or ClassifierSettings()
    x = np.asarray(angles, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(spec.joint_names):
        raise AnalysisError(
            f"trajectory of shape {x.shape}, expected (steps, {len(spec.joint_names)})"
        )
    if not np.all(np.isfinite(x)):
        raise AnalysisError("the trajectory contains NaN or inf")
    n_steps, n_joints = x.shape
    lc = spec.cycle_length
    lengths = np.arange(
        max(2, int(np.floor(s.min_stretch * lc))), int(np.ceil(s.max_stretch * lc)) + 1
    )
    names = spec.pattern_names
    y = x - spec.rest
    cost = np.full((len(lengths), len(names), n_steps + 1), np.inf)  # [length, pattern, start]
    amp = np.ones_like(cost)
    for a, length in enumerate(lengths.tolist()):
        if length > n_steps:
            continue
        windows = np.lib.stride_tricks.sliding_window_view(y, length, axis=0)  # (S, J, L)
        yy = np.einsum("sjl,sjl->s", windows, windows)
        for p, name in enumerate(names):
            u = _resample(spec.patterns[name] - spec.rest, length).T  # (J, L)
            uu = float(np.sum(u * u))
            yu = np.einsum("sjl,jl->s", windows, u)
            scale = np.clip(yu / uu if uu > 0 else 1.0, s.min_amplitude, s.max_amplitude)
            sq = yy - 2 * scale * yu + scale**2 * uu
            cost[a, p, : len(sq)] = np.maximum(sq, 0.0) / n_joints
            amp[a, p, : len(sq)] = scale

    junk = s.tolerance**2
    best = np.full(n_steps + 1, np.inf)
    best[0] = 0.0
    choice = np.full((n_steps + 1, 2), -1, dtype=np.int64)  # (length index, pattern) or -1: junk
    rows = np.arange(len(lengths))
    for t in range(1, n_steps + 1):
        best[t] = best[t - 1] + junk
        starts = t - lengths
        ok = starts >= 0
        if ok.any():
            cand = best[starts[ok], None] + cost[rows[ok], :, starts[ok]]  # (nL, P)
            a, p = (int(i) for i in np.unravel_index(int(np.argmin(cand)), cand.shape))
            if cand[a, p] < best[t]:
                best[t] = cand[a, p]
                choice[t] = (rows[ok][a], p)

    segments: list[Segment] = []
    t = n_steps
    while t > 0:
        a, p = (int(i) for i in choice[t])
        if a < 0:
            segments.append(Segment(t - 1, 1, None, float("nan")))
            t -= 1
        else:
            length = int(lengths[a])
            start = t - length
            segments.append(
                Segment(start, length, names[p], float(np.sqrt(cost[a, p, start] / length)))
            )
            t = start
    return _merge_unclassified(segments[::-1])


def _resample(cycle: np.ndarray, length: int) -> np.ndarray:
    """A cycle (Lc, J) resampled periodically to `length` steps (linear interpolation)."""
    lc = cycle.shape[0]
    phase = np.arange(length) * lc / length
    i0 = np.floor(phase).astype(int)
    frac = (phase - i0)[:, None]
    return (1 - frac) * cycle[i0 % lc] + frac * cycle[(i0 + 1) % lc]


def _merge_unclassified(segments: list[Segment]) -> list[Segment]:
    out: list[Segment] = []
    for seg in segments:
        if seg.pattern is None and out and out[-1].pattern is None:
            prev = out[-1]
            out[-1] = Segment(prev.start, prev.length + seg.length, None, float("nan"))
        else:
            out.append(seg)
    return out


def label_accuracy(segments: list[Segment], labels: np.ndarray, spec: TeachingSpec) -> float:
    """Fraction of true cycles (labels (C,) pattern indices, cycle c at steps c*Lc ...) whose
    middle step lies in a segment labelled with its pattern."""
    lc = spec.cycle_length
    mid = np.arange(len(labels)) * lc + lc // 2
    owner = np.full(len(labels), -1)
    for seg in segments:
        if seg.pattern is not None:
            inside = (mid >= seg.start) & (mid < seg.start + seg.length)
            owner[inside] = spec.pattern_names.index(seg.pattern)
    return float(np.mean(owner == labels))


def transition_counts(segments: list[Segment], spec: TeachingSpec) -> np.ndarray:
    """(S, S) counts of state i followed by state j, over consecutive labelled segments."""
    state_of = _state_of_pattern(spec)
    states = spec.pfsm.state_names
    counts = np.zeros((len(states), len(states)), dtype=np.int64)
    for a, b in itertools.pairwise(segments):
        if a.pattern is not None and b.pattern is not None:
            counts[states.index(state_of[a.pattern]), states.index(state_of[b.pattern])] += 1
    return counts


def counts_from_states(state_sequences: np.ndarray, spec: TeachingSpec) -> np.ndarray:
    """(S, S) transition counts of known state sequences (N, C) (indices, -1 = none)."""
    n = len(spec.pfsm.state_names)
    counts = np.zeros((n, n), dtype=np.int64)
    for seq in np.atleast_2d(state_sequences):
        for a, b in itertools.pairwise(seq):
            if a >= 0 and b >= 0:
                counts[a, b] += 1
    return counts


def transition_table(counts: np.ndarray, spec: TeachingSpec) -> dict:
    """The estimated probability of every PFSM edge between different states beside its target
    (percent) with its standard error, the mean absolute error over those edges [percentage
    points] with its standard error, and the count of transitions the PFSM does not have.

    The standard errors are those of the counts' multinomial per source state (the maximum-
    likelihood estimate of a Markov chain's transition probabilities): an edge's is
    sqrt(p (1 - p) / n) with n the visits of its source; the MAE's follows by the delta
    method, two edges of one source covarying by -p_a p_b / n."""
    states = spec.pfsm.state_names
    totals = counts.sum(axis=1)
    rows: list[dict[str, Any]] = []
    for s, t, target in spec.pfsm.edges():
        i, j = states.index(s), states.index(t)
        p = counts[i, j] / totals[i] if totals[i] else float("nan")
        rows.append(
            {
                "edge": f"{s}->{t}",
                "count": int(counts[i, j]),
                "from_total": int(totals[i]),
                "estimate_pct": 100.0 * p,
                "se_pp": 100.0 * math.sqrt(p * (1 - p) / totals[i]) if totals[i] else float("nan"),
                "target_pct": 100.0 * target,
            }
        )
    known = [
        (states.index(s), r)
        for (s, _, _), r in zip(spec.pfsm.edges(), rows, strict=True)
        if np.isfinite(r["estimate_pct"])
    ]
    errors = [abs(r["estimate_pct"] - r["target_pct"]) for _, r in known]
    variance = 0.0  # of the sum of |estimate - target| over the edges, as a fraction
    for i, a in known:
        for j, b in known:
            if i != j:
                continue  # edges of different sources are independent
            pa, pb, n = a["estimate_pct"] / 100, b["estimate_pct"] / 100, totals[i]
            cov = pa * (1 - pa) / n if a is b else -pa * pb / n
            side = np.sign(a["estimate_pct"] - a["target_pct"])
            variance += side * np.sign(b["estimate_pct"] - b["target_pct"]) * cov
    mae_se = 100.0 * math.sqrt(max(variance, 0.0)) / len(known) if known else float("nan")
    allowed = {
        (states.index(s), states.index(t))
        for s in states
        for t, p in spec.pfsm.transitions[s].items()
        if p > 0
    }
    untrained = {
        f"{states[i]}->{states[j]}": int(counts[i, j])
        for i in range(len(states))
        for j in range(len(states))
        if counts[i, j] and (i, j) not in allowed
    }
    return {
        "edges": rows,
        "mae_pp": float(np.mean(errors)) if errors else float("nan"),
        "mae_se_pp": mae_se,
        "edges_without_data": [r["edge"] for r in rows if not np.isfinite(r["estimate_pct"])],
        "untrained_transitions": untrained,
        "counts": {"states": list(states), "matrix": counts.tolist()},
    }


def analyze(
    angles: np.ndarray, spec: TeachingSpec, settings: ClassifierSettings | None = None
) -> dict:
    """Classify one trajectory (T, J) and estimate its transition table; a JSON-ready dict."""
    settings = settings or ClassifierSettings()
    segments = classify(angles, spec, settings)
    labelled = [g for g in segments if g.pattern is not None]
    unclassified = sum(g.length for g in segments if g.pattern is None)
    per_pattern = {p: sum(1 for g in labelled if g.pattern == p) for p in spec.pattern_names}
    return {
        "steps": len(angles),
        "settings": asdict(settings),
        "cycles": len(labelled),
        "cycles_per_pattern": per_pattern,
        "unclassified_steps": int(unclassified),
        "unclassified_stretches": sum(1 for g in segments if g.pattern is None),
        "unclassified_fraction": unclassified / max(1, len(angles)),
        "mean_cycle_length": float(np.mean([g.length for g in labelled]))
        if labelled
        else float("nan"),
        "transitions": transition_table(transition_counts(segments, spec), spec),
        "segments": [[g.start, g.length, g.pattern] for g in segments],
    }


def analyze_sequences(
    sequences: list[np.ndarray],
    spec: TeachingSpec,
    settings: ClassifierSettings,
    labels: np.ndarray | None = None,
) -> dict:
    """Every sequence analysed, the transition counts summed over all of them into one table;
    with labels, the classifier's accuracy against them."""
    per_seq = [analyze(x, spec, settings) for x in sequences]
    counts = np.sum([r["transitions"]["counts"]["matrix"] for r in per_seq], axis=0)
    out = {
        "spec_patterns": list(spec.pattern_names),
        "settings": per_seq[0]["settings"],
        "steps": int(sum(r["steps"] for r in per_seq)),
        "cycles": int(sum(r["cycles"] for r in per_seq)),
        "unclassified_steps": int(sum(r["unclassified_steps"] for r in per_seq)),
        "unclassified_fraction": sum(r["unclassified_steps"] for r in per_seq)
        / max(1, sum(r["steps"] for r in per_seq)),
        "transitions": transition_table(counts, spec),
        "sequences": [{k: v for k, v in r.items() if k != "settings"} for r in per_seq],
    }
    if labels is not None:
        acc = [
            label_accuracy(
                [Segment(s, n, p, 0.0) for s, n, p in r["segments"]], lab[lab >= 0], spec
            )
            for r, lab in zip(per_seq, labels, strict=True)
        ]
        n_cycles = [int((lab >= 0).sum()) for lab in labels]
        out["label_accuracy"] = float(np.average(acc, weights=n_cycles))
    return out


def _state_of_pattern(spec: TeachingSpec) -> dict[str, str]:
    out: dict[str, str] = {}
    for state, pattern in spec.pfsm.states.items():
        if pattern in out:
            raise AnalysisError(
                f"pattern {pattern!r} is played by states {out[pattern]!r} and {state!r}: "
                "transitions "
                "can be estimated only when each pattern belongs to one state"
            )
        out[pattern] = state
    return out


FOLLOWED_RMS = 0.05
"""rad: a cycle's one-step predictions within this RMS error count as following the data."""


def switch_lags(
    prediction: np.ndarray, angles: np.ndarray, labels: np.ndarray, cycle_length: int
) -> list[int | None]:
    """For every switch of pattern in labelled data (a cycle whose label differs from the one
    before), the number of cycles of the new pattern until a whole cycle's one-step
    predictions (`prediction` row t predicts `angles` row t + 1) came within `FOLLOWED_RMS`
    (0: in the switch's first cycle); None if that did not happen while the new pattern
    lasted."""
    n = len(labels)
    error = np.array(
        [
            np.sqrt(
                np.mean(
                    (
                        prediction[c * cycle_length : (c + 1) * cycle_length - 1]
                        - angles[c * cycle_length + 1 : (c + 1) * cycle_length]
                    )
                    ** 2
                )
            )
            for c in range(n)
        ]
    )
    lags: list[int | None] = []
    for c in range(1, n):
        if labels[c] == labels[c - 1]:
            continue
        end = c
        while end < n and labels[end] == labels[c]:
            end += 1
        lags.append(next((k - c for k in range(c, end) if error[k] < FOLLOWED_RMS), None))
    return lags
