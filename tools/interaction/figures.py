"""Figures like the paper's: the time development around an induced transition, the
per-condition comparison of the time-averaged measures, and their means with 95 % intervals
over sessions, per model and pooled."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from torobo.controllers.recording.recorder import load_run
from torobo.tools.interaction.metrics import excess_torque
from torobo.tools.interaction.session_tests import SUCCESS
from torobo.tools.interaction.statistics import (
    MIN_TESTED,
    label_of,
    level_label,
    levels_of,
    measures,
)


def comparison(
    rows: list[dict], factor: str, path: Path, title: str, tests: dict | None = None
) -> bool:
    """Box plots of each measure per level of `factor` (w^i for Experiment 1, trained /
    untrained for Experiment 2, any parameter of a sweep), every attempt a dot: filled if it
    succeeded, open if not; n under each level, and brackets with the pairwise tests of
    `tests` (the summary's: Mann-Whitney U, Holm-corrected but for `condition`) as stars or
    n.s., marked illustrative below `MIN_TESTED` attempts per level. False (nothing written)
    when no attempt made a transition."""
    made = [r for r in rows if r["transition"]]
    levels = levels_of(made, factor)
    shown = measures(made) if made else []
    if not shown:
        return False
    fig, axes = plt.subplots(1, len(shown), figsize=(3.2 * len(shown), 3.8), squeeze=False)
    rng = np.random.default_rng(0)
    counts = [sum(1 for r in made if r[factor] == lv) for lv in levels]
    for ax, m in zip(axes[0], shown, strict=True):
        data = [[r[m] for r in made if r[factor] == lv] for lv in levels]
        ax.boxplot(data, showfliers=False)
        for i, lv in enumerate(levels, start=1):
            g = [r for r in made if r[factor] == lv]
            x = i + rng.uniform(-0.12, 0.12, len(g))
            ok = np.array([bool(r["success"]) for r in g])
            y = np.array([r[m] for r in g])
            ax.scatter(x[ok], y[ok], s=12, color="C0", zorder=3)
            ax.scatter(x[~ok], y[~ok], s=14, facecolors="none", edgecolors="C3", zorder=3)
        ticks = [f"{level_label(lv, factor)}\nn={n}" for lv, n in zip(levels, counts, strict=True)]
        ax.set_xticks(range(1, len(levels) + 1), ticks)
        names = {"w": "meta-prior $w^i$", "condition": "transition"}
        ax.set_xlabel(names.get(factor, factor), fontsize=9)
        ax.set_title(label_of(m), fontsize=10)
        _brackets(ax, _pairs(factor, levels, (tests or {}).get(m, {})))
    small = min(counts) < MIN_TESTED
    _save(
        fig,
        path,
        f"{title}: time averages over each attempt "
        "(filled: transition succeeded, open: failed); Mann-Whitney U"
        + (", Holm-corrected" if factor != "condition" else "")
        + ": * p<0.05, ** p<0.01, *** p<0.001"
        + (f" (illustrative only: n < {MIN_TESTED})" if small else ""),
    )
    return True


def intervals(summary: dict, path: Path, title: str) -> bool:
    """The summary's means over the levels of its factor with their 95 % session-bootstrap
    intervals, one panel per interval measure (excess torque, transition force, prediction
    error, KL per layer), and the success rates with their Wilson intervals: each model thin
    and offset, pooled bold; each panel titled with the pooled session test's p (Page's trend
    test in the paper's direction, Wilcoxon's signed-rank test for two levels, Friedman's
    or the two-sided one where no direction is expected); with one model, pooled only (the
    same). False (nothing written) unless
    every model has two sessions or more at every level (no interval otherwise)."""
    factor, levels = summary["factor"], summary["intervals"]["levels"]
    cells = [c for scopes in levels.values() for scope, c in scopes.items() if scope != "pooled"]
    if not cells or any(c["sessions"] < 2 for c in cells):
        return False
    first = next(iter(levels.values()))["pooled"]
    shown = [m for m in first if isinstance(first[m], dict) and "mean" in first[m]]
    models = sorted({s for scopes in levels.values() for s in scopes if s != "pooled"})
    panels = [*shown, SUCCESS]
    cols = 3
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    x = np.arange(len(levels))
    offsets = np.linspace(-0.22, 0.22, len(models)) if len(models) > 1 else np.zeros(1)
    pooled_tests = summary.get("session_tests", {}).get("pooled", {})
    for ax, m in zip(axes.flat, panels, strict=False):
        key = ("rate", "low", "high") if m == SUCCESS else ("mean", "low", "high")
        for i, scope in enumerate([*models, "pooled"] if len(models) > 1 else ["pooled"]):
            v = np.array(
                [
                    [levels[lv][scope][m][k] for k in key] if scope in levels[lv] else [np.nan] * 3
                    for lv in levels
                ]
            ).reshape(-1, 3)
            bold = scope == "pooled"
            err = np.abs(v[:, 1:].T - v[:, 0])
            ax.errorbar(
                x + (0.0 if bold else offsets[i]),
                v[:, 0],
                yerr=err,
                fmt="s-" if bold else "o-",
                color="k" if bold else f"C{i}",
                lw=2.2 if bold else 0.9,
                ms=6 if bold else 3.5,
                capsize=4 if bold else 2,
                alpha=1.0 if bold else 0.75,
                label=scope if len(models) > 1 else f"{scope} (= {models[0]})",
                zorder=3 if bold else 2,
            )
        ax.set_xticks(x, [_tick(lv, factor, levels[lv]["pooled"]["sessions"]) for lv in levels])
        ax.set_xlim(-0.5, len(levels) - 0.5)
        what = "success rate [Wilson]" if m == SUCCESS else label_of(m)
        ax.set_title(f"{what}\n{_pooled_p(pooled_tests.get(m, {}))}", fontsize=9)
        ax.tick_params(labelsize=8)
    for ax in axes.flat[len(panels) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="best")
    _save(
        fig,
        path,
        f"{title}: means with 95 % intervals over sessions (bootstrap; success rate: Wilson), "
        "per model (thin) and pooled (bold); p: pooled test over (model, seed) blocks",
    )
    return True


def _save(fig, path: Path, suptitle: str) -> None:
    """A figure of panels under its title, written to `path` and closed."""
    fig.suptitle(suptitle, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _tick(level: str, factor: str, sessions: int) -> str:
    """A level as the x axis names it, with its sessions (pooled)."""
    try:
        name = level_label(float(level), factor)
    except ValueError:
        name = level
    return f"{name}\n{sessions} sessions"


def _pooled_p(tests: dict) -> str:
    """The pooled session test of a measure to print: the one-sided one where there is one
    (Page's, Wilcoxon's), else the two-sided one; `no test` without."""
    named = {k: v for k, v in tests.items() if isinstance(v, dict) and "p" in v}
    if not named:
        return "no test over sessions"
    name = next((k for k in named if k not in ("wilcoxon", "friedman")), next(iter(named)))
    words = name.replace("page_trend", "Page").replace("wilcoxon", "Wilcoxon")
    words = words.replace("friedman", "Friedman").replace("_", " ")
    p = named[name]["p"]
    return f"{words}: p={'n/a' if np.isnan(p) else f'{p:.2g}'}, {tests['blocks']} blocks"


def _pairs(factor: str, levels: list, tests: dict) -> list[tuple[int, int, float]]:
    """(left, right, p) of the pairwise tests of one measure, positions from 1."""
    if factor == "condition":
        p = tests.get("mann_whitney_u", {}).get("p")
        ok = p is not None and {"trained", "untrained"} <= set(levels)
        return [(levels.index("trained") + 1, levels.index("untrained") + 1, p)] if ok else []
    at = {level_label(lv, factor): i for i, lv in enumerate(levels, start=1)}
    out = []
    for key, p in tests.get("mann_whitney_holm", {}).items():
        a, b = key.split(" vs ")
        out.append((at[a], at[b], p))
    return out


def _stars(p: float) -> str:
    return next((s for s, bound in (("***", 1e-3), ("**", 1e-2), ("*", 0.05)) if p < bound), "n.s.")


def _brackets(ax: plt.Axes, pairs: list[tuple[int, int, float]]) -> None:
    """A bracket over each pair with its stars, stacked above the data."""
    if not pairs:
        return
    lo, hi = ax.get_ylim()
    step = 0.08 * (hi - lo)
    for k, (a, b, p) in enumerate(sorted(pairs, key=lambda x: x[1] - x[0])):
        y = hi + k * step
        ax.plot([a, a, b, b], [y - 0.3 * step, y, y, y - 0.3 * step], color="0.3", lw=0.8)
        ax.text((a + b) / 2, y, _stars(p), ha="center", va="bottom", fontsize=7)
    ax.set_ylim(lo, hi + (len(pairs) + 0.5) * step)


def time_development(
    sessions: Path, rows: list[dict], factor: str, path: Path, duration: int
) -> bool:
    """One induced transition per level of `factor` (the first that succeeded, else the
    first made), like the paper's figure: observed and predicted angles of the planner
    joints (one row per arm), KL per layer, prediction error and excess torque against
    planner steps, on axes shared across the levels. Shaded: the attempt's transition
    period and the error regression's past window at the release; dashed lines: the onsets
    of the excess torque, prediction error and KL, and the prediction's shift
    (`torobo.tools.interaction.events`). False (nothing written) when no attempt made a
    transition."""
    picks = _representatives(rows, factor)
    if not picks:
        return False
    fig, axes = plt.subplots(
        5, len(picks), figsize=(4.4 * len(picks), 10.0), squeeze=False, sharex="col", sharey="row"
    )
    for col, (title, folder, r) in enumerate(picks):
        run = load_run(sessions / folder)
        theta = run.signal("theta", "planner")
        theta_bar = run.signal("theta_bar", "planner")
        pe = run.signal("prediction_error", "planner")
        layers = sorted(
            (n for n in run.meta["tables"]["planner"]["signals"] if n.startswith("kl_layer")),
            key=lambda n: int(n[8:]),
        )
        kls = [run.signal(n, "planner") for n in layers]
        window = int(run.meta["session"]["window"])
        every = int(run.meta["planner_every_ticks"])
        names = run.meta["planner_joints"]
        tau = excess_torque(run)[: len(theta) * every].reshape(-1, every).mean(axis=1)
        lo, hi = max(0, r["start"] - 40), min(len(theta), r["start"] + duration + 40)
        k = np.arange(lo, hi)
        ax = axes[:, col]
        for row, arm in enumerate(("left_arm", "right_arm")):
            for j, name in enumerate(names):
                if not name.startswith(arm):
                    continue
                color = f"C{j}"
                joint = name.split("/")[-1]
                ax[row].plot(k, theta[lo:hi, j], ":", color=color, label=f"{joint} observed")
                ax[row].plot(
                    k + 1, theta_bar[lo:hi, j], "-", color=color, label=f"{joint} predicted"
                )
            ax[row].set_ylabel(f"{arm} [rad]")
        for i, kl in enumerate(kls):
            color = ("C1", "#a0522d", "#5c3317")[min(i, 2)]
            ax[2].plot(k, kl[lo:hi], color=color, label=f"layer {i + 1}")
        ax[2].set_ylabel("KL [nats]")
        ax[3].plot(k, pe[lo:hi], color="C2")
        ax[3].set_ylabel("prediction error [nats]")
        ax[4].plot(k, tau[lo:hi], color="k")
        ax[4].set_ylabel(f"excess torque, 2-norm\nof {len(names)} joints [N m]")
        ax[4].set_xlabel("planner step (0.1 s)")
        ax[0].set_title(title, fontsize=10)
        release = r["release"] if r["release"] is not None else r["start"] + duration
        for a in ax:
            a.axvspan(r["start"], r["start"] + duration, color="C0", alpha=0.08)
            a.axvspan(release - window, release, color="0.5", alpha=0.25)
            for event, color in ONSET_COLORS.items():
                at = r.get(f"onset_{event}")
                if at is not None and r["guide_start"] is not None:
                    a.axvline(r["guide_start"] + at, color=color, ls="--", lw=0.9)
        if col == 0:
            ax[0].legend(fontsize=6, loc="upper right", ncol=2)
            ax[1].legend(fontsize=6, loc="upper right", ncol=2)
            ax[2].legend(fontsize=7, loc="upper right")
    handles = [
        Patch(color="C0", alpha=0.15, label="transition period (100 steps)"),
        Patch(color="0.5", alpha=0.4, label="past window at the release"),
        *(Line2D([], [], color=c, ls="--", label=f"onset: {e}") for e, c in ONSET_COLORS.items()),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


ONSET_COLORS = {
    "excess_torque": "k",
    "prediction_error": "C2",
    "kl_layer1": "C1",
    "prediction": "C0",
}


def _representatives(rows: list[dict], factor: str) -> list[tuple[str, str, dict]]:
    out = []
    for level in levels_of(rows, factor):
        g = [r for r in rows if r[factor] == level and r["transition"]]
        if not g:
            continue
        pick = next((r for r in g if r["success"]), g[0])
        state = "succeeded" if pick["success"] else "failed"
        arrow = f"{pick['source']} -> {pick['target']}"
        title = f"{arrow} ({pick['condition']}, w={pick['w']:g}, {state})"
        if factor not in ("w", "condition"):
            title = f"{level_label(level, factor)}: {title}"
        out.append((title, pick["session"], pick))
    return out
