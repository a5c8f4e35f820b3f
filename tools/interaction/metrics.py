"""What each attempt of a recorded session measured: time averages over its transition period
(the paper's 100 planner steps from the attempt's start) of the excess torque, the prediction
error and the KL divergence per layer; the force the transition took; whether and when the
prediction followed, and whether the induced pattern took hold; the order of events."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from torobo.controllers.recording.recorder import Run, load_run
from torobo.pvrnn.analysis import ClassifierSettings, classify
from torobo.pvrnn.spec import TeachingSpec
from torobo.tools.interaction.events import FLOOR, follow_cycles, onset
from torobo.tools.interaction.induction import Attempt

TORQUE_CUTOFF_HZ = 5.0
"""The excess-torque estimate is low-passed (zero phase) at this frequency before it is
averaged: the estimate's sensor noise (the interaction's fast estimator: about 0.7 N m on the
shoulders) would otherwise add a floor of about 1 N m to the 2-norm's mean; the torques a
person exerts while guiding lie below 2 Hz."""
ONSETS = ("excess_torque", "prediction_error", "kl_layer1", "prediction")
"""The events of a transition, in the paper's order (`torobo.tools.interaction.events`)."""


@dataclass
class AttemptMeasures:
    """One attempt's numbers.

    Args:
        transition: e.g. "AB"; source, target: the robot's pattern and the induced one;
            trained: whether the teaching data has the transition.
        excess_torque: time average of |tau_exc| over the planner joints [N m] (the
            estimate low-passed at `TORQUE_CUTOFF_HZ`, 2-norm over the four joints, every
            control tick of the period).
        excess_torque_true: the same of the applied external torque (ground truth) [N m].
        hand_force: time average of the force per hand over the period [N].
        transition_force, peak_force: the mean and the largest force per hand [N] from the
            guidance's start to the release: what the transition took.
        prediction_error: time average of the error regression's prediction error (mean e_t
            over its window, after regression) over the period's planner steps.
        kl: the same of the KL divergence of each layer (bottom first), unweighted.
        follow_cycles: the guided cycles until the prediction reached the induced pattern
            (a whole cycle of it closer to the induced than to the robot's pattern); None if
            it did not before the release.
        onsets: planner steps from the guidance's start to the rise of the excess torque,
            the prediction error and the KL divergence of layer 1, and to the prediction's
            shift (the first step of the cycle it reached the induced pattern); None where
            there was none.
        success: the robot played the induced pattern for at least one full cycle after the
            experimenter let go, before the next attempt (the pattern classifier decides).
    """

    index: int
    start: int
    transition: str | None
    source: str | None
    target: str | None
    trained: bool | None
    guide_start: int | None
    release: int | None
    released_because: str | None
    excess_torque: float
    excess_torque_true: float
    hand_force: float
    transition_force: float
    peak_force: float
    prediction_error: float
    kl: list[float]
    follow_cycles: int | None
    onsets: dict[str, int | None]
    success: bool | None
    note: str

    def as_row(self) -> dict:
        """Flat: `kl` as kl_layer1, kl_layer2, ...; `onsets` as onset_<event>."""
        row = asdict(self)
        for i, value in enumerate(row.pop("kl"), start=1):
            row[f"kl_layer{i}"] = value
        for event, value in row.pop("onsets").items():
            row[f"onset_{event}"] = value
        return row


def measure(
    folder: str | Path,
    attempts: list[Attempt],
    spec: TeachingSpec,
    duration: int,
    classifier: ClassifierSettings | None = None,
) -> list[AttemptMeasures]:
    """Measure every attempt of the session recorded in `folder`."""
    run = load_run(folder)
    planner = run.meta["planner_joints"]
    every = int(run.meta["planner_every_ticks"])
    tau = excess_torque(run)
    tau_true = None
    if run.has("tau_ext_true"):
        tau_true = np.linalg.norm(run.signal("tau_ext_true", labels=planner), axis=1)
    force = np.linalg.norm(run.signal("experimenter.force").reshape(-1, 2, 3), axis=2).mean(1)
    theta = run.signal("theta", "planner")
    prediction = run.signal("theta_bar", "planner")
    pe = run.signal("prediction_error", "planner")
    layers = sum(1 for n in run.meta["tables"]["planner"]["signals"] if n.startswith("kl_layer"))
    kl = [run.signal(f"kl_layer{i}", "planner") for i in range(1, layers + 1)]
    steps = len(theta)
    per_step = {  # the signals of the onsets, one value per planner step
        "excess_torque": tau[::every][:steps],
        "prediction_error": pe,
        "kl_layer1": kl[0],
    }
    cycle = spec.cycle_length
    out = []
    for k, a in enumerate(attempts):
        ticks = slice(a.start * every, (a.start + duration) * every)
        period = slice(a.start, a.start + duration)
        end = attempts[k + 1].start if k + 1 < len(attempts) else steps
        success, follows, onsets = None, None, dict.fromkeys(ONSETS)
        guided = slice(0, 0)
        if a.transition is not None and a.release is not None:
            # an attempt's source, target and guidance start are set with its transition
            assert a.source is not None
            assert a.target is not None
            assert a.guide_start is not None
            after = classify(theta[a.release : end], spec, classifier)
            success = any(g.pattern == a.target for g in after)
            guided = slice(a.guide_start * every, a.release * every)
            source, target = spec.patterns[a.source], spec.patterns[a.target]
            follows = follow_cycles(prediction, source, target, a.guide_start, a.release)
            for event, signal in per_step.items():
                onsets[event] = onset(signal, a.guide_start, a.release, cycle, FLOOR[event])
            if follows is not None:
                onsets["prediction"] = (follows - 1) * cycle
        hands = force[guided]
        out.append(
            AttemptMeasures(
                index=a.index,
                start=a.start,
                transition=a.transition,
                source=a.source,
                target=a.target,
                trained=a.trained,
                guide_start=a.guide_start,
                release=a.release,
                released_because=a.released_because,
                excess_torque=float(tau[ticks].mean()),
                excess_torque_true=(
                    float(tau_true[ticks].mean()) if tau_true is not None else float("nan")
                ),
                hand_force=float(force[ticks].mean()),
                transition_force=float(hands.mean()) if len(hands) else float("nan"),
                peak_force=float(hands.max()) if len(hands) else float("nan"),
                prediction_error=float(pe[period].mean()),
                kl=[float(k[period].mean()) for k in kl],
                follow_cycles=follows,
                onsets=onsets,
                success=success,
                note=a.note,
            )
        )
    return out


def excess_torque(run: Run) -> np.ndarray:
    """|tau_exc| over the planner joints [N m] of every tick: the 2-norm of the estimate,
    low-passed at `TORQUE_CUTOFF_HZ` with zero phase."""
    rate = 1.0 / float(run.meta["control_period_s"])
    smooth = butter(2, TORQUE_CUTOFF_HZ, fs=rate, output="sos")
    estimate = run.signal("tau_ext", labels=run.meta["planner_joints"])
    return np.linalg.norm(sosfiltfilt(smooth, estimate, axis=0), axis=1)
