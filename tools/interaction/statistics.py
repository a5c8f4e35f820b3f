"""The statistics of an experiment's attempts: per-condition means and standard deviations,
per-model means, and the tests the paper's findings are checked with; the measures' names and
labels; the summary as a plain table."""

from __future__ import annotations

import itertools

import numpy as np
from scipy import stats

BASE_MEASURES = ("excess_torque", "prediction_error")
EXTRA_MEASURES = ("excess_torque_true", "hand_force", "transition_force", "peak_force")
LABELS = {
    "excess_torque": "excess torque [N m]",
    "excess_torque_true": "applied torque (truth) [N m]",
    "hand_force": "hand force [N]",
    "transition_force": "hand force of the transition [N]",
    "peak_force": "peak hand force of the transition [N]",
    "prediction_error": "prediction error [nats]",
}
FOLLOW_CYCLES = 2
"""The prediction counts as following the guidance when it reached the induced pattern within
this many guided cycles."""
EVENTS = ("prediction_error", "kl_layer1", "prediction")
"""The onsets whose lag after the excess torque's is summarised (the paper's order)."""
DIRECTION = {"excess_torque": 1, "prediction_error": 1}
"""The paper's finding (1): larger w^i, more excess torque and prediction error (+1), and less
KL divergence in every layer (-1)."""


def measures(rows: list[dict]) -> list[str]:
    """The measures of a table: excess torque, prediction error and the KL of each layer."""
    kl = sorted((k for k in rows[0] if k.startswith("kl_layer")), key=lambda k: int(k[8:]))
    return [*BASE_MEASURES, *kl] if rows else list(BASE_MEASURES)


def label_of(measure: str) -> str:
    if measure.startswith("kl_layer"):
        bottom = " (bottom)" if measure == "kl_layer1" else ""
        return f"KL layer {measure[8:]}{bottom} [nats]"
    return LABELS[measure]


def direction(measure: str, experiment: int = 1) -> int:
    """The paper's direction of a measure: Experiment 1, +1 if it grows with w^i, -1 for the
    KL divergences, which shrink with w^i; Experiment 2, +1 for every measure (untrained
    transitions take more torque and have larger prediction errors and KL)."""
    return DIRECTION.get(measure, -1) if experiment == 1 else 1


FACTORS = {1: "w", 2: "condition"}
"""The factor each of the paper's experiments varies."""


def levels_of(rows: list[dict], factor: str) -> list:
    """The values of `factor` in `rows`, sorted (numbers before texts)."""
    return sorted({r[factor] for r in rows}, key=lambda v: (isinstance(v, str), v))


def summarize(rows: list[dict], factor: str) -> dict:
    """Per level of `factor` (any parameter of the attempts' table: `w`, `condition`,
    `stiffness`, `experimenter`, ...), the mean and standard deviation of every measure over
    the attempts made, the success counts, each model's means, and the tests: for
    `condition` (Experiment 2), two-sided Mann-Whitney U trained vs untrained (and
    untrained greater) and Fisher's exact test on the successes; for a numeric factor
    (Experiment 1's w^i), Kruskal-Wallis across the levels, pairwise two-sided Mann-Whitney
    U with Holm's correction, Spearman's rank correlation with the factor, and Friedman's
    test on the models' means (models as blocks); for another factor, Kruskal-Wallis and
    the pairwise tests.

    The pooled tests treat the attempts as independent samples, though attempts of one
    session follow one another and share a model; the per-model means and Friedman's test
    show whether an effect holds model by model."""
    made = [r for r in rows if r["transition"]]
    levels = levels_of(made, factor)
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in levels)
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
        if factor == "condition":
            trained = samples[levels.index("trained")]
            untrained = samples[levels.index("untrained")]
            u = stats.mannwhitneyu(trained, untrained)
            greater = stats.mannwhitneyu(untrained, trained, alternative="greater")
            tests[m] = {
                "mann_whitney_u": {"U": float(u.statistic), "p": float(u.pvalue)},
                "mann_whitney_untrained_greater": {
                    "U": float(greater.statistic),
                    "p": float(greater.pvalue),
                },
            }
            continue
        h = stats.kruskal(*samples)
        pairs = [(a, b) for i, a in enumerate(levels) for b in levels[i + 1 :]]
        raw = [stats.mannwhitneyu(*(samples[levels.index(x)] for x in p)).pvalue for p in pairs]
        tests[m] = {
            "kruskal_wallis": {"H": float(h.statistic), "p": float(h.pvalue)},
            "mann_whitney_holm": {
                f"{level_label(a, factor)} vs {level_label(b, factor)}": p
                for (a, b), p in zip(pairs, _holm(raw), strict=True)
            },
        }
        if not numeric:
            continue
        rho = stats.spearmanr([r[factor] for r in made], [r[m] for r in made])
        tests[m]["spearman_vs_" + factor] = {"rho": float(rho.statistic), "p": float(rho.pvalue)}
        blocks = [[per_model[md].get(str(lv), {}).get(m) for lv in levels] for md in models]
        if len(levels) >= 3 and len(models) >= 2 and all(None not in b for b in blocks):
            f = stats.friedmanchisquare(*np.array(blocks).T)
            tests[m]["friedman_over_model_means"] = {
                "chi2": float(f.statistic),
                "p": float(f.pvalue),
            }
    if factor == "condition" and {"trained", "untrained"} <= set(levels):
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
        "factor": factor,
        "sessions": len({r["session"] for r in rows}),
        "attempts": len(rows),
        "skipped": [
            {"session": r["session"], "start": r["start"], "note": r["note"]}
            for r in rows
            if not r["transition"]
        ],
        "conditions": table,
        "per_model_means": per_model,
        "tests": tests,
        "order": (
            _order(factor, levels, per_model, names)
            if made and (numeric or factor == "condition")
            else {}
        ),
        "follow": {str(lv): _follow(g) for lv, g in groups.items()},
        "event_lags": _event_lags(made),
    }


def level_label(value: object, factor: str) -> str:
    """A level as the tables and figures name it: `w=0.01`, `trained`."""
    return f"{factor}={value:g}" if isinstance(value, int | float) else str(value)


def _order(factor: str, levels: list, per_model: dict, names: list[str]) -> dict:
    """Whether each model's means order the levels as the paper found (a numeric factor:
    increasing, as w^i; `condition`: trained, then untrained), per measure and in every
    model."""
    if factor == "condition":
        levels = ["trained", "untrained"]
    out = {}
    for m in names:
        if m in EXTRA_MEASURES:
            continue
        sign = direction(m, 2 if factor == "condition" else 1)
        models = {}
        for model, means in per_model.items():
            values = [means.get(str(lv), {}).get(m) for lv in levels]
            if None in values:
                continue
            models[model] = bool(all(sign * (b - a) > 0 for a, b in itertools.pairwise(values)))
        out[m] = {"direction": sign, "per_model": models, "all_models": all(models.values())}
    return out


def _follow(rows: list[dict]) -> dict:
    """How many attempts' predictions reached the induced pattern within FOLLOW_CYCLES."""
    cycles = [r["follow_cycles"] for r in rows]
    within = sum(1 for c in cycles if c is not None and c <= FOLLOW_CYCLES)
    return {
        "attempts": len(rows),
        f"within_{FOLLOW_CYCLES}_cycles": within,
        "share": within / len(rows) if rows else float("nan"),
        "never": sum(1 for c in cycles if c is None),
    }


def _event_lags(rows: list[dict]) -> dict:
    """The median lag [planner steps] of each event's onset after the excess torque's, over
    the attempts that had both; and how often the event came first."""
    out = {}
    for event in EVENTS:
        lags = [
            r[f"onset_{event}"] - r["onset_excess_torque"]
            for r in rows
            if r.get(f"onset_{event}") is not None and r.get("onset_excess_torque") is not None
        ]
        out[event] = {
            "median_steps_after_excess_torque": float(np.median(lags)) if lags else float("nan"),
            "attempts": len(lags),
            "before_excess_torque": int(sum(1 for x in lags if x < 0)),
        }
    return out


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


MIN_TESTED = 10
"""Fewer attempts per condition than this and the tests are marked illustrative."""


def summary_text(summary: dict, tests: bool = True) -> str:
    """The summary as a plain table for the terminal, with n per condition; `tests`: also
    the tests, marked illustrative where a condition has fewer than `MIN_TESTED` attempts."""
    factor = summary["factor"]
    rows = list(summary["conditions"].values())
    shown = [m for m in (rows[0] if rows else {}) if m in BASE_MEASURES or m.startswith("kl_")]
    lines = [
        f"{factor:>10} {'succeeded':>10} " + " ".join(f"{label_of(m)[:22]:>24}" for m in shown)
    ]
    for level, row in summary["conditions"].items():
        cells = " ".join(f"{row[m]['mean']:>12.4g} +- {row[m]['sd']:<8.3g}" for m in shown)
        lines.append(f"{level:>10} {row['succeeded']:>4}/{row['attempts']:<5} {cells}")
    if not tests or not summary["tests"]:
        return "\n".join(lines)
    n = min(row["attempts"] for row in summary["conditions"].values())
    if n < MIN_TESTED:
        lines.append(f"tests (illustrative only: n = {n} attempts in the smallest condition)")
    for m, t in summary["tests"].items():
        parts = []
        for name, v in t.items():
            if name == "mann_whitney_holm":
                parts += [f"{k}: p={p:.3g}" for k, p in v.items()]
            else:
                parts.append(f"{name} " + ", ".join(f"{k}={x:.3g}" for k, x in v.items()))
        lines.append(f"  {m}: " + "; ".join(parts))
    return "\n".join(lines)
