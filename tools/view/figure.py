"""`torobo view RUN`: one figure of any run folder, against robot time [s]: each planner
joint observed, targeted and predicted; KL per layer and the prediction error (a PV-RNN run);
the excess torque of the planner joints estimated and true; an interaction session's attempts
shaded, with a legend for every band."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from torobo.controllers.recording.recorder import Run, load_run
from torobo.tools.interaction.metrics import excess_torque
from torobo.tools.view.series import planner_layers, series

BANDS = {
    "transition": ("C0", 0.08, "attempt's transition period"),
    "guided": ("C1", 0.15, "experimenter guiding (grip to release)"),
}


def run_figure(folder: str | Path, path: str | Path) -> Path:
    """Draw the run in `folder` into `path` (PNG, or any format matplotlib writes)."""
    run = load_run(folder, control=True)
    joints = list(run.meta["planner_joints"])
    layers = planner_layers(run, "kl_layer")
    pvrnn = bool(layers) and run.has("prediction_error", "planner")
    rows = len(joints) + (2 if pvrnn else 0) + 1
    fig, axes = plt.subplots(rows, 1, figsize=(10, 1.7 * rows + 0.8), sharex=True, squeeze=False)
    ax = list(axes[:, 0])
    observed = series(run, "q", joints)
    target = series(run, "target", joints)
    planned = run.planner is not None and len(run.planner) > 0
    for j, name in enumerate(joints):
        a = ax[j]
        if observed is not None:
            a.plot(observed[0], observed[1][:, j], color="k", lw=1.0, label="observed q")
        if target is not None:
            a.plot(target[0], target[1][:, j], color="C2", lw=0.9, ls="--", label="target")
        if planned:
            t = run.signal("time", "planner")
            a.step(
                t,
                run.signal("theta_bar", "planner")[:, j],
                where="post",
                color="C3",
                lw=0.9,
                label="predicted (planner output)",
            )
        a.set_ylabel(f"{name}\n[rad]", fontsize=8)
    ax[0].legend(fontsize=7, loc="upper right", ncol=3)
    row = len(joints)
    if pvrnn:
        t = run.signal("time", "planner")
        for i, name in enumerate(layers):
            ax[row].plot(t, run.signal(name, "planner"), color=f"C{4 + i}", label=f"layer {i + 1}")
        ax[row].set_ylabel("KL [nats]", fontsize=8)
        ax[row].legend(fontsize=7, loc="upper right")
        ax[row + 1].plot(t, run.signal("prediction_error", "planner"), color="C2")
        ax[row + 1].set_ylabel("prediction\nerror [nats]", fontsize=8)
        row += 2
    _torque(run, ax[row], joints)
    ax[-1].set_xlabel("robot time [s]")
    handles = _attempts(run, ax)
    level = run.meta.get("recording", "full")
    title = f"{Path(folder).name}: planner {_planner_name(run)}, {level} recording"
    fig.suptitle(title, fontsize=10)
    if handles:
        fig.legend(
            handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False
        )
    fig.tight_layout(rect=(0, 0.03 if handles else 0, 1, 1))
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _torque(run: Run, a: plt.Axes, joints: list[str]) -> None:
    """|excess torque| over the planner joints [N m]: the estimate (low-passed as the measures
    take it) and, in simulation, the true external torque."""
    estimate = series(run, "tau_ext", joints)
    if estimate is not None and run.has("tau_ext", "ticks"):
        a.plot(
            estimate[0], excess_torque(run), color="k", lw=1.0, label="estimated (5 Hz low-pass)"
        )
    truth = series(run, "tau_ext_true", joints)
    if truth is not None:
        a.plot(
            truth[0],
            np.linalg.norm(truth[1], axis=1),
            color="C3",
            lw=0.8,
            alpha=0.8,
            label="true (simulation)",
        )
    a.set_ylabel(f"excess torque, 2-norm\nof {len(joints)} joints [N m]", fontsize=8)
    a.legend(fontsize=7, loc="upper right")


def _attempts(run: Run, ax: list[plt.Axes]) -> list[Patch]:
    """Shade an interaction session's attempts (session.json beside the run); the legend's
    handles of the bands drawn."""
    path = run.folder / "session.json"
    if not path.is_file() or run.planner is None or not len(run.planner):
        return []
    session = json.loads(path.read_text())
    duration = int(session["settings"]["schedule"]["duration"])
    t = run.signal("time", "planner")
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.1

    def at(k: int) -> float:
        return float(t[k]) if k < len(t) else float(t[-1] + (k - len(t) + 1) * step)

    drawn = set()
    for attempt in session["attempts"]:
        if attempt["transition"] is None:
            continue
        spans = {"transition": (attempt["start"], attempt["start"] + duration)}
        if attempt["guide_start"] is not None and attempt["release"] is not None:
            spans["guided"] = (attempt["guide_start"], attempt["release"])
        for band, (lo, hi) in spans.items():
            color, alpha, _ = BANDS[band]
            for a in ax:
                a.axvspan(at(lo), at(hi), color=color, alpha=alpha, lw=0)
            drawn.add(band)
        ax[0].annotate(
            f"{attempt['source']} -> {attempt['target']}",
            (at(attempt["start"]), 1),
            xycoords=("data", "axes fraction"),
            fontsize=7,
            va="bottom",
        )
    return [
        Patch(color=c, alpha=2 * al, label=text) for b, (c, al, text) in BANDS.items() if b in drawn
    ]


def _planner_name(run: Run) -> str:
    planner = run.meta.get("planner", "?")
    return planner.get("name", "?") if isinstance(planner, dict) else str(planner)


def space_figure(folder: str | Path, path: str | Path, frames: int = 6) -> Path:
    """What the rerun view shows in 3D, as one still figure: the arms (planner joints to the
    hands, from the recorded angles) at `frames` instants of the run with the experimenter's
    hand forces as arrows, and per layer the PV-RNN's d projected by PCA to 3 dimensions
    (the paper's appendix), coloured by time, the guided stretches drawn thick."""
    from torobo.tools.view.stream import ARROW_M_PER_N, kinematics_of, latent_pca

    run = load_run(folder, control=True)
    layers = planner_layers(run, "d_layer")
    fig = plt.figure(figsize=(4.6 * (1 + len(layers)), 4.6))
    ax = fig.add_subplot(1, 1 + len(layers), 1, projection="3d")
    q = series(run, "q")
    if q is not None:
        kin = kinematics_of(run)
        force, hand = series(run, "experimenter.force"), series(run, "experimenter.hand")
        times = np.linspace(q[0][0], q[0][-1], frames)
        colors = plt.cm.viridis(np.linspace(0, 1, frames))
        for t, color in zip(times, colors, strict=True):
            i = min(np.searchsorted(q[0], t), len(q[0]) - 1)
            chains = kin.place(q[1][i])[1]
            for chain in chains:
                ax.plot(*chain.T, "-o", color=color, ms=3, lw=1.5)
            if force is not None and hand is not None:
                k = min(np.searchsorted(force[0], t), len(force[0]) - 1)
                f = force[1][k].reshape(2, 3) * ARROW_M_PER_N
                h = hand[1][k].reshape(2, 3)
                ax.quiver(*h.T, *f.T, color="C3", lw=1.2)
        ax.set_title(
            f"arms at {frames} instants (dark: early); red: hand forces [1 cm/N]", fontsize=8
        )
        ax.set_box_aspect(np.ptp(np.vstack([c for c in chains]), axis=0) + 0.05)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
    t = run.signal("time", "planner") if layers else None
    guided = _guided(run, len(t)) if t is not None else None
    for n, name in enumerate(layers, start=2):
        xyz = latent_pca(run.signal(name, "planner"))
        a = fig.add_subplot(1, 1 + len(layers), n, projection="3d")
        a.scatter(*xyz.T, c=t, cmap="viridis", s=2)
        if guided is not None and guided.any():
            a.scatter(*xyz[guided].T, color="k", marker="x", s=8, lw=0.6, label="guided")
            a.legend(fontsize=7, loc="upper right")
        a.set_title(f"PV-RNN d, layer {name[7:]}: PCA to 3 dimensions (colour: time)", fontsize=8)
        a.set_xlabel("PC 1")
        a.set_ylabel("PC 2")
        a.set_zlabel("PC 3")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _guided(run: Run, steps: int) -> np.ndarray | None:
    """Per planner step, whether an interaction session's experimenter was guiding."""
    path = run.folder / "session.json"
    if not path.is_file():
        return None
    out = np.zeros(steps, dtype=bool)
    for a in json.loads(path.read_text())["attempts"]:
        if a["guide_start"] is not None and a["release"] is not None:
            out[a["guide_start"] : a["release"]] = True
    return out
