"""The statistics of an experiment's attempts: per-condition means and standard deviations,
per-model means, and the tests the paper's findings are checked with; 95 % intervals over
replicated sessions (Wilson for the success rates, a bootstrap over sessions for the means and
the ratio of two levels' means) and an effect size; the measures' names and labels; the
summary as a plain table."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
from scipy import stats

from torobo.tools.interaction.session_tests import SUCCESS, session_tests, session_tests_text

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

    These pooled tests treat the attempts as independent samples, though attempts of one
    session follow one another and share a model; the per-model means and Friedman's test
    show whether an effect holds model by model. `session_tests` are those whose unit is
    the session, per model and with the model as a block (`session_tests.py`), when every
    model has two sessions or more per level."""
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
    table: dict[str, dict] = {}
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
        "intervals": _intervals(made, factor, levels, numeric),
        "session_tests": session_tests(
            made, factor, levels, interval_measures(made), expected_signs(made, factor)
        ),
    }


def expected_signs(made: list[dict], factor: str) -> dict[str, int]:
    """The direction the session tests test one-sided, per interval measure: the paper's
    (`direction`) for w^i and `condition`, the transition's hand force as the excess torque
    it exerts; none (0: two-sided only) for the success rate, which the paper predicts no
    direction for, and for any other factor."""
    experiment = {"w": 1, "condition": 2}.get(factor)
    signs = {
        m: direction("excess_torque" if m == "transition_force" else m, experiment)
        if experiment
        else 0
        for m in interval_measures(made)
    }
    return {**signs, SUCCESS: 0}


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


CONFIDENCE = 0.95
RESAMPLES = 9999
BOOTSTRAP_SEED = 0
"""The bootstrap's generator seed: a summary's intervals depend on its attempts only."""
BOOTSTRAP = (
    f"percentile, {RESAMPLES} resamples of the sessions (clusters of attempts) within each "
    f"model and level, seed {BOOTSTRAP_SEED}"
)


def wilson(succeeded: int, attempts: int) -> tuple[float, float]:
    """The Wilson score interval of a success rate (without continuity correction, as
    statsmodels' `proportion_confint(method="wilson")`): unlike the normal approximation it
    stays inside [0, 1] and keeps its coverage at rates near 1 and a few dozen attempts, where
    the experiments' success rates are. NaN without an attempt."""
    if attempts == 0:
        return float("nan"), float("nan")
    ci = stats.binomtest(succeeded, attempts).proportion_ci(CONFIDENCE, method="wilson")
    return float(ci.low), float(ci.high)


Clusters = list[list[np.ndarray]]
"""Strata (models) of clusters (sessions) of a measure's values (its attempts)."""


def cluster_bootstrap(
    groups: list[Clusters], combine: Callable[..., np.ndarray] = lambda m: m
) -> tuple[float, float, float]:
    """`combine` of the groups' means over their attempts (one group: its mean; two: e.g.
    their ratio) and its bootstrap interval: (estimate, low, high).

    The resampled unit is a session, not an attempt: a session's attempts follow one another
    on one model state and one experimenter, so they are not independent, and resampling them
    would make the interval too narrow. The sessions are resampled with replacement within
    each stratum (a model at a level), so that every resample keeps the design's models and
    their weights: the model is a block. Percentile, not BCa: BCa's acceleration is a
    jackknife over the sessions, erratic with the few sessions a cell has (--seeds K), and
    the percentile interval needs no more than the resampled statistic. NaN bounds unless
    every stratum has two sessions or more (one session gives no spread between sessions) and
    the estimate is finite (a measure undefined for an attempt is NaN, as in its mean)."""
    strata = [(g, s) for g, group in enumerate(groups) for s in group]
    sums = [np.array([c.sum() for c in s], dtype=float) for _, s in strata]
    counts = [np.array([c.size for c in s], dtype=float) for _, s in strata]

    def statistic(*picks: np.ndarray, axis: int = -1) -> np.ndarray:
        total = [0.0] * len(groups)
        n = [0.0] * len(groups)
        for (g, _), pick, su, co in zip(strata, picks, sums, counts, strict=True):
            i = np.asarray(pick, dtype=int)
            total[g] = total[g] + su[i].sum(axis=axis)
            n[g] = n[g] + co[i].sum(axis=axis)
        return combine(*(t / k for t, k in zip(total, n, strict=True)))

    every = [np.arange(len(s)) for _, s in strata]
    estimate = float(statistic(*every))
    if any(len(s) < 2 for _, s in strata) or not np.isfinite(estimate):
        return estimate, float("nan"), float("nan")
    ci = stats.bootstrap(
        every,
        statistic,
        vectorized=True,
        n_resamples=RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        random_state=np.random.default_rng(BOOTSTRAP_SEED),
    ).confidence_interval
    return estimate, float(ci.low), float(ci.high)


def ratio_of(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x / y, infinite or NaN (no interval) where a mean is 0, without a warning."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.divide(x, y)


def cliffs_delta(x: np.ndarray, y: np.ndarray) -> float:
    """Cliff's delta of x over y, P(x > y) - P(x < y) in [-1, 1] (the rank-biserial
    correlation), from Mann-Whitney's U of x: 2 U / (n_x n_y) - 1."""
    u = stats.mannwhitneyu(x, y).statistic
    return float(2 * u / (len(x) * len(y)) - 1)


def interval_measures(rows: list[dict]) -> list[str]:
    """The measures given with intervals: excess torque, the transition's hand force,
    prediction error and the KL of each layer."""
    if not rows:
        return []
    base, *others = measures(rows)
    return [base, *(["transition_force"] if "transition_force" in rows[0] else []), *others]


def contrast_levels(levels: list, factor: str) -> tuple | None:
    """The levels whose means a ratio and effect size compare (numerator, denominator):
    untrained / trained for `condition`, the largest / the smallest of a numeric factor (w^i
    0.1 / 0.01 in Experiment 1); None for another factor or fewer than two levels."""
    if factor == "condition":
        return ("untrained", "trained") if {"trained", "untrained"} <= set(levels) else None
    return None if len(levels) < 2 else (levels[-1], levels[0])


def _intervals(made: list[dict], factor: str, levels: list, numeric: bool) -> dict:
    """Per level, pooled and per model: the success rate with its Wilson interval and each
    measure's mean with its session bootstrap interval; for the contrast of two levels
    (`contrast_levels`), the ratio of their means with its bootstrap interval and Cliff's
    delta of their attempts. `pooled` stratifies the bootstrap by model; its delta pools the
    attempts of every model, ignoring the model."""
    names = interval_measures(made)
    models = sorted({r["model"] for r in made})

    def clusters(rows: list[dict], m: str) -> Clusters:
        return [
            [
                np.array([r[m] for r in rows if r["model"] == md and r["session"] == s])
                for s in dict.fromkeys(r["session"] for r in rows if r["model"] == md)
            ]
            for md in models
            if any(r["model"] == md for r in rows)
        ]

    def cell(rows: list[dict]) -> dict:
        ok = int(sum(bool(r["success"]) for r in rows))
        low, high = wilson(ok, len(rows))
        means = {m: cluster_bootstrap([clusters(rows, m)]) for m in names}
        return {
            "sessions": len({r["session"] for r in rows}),
            "attempts": len(rows),
            "succeeded": ok,
            "success_rate": {"rate": ok / len(rows), "low": low, "high": high},
            **{m: dict(zip(("mean", "low", "high"), v, strict=True)) for m, v in means.items()},
        }

    scopes = {"pooled": made, **{md: [r for r in made if r["model"] == md] for md in models}}
    out: dict = {
        "confidence": CONFIDENCE,
        "bootstrap": BOOTSTRAP,
        "levels": {
            str(lv): {
                scope: cell(g)
                for scope, rows in scopes.items()
                if (g := [r for r in rows if r[factor] == lv])
            }
            for lv in levels
        },
    }
    pair = contrast_levels(levels, factor) if numeric or factor == "condition" else None
    if pair is None:
        return out
    ratio: dict = {}
    delta: dict = {}
    for scope, rows in scopes.items():
        a, b = ([r for r in rows if r[factor] == lv] for lv in pair)
        if not a or not b:
            continue
        ratio[scope] = {}
        delta[scope] = {}
        for m in names:
            v = cluster_bootstrap([clusters(a, m), clusters(b, m)], ratio_of)
            ratio[scope][m] = dict(zip(("ratio", "low", "high"), v, strict=True))
            delta[scope][m] = cliffs_delta(np.array([r[m] for r in a]), np.array([r[m] for r in b]))
    out["contrast"] = {
        "levels": [str(lv) for lv in pair],
        "label": " / ".join(level_label(lv, factor) for lv in pair),
        "ratio": ratio,
        "cliffs_delta": delta,
    }
    return out


MIN_TESTED = 10
"""Fewer attempts per condition than this and the tests are marked illustrative."""


def summary_text(summary: dict, tests: bool = True) -> str:
    """The summary as a plain table for the terminal, with n per condition, then the 95 %
    intervals per level, pooled and per model, and the contrast's ratios and effect sizes;
    `tests`: also the tests over attempts, marked illustrative where a condition has fewer
    than `MIN_TESTED` attempts, then those over sessions (or why there are none)."""
    factor = summary["factor"]
    rows = list(summary["conditions"].values())
    shown = [m for m in (rows[0] if rows else {}) if m in BASE_MEASURES or m.startswith("kl_")]
    lines = [
        f"{factor:>10} {'succeeded':>10} " + " ".join(f"{label_of(m)[:22]:>24}" for m in shown)
    ]
    for level, row in summary["conditions"].items():
        cells = " ".join(f"{row[m]['mean']:>12.4g} +- {row[m]['sd']:<8.3g}" for m in shown)
        lines.append(f"{level:>10} {row['succeeded']:>4}/{row['attempts']:<5} {cells}")
    lines += _intervals_text(summary["intervals"], factor)
    if not tests:
        return "\n".join(lines)
    if summary["tests"]:
        lines += _attempt_tests_text(summary)
    return "\n".join([*lines, *session_tests_text(summary["session_tests"])])


def _attempt_tests_text(summary: dict) -> list[str]:
    """The attempt-level tests, a line per measure, marked illustrative where a condition
    has fewer than `MIN_TESTED` attempts."""
    lines = []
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
    return lines


def _intervals_text(intervals: dict, factor: str) -> list[str]:
    """The intervals' table: a line per level and scope (pooled, then each model) with the
    sessions, the success rate [Wilson] and each measure's mean [bootstrap]; then a line per
    scope with the contrast's ratios [bootstrap] and Cliff's deltas."""
    levels = intervals["levels"]
    first_level: dict = next(iter(levels.values()), {})
    first = first_level.get("pooled", {})
    shown = [m for m in first if isinstance(first[m], dict) and "mean" in first[m]]
    width = {m: max(28, len(label_of(m))) for m in shown}  # whole labels, columns aligned
    lines = [
        "95 % intervals: success rate Wilson; means and ratios bootstrap "
        f"({intervals['bootstrap']})",
        f"{factor:>10} {'':>8} {'sessions':>8} {'success rate':>24} "
        + " ".join(f"{label_of(m):>{width[m]}}" for m in shown),
    ]
    for level, scopes in levels.items():
        for scope, c in scopes.items():
            rate = c["success_rate"]
            ci = _ci(rate["rate"], rate["low"], rate["high"])
            success = f"{c['succeeded']}/{c['attempts']} {ci}"
            cells = " ".join(
                f"{_ci(c[m]['mean'], c[m]['low'], c[m]['high']):>{width[m]}}" for m in shown
            )
            lines.append(f"{level:>10} {scope:>8} {c['sessions']:>8} {success:>24} {cells}")
    contrast = intervals.get("contrast")
    if contrast:
        for scope, ratios in contrast["ratio"].items():
            cells = "; ".join(
                f"{m} {_ci(r['ratio'], r['low'], r['high'])}" for m, r in ratios.items()
            )
            lines.append(f"  ratio {contrast['label']}, {scope}: {cells}")
        for scope, deltas in contrast["cliffs_delta"].items():
            cells = "; ".join(
                f"{m} {'n/a' if np.isnan(d) else f'{d:+.2f}'}" for m, d in deltas.items()
            )
            lines.append(f"  Cliff's delta ({contrast['label']}), {scope}: {cells}")
    return lines


def _ci(value: float, low: float, high: float) -> str:
    """`value [low, high]`, or `value [n/a]` without bounds (one session per model)."""
    bounds = "n/a" if np.isnan(low) else f"{low:.3g}, {high:.3g}"
    return f"{value:.3g} [{bounds}]"
