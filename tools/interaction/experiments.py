"""The paper's Experiments 1 and 2 as grids of sessions, their per-attempt table, summary,
statistical tests and figures.

Experiment 1: every model x w^i in {0.01, 0.05, 0.1} x one session of 10 trained attempts.
Experiment 2: w^i = 0.01, every model x {trained, untrained} x one session of 10 attempts.
"""

from __future__ import annotations

import csv
import datetime
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy import stats

from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.metrics import AttemptMeasures, measure
from torobo.tools.interaction.session import SessionSettings, load_session_model, run_session

BASE_MEASURES = ("excess_torque", "prediction_error")
EXTRA_MEASURES = ("excess_torque_true", "hand_force")
LABELS = {
    "excess_torque": "excess torque [N m]",
    "excess_torque_true": "applied torque (truth) [N m]",
    "hand_force": "hand force [N]",
    "prediction_error": "prediction error",
}


def measures(rows: list[dict]) -> list[str]:
    """The measures of a table: excess torque, prediction error and the KL of each layer."""
    kl = sorted((k for k in rows[0] if k.startswith("kl_layer")), key=lambda k: int(k[8:]))
    return [*BASE_MEASURES, *kl] if rows else list(BASE_MEASURES)


def label_of(measure: str) -> str:
    if measure.startswith("kl_layer"):
        return f"KL layer {measure[8:]}" + (" (bottom)" if measure == "kl_layer1" else "")
    return LABELS[measure]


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


def session_key(model_name: str, w: float, condition: str) -> str:
    """The folder name of a session in an experiment's `sessions/`."""
    return f"{model_name}_w{w:g}_{condition}"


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


def run_experiment(
    experiment: int,
    conditions: list[Condition],
    base: SessionSettings,
    out: str | Path,
    progress: Callable[[str], None] = print,
    extra_hooks: Callable[[int, object, object], list] | None = None,
) -> dict:
    """Run every session, measure the attempts and write attempts.csv (after every session,
    so that an interrupted experiment keeps what it measured), then summary.json (means,
    standard deviations, tests) and the figures into `out`. A model's sessions all use the
    seed base.seed + its index. `extra_hooks(index, robot, experimenter)` may add loop hooks
    to session `index`. Every model is checked before the first session runs."""
    out = Path(out)
    config = base.robot_config()
    for model in dict.fromkeys(c.model for c in conditions):
        load_session_model(model, config)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    t0 = time.perf_counter()
    for i, c in enumerate(conditions):
        seed = base.seed + c.model_index
        settings = replace(base, model=c.model, w=c.w, condition=c.condition, seed=seed)
        progress(f"[{i + 1}/{len(conditions)}] {c.key} (seed {settings.seed}) ...")
        hooks = (lambda r, e, i=i: extra_hooks(i, r, e)) if extra_hooks else None
        result = run_session(settings, out / "sessions" / c.key, extra_hooks=hooks)
        if result.run.status != "completed":
            progress(f"  session ended early: {result.run.status}: {result.run.reason}")
        done = [
            {"model": c.model_name, "w": c.w, "condition": c.condition, **m.as_row()}
            for m in measure(result.folder, result.attempts, result.spec, base.schedule.duration)
        ]
        rows += done
        write_csv(rows, out / "attempts.csv")
        progress(f"  {_brief(done)}; {time.perf_counter() - t0:.0f} s so far")
    summary = summarize(experiment, rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    from torobo.tools.interaction import figures  # matplotlib only when figures are drawn

    figures.comparison(experiment, rows, out / f"experiment{experiment}.png")
    figures.time_development(
        out / "sessions", rows, out / "time_development.png", base.schedule.duration
    )
    return summary


def stamped(name: str) -> Path:
    """A new output folder `out/<name>-<date>-<time>` (runs never overwrite each other)."""
    return Path("out") / f"{name}-{datetime.datetime.now():%Y%m%d-%H%M%S}"


def _brief(rows: list[dict]) -> str:
    made = [r for r in rows if r["transition"]]
    ok = sum(bool(r["success"]) for r in made)
    tau = np.mean([r["excess_torque"] for r in made]) if made else float("nan")
    return f"{ok}/{len(made)} transitions succeeded, mean excess torque {tau:.2f} N m"


def write_csv(rows: list[dict], path: Path) -> None:
    if not rows:
        path.write_text("")
        return
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def summarize(experiment: int, rows: list[dict]) -> dict:
    """Per-condition mean and standard deviation of every measure over the attempts made, the
    success counts, each model's means, and the tests: Experiment 1, Kruskal-Wallis across w,
    pairwise two-sided Mann-Whitney U with Holm's correction, Spearman's rank correlation with
    w, and Friedman's test on the models' means (models as blocks); Experiment 2, two-sided
    Mann-Whitney U trained vs untrained and Fisher's exact test on the successes.

    The pooled tests treat the attempts as independent samples, though attempts of one
    session follow one another and share a model; the per-model means and Friedman's test
    show whether an effect holds model by model."""
    made = [r for r in rows if r["transition"]]
    factor = "w" if experiment == 1 else "condition"
    levels = sorted({r[factor] for r in made}, key=lambda v: (isinstance(v, str), v))
    names = [*measures(made), *EXTRA_MEASURES] if made else []
    groups = {lv: [r for r in made if r[factor] == lv] for lv in levels}
    models = sorted({r["model"] for r in made})
    per_model = {
        model: {
            str(lv): {m: float(np.mean([r[m] for r in g if r["model"] == model])) for m in names}
            for lv, g in groups.items()
            if any(r["model"] == model for r in g)
        }
        for model in models
    }
    table = {}
    for lv, g in groups.items():
        table[str(lv)] = {
            "attempts": len(g),
            "succeeded": int(sum(bool(r["success"]) for r in g)),
            **{m: _mean_sd([r[m] for r in g]) for m in names},
        }
    tests: dict[str, dict] = {}
    for m in names:
        samples = [np.array([r[m] for r in groups[lv]]) for lv in levels]
        if any(len(s) < 2 for s in samples) or len(samples) < 2:
            continue
        if experiment == 1:
            h = stats.kruskal(*samples)
            rho = stats.spearmanr([r["w"] for r in made], [r[m] for r in made])
            pairs = [(a, b) for i, a in enumerate(levels) for b in levels[i + 1 :]]
            raw = [stats.mannwhitneyu(*(samples[levels.index(x)] for x in p)).pvalue for p in pairs]
            tests[m] = {
                "kruskal_wallis": {"H": float(h.statistic), "p": float(h.pvalue)},
                "spearman_vs_w": {"rho": float(rho.statistic), "p": float(rho.pvalue)},
                "mann_whitney_holm": {
                    f"w={a:g} vs w={b:g}": p for (a, b), p in zip(pairs, _holm(raw), strict=True)
                },
            }
            blocks = [[per_model[md].get(str(lv), {}).get(m) for lv in levels] for md in models]
            if len(levels) >= 3 and len(models) >= 2 and all(None not in b for b in blocks):
                f = stats.friedmanchisquare(*np.array(blocks).T)
                tests[m]["friedman_over_model_means"] = {
                    "chi2": float(f.statistic),
                    "p": float(f.pvalue),
                }
        else:
            u = stats.mannwhitneyu(
                samples[levels.index("trained")], samples[levels.index("untrained")]
            )
            tests[m] = {"mann_whitney_u": {"U": float(u.statistic), "p": float(u.pvalue)}}
    if experiment == 2 and {"trained", "untrained"} <= set(levels):
        t, u = table["trained"], table["untrained"]
        odds = stats.fisher_exact(
            [
                [t["succeeded"], t["attempts"] - t["succeeded"]],
                [u["succeeded"], u["attempts"] - u["succeeded"]],
            ]
        )
        tests["success"] = {
            "fisher_exact": {"odds_ratio": float(odds.statistic), "p": float(odds.pvalue)}
        }
    return {
        "experiment": experiment,
        "factor": factor,
        "sessions": len({(r["model"], r["w"], r["condition"]) for r in rows}),
        "attempts": len(rows),
        "skipped": [
            {
                "model": r["model"],
                "w": r["w"],
                "condition": r["condition"],
                "start": r["start"],
                "note": r["note"],
            }
            for r in rows
            if not r["transition"]
        ],
        "conditions": table,
        "per_model_means": per_model,
        "tests": tests,
    }


def _mean_sd(values: list[float]) -> dict[str, float]:
    x = np.asarray(values, dtype=float)
    return {"mean": float(x.mean()), "sd": float(x.std(ddof=1)) if x.size > 1 else float("nan")}


def _holm(p: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the input order."""
    order = np.argsort(p)
    adjusted = np.empty(len(p))
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p) - rank) * p[i]))
        adjusted[i] = running
    return [float(x) for x in adjusted]


def summary_text(summary: dict) -> str:
    """The summary as a plain table for the terminal."""
    factor = summary["factor"]
    rows = list(summary["conditions"].values())
    shown = [m for m in (rows[0] if rows else {}) if m in BASE_MEASURES or m.startswith("kl_")]
    lines = [
        f"{factor:>10} {'succeeded':>10} " + " ".join(f"{label_of(m)[:22]:>24}" for m in shown)
    ]
    for level, row in summary["conditions"].items():
        cells = " ".join(f"{row[m]['mean']:>12.4g} +- {row[m]['sd']:<8.3g}" for m in shown)
        lines.append(f"{level:>10} {row['succeeded']:>4}/{row['attempts']:<5} {cells}")
    for m, t in summary["tests"].items():
        parts = []
        for name, v in t.items():
            if name == "mann_whitney_holm":
                parts += [f"{k}: p={p:.3g}" for k, p in v.items()]
            else:
                parts.append(f"{name} " + ", ".join(f"{k}={x:.3g}" for k, x in v.items()))
        lines.append(f"  {m}: " + "; ".join(parts))
    return "\n".join(lines)


__all__ = ["AttemptMeasures", "Condition", "grid", "run_experiment", "summarize", "summary_text"]
