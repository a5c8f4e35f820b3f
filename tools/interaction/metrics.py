"""What each attempt of a recorded session measured: time averages over its transition period
(the paper's 100 planner steps from the attempt's start) of the excess torque, the prediction
error and the KL divergence per layer, and whether the induced pattern took hold."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from torobo.controllers.recording.recorder import Run, load_run
from torobo.pvrnn.analysis import ClassifierSettings, classify
from torobo.pvrnn.spec import TeachingSpec
from torobo.tools.interaction.induction import Attempt


@dataclass
class AttemptMeasures:
    """One attempt's numbers.

    Args:
        transition: e.g. "AB"; trained: whether the teaching data has it.
        excess_torque: time average of |tau_exc| over the planner joints [N m] (the
            estimate, 2-norm over the four joints, every control tick of the period).
        excess_torque_true: the same of the applied external torque (ground truth) [N m].
        hand_force: time average of the force per hand [N].
        prediction_error: time average of the error regression's prediction error (mean e_t
            over its window, after regression) over the period's planner steps.
        kl: the same of the KL divergence of each layer (bottom first), unweighted.
        success: the robot played the induced pattern for at least one full cycle after the
            experimenter let go, before the next attempt (the pattern classifier decides).
    """

    index: int
    start: int
    transition: str | None
    trained: bool | None
    guide_start: int | None
    release: int | None
    released_because: str | None
    excess_torque: float
    excess_torque_true: float
    hand_force: float
    prediction_error: float
    kl: list[float]
    success: bool | None
    note: str

    def as_row(self) -> dict:
        """Flat: `kl` as kl_layer1, kl_layer2, ..."""
        row = asdict(self)
        for i, value in enumerate(row.pop("kl"), start=1):
            row[f"kl_layer{i}"] = value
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
    planner_idx = [run.meta["joint_names"].index(j) for j in run.meta["planner_joints"]]
    every = int(run.meta["planner_every_ticks"])
    tau = np.linalg.norm(run.signal("tau_ext")[:, planner_idx], axis=1)
    truth = _optional(run, "tau_ext_true")
    tau_true = np.linalg.norm(truth[:, planner_idx], axis=1) if truth is not None else None
    force = np.linalg.norm(run.signal("experimenter.force").reshape(-1, 2, 3), axis=2).mean(1)
    theta = run.signal("theta", "planner")
    pe = run.signal("prediction_error", "planner")
    layers = sum(1 for n in run.meta["tables"]["planner"]["signals"] if n.startswith("kl_layer"))
    kl = [run.signal(f"kl_layer{i}", "planner") for i in range(1, layers + 1)]
    steps = len(theta)
    out = []
    for k, a in enumerate(attempts):
        ticks = slice(a.start * every, (a.start + duration) * every)
        period = slice(a.start, a.start + duration)
        end = attempts[k + 1].start if k + 1 < len(attempts) else steps
        success = None
        if a.transition is not None and a.release is not None:
            after = classify(theta[a.release : end], spec, classifier)
            success = any(g.pattern == a.target for g in after)
        out.append(
            AttemptMeasures(
                index=a.index,
                start=a.start,
                transition=a.transition,
                trained=a.trained,
                guide_start=a.guide_start,
                release=a.release,
                released_because=a.released_because,
                excess_torque=float(tau[ticks].mean()),
                excess_torque_true=(
                    float(tau_true[ticks].mean()) if tau_true is not None else float("nan")
                ),
                hand_force=float(force[ticks].mean()),
                prediction_error=float(pe[period].mean()),
                kl=[float(k[period].mean()) for k in kl],
                success=success,
                note=a.note,
            )
        )
    return out


def _optional(run: Run, name: str) -> np.ndarray | None:
    return run.signal(name) if name in run.meta["tables"]["ticks"]["signals"] else None
