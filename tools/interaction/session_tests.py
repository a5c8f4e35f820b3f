"""Tests whose unit is the session, not the attempt: a session's attempts follow one another
on one model state and one experimenter, so they are not independent samples; a session's
mean of each measure (and its success rate) is. Per model, the levels' session means are
compared; pooled, the model is a block: a block is a model's sessions of one seed (one
replicate: its levels share the seed and differ in the level only), so each block holds one
session per level and the tests compare the levels within the blocks. Not a random effect of
the model: three models are too few to estimate a variance between models, and a block
needs no such estimate."""

from __future__ import annotations

import warnings

import numpy as np
from scipy import stats

SUCCESS = "success_rate"
"""A session's share of its attempts made that succeeded, tested like a measure's mean."""
MIN_SESSIONS = 2
"""Sessions every model needs at every level: one session per cell gives no spread."""
UNIT = "session: the mean of its attempts made (success_rate: the share that succeeded)"
BLOCKS = (
    "block: a model's sessions of one seed (one session per level); blocks with a level "
    "missing are skipped. A block, not a random effect: three models are too few to "
    "estimate a variance between models"
)


def session_tests(
    made: list[dict], factor: str, levels: list, names: list[str], signs: dict[str, int]
) -> dict:
    """The session-level tests of `names` and the success rate, per model and pooled with the
    model (and seed) as a block; `{"absent": why}` unless every model has `MIN_SESSIONS`
    sessions at every level.

    Args:
        made: the attempts that made a transition (rows of the attempts' table, with
            `model`, `session`, `seed`, `success`, the factor and the measures).
        factor: `condition` (Experiment 2: untrained vs trained) or a numeric factor
            (Experiment 1: w^i), whose `levels` are sorted increasing.
        signs: each measure's expected direction: +1 rising with the factor (untrained
            above trained), -1 falling, 0 none (only the two-sided tests); a measure absent
            from it has none.

    Per model: `condition`, Mann-Whitney U of the untrained over the trained sessions, one-
    sided in the expected direction and two-sided; a numeric factor, Kruskal-Wallis across
    the levels and Spearman's rho of the session means with the factor. Pooled: with two
    levels (always for `condition`), Wilcoxon's signed-rank test of the paired differences
    (the later level minus the earlier) within the blocks, one-sided in the expected
    direction and two-sided; with three or more, Page's trend test of the levels in their
    expected order (increasing, or decreasing for a falling measure) and Friedman's test."""
    if factor == "condition":
        levels = ["trained", "untrained"] if {"trained", "untrained"} <= set(levels) else []
    elif not all(isinstance(v, int | float) and not isinstance(v, bool) for v in levels):
        return {"absent": f"session tests need `condition` or a numeric factor, not {factor}"}
    if len(levels) < 2:
        return {"absent": f"fewer than two levels of {factor} with a transition made"}
    measured = [*names, SUCCESS]
    units = _session_means(made, factor, measured)
    models = sorted({u["model"] for u in units})
    of = {md: [u for u in units if u["model"] == md] for md in models}
    short = [
        f"{md} at {factor}={lv}"
        for md in models
        for lv, n in zip(levels, _count(of[md], levels), strict=True)
        if n < MIN_SESSIONS
    ]
    if short:
        more = f" and {len(short) - 3} more" if len(short) > 3 else ""
        return {
            "absent": f"fewer than {MIN_SESSIONS} sessions of {', '.join(short[:3])}{more}: "
            "tests over sessions need replicates (--seeds 2 or more)"
        }
    sign = {m: signs.get(m, 0) for m in measured}
    blocks: dict[tuple, list[dict]] = {}
    for u in units:
        blocks.setdefault((u["model"], u["seed"]), []).append(u)
    complete = [b for b in blocks.values() if _count(b, levels) == [1] * len(levels)]
    return {
        "unit": UNIT,
        "blocks": BLOCKS,
        "levels": [str(lv) for lv in levels],
        "per_model": {
            md: {
                "sessions": dict(zip(map(str, levels), _count(of[md], levels), strict=True)),
                **{m: _per_model(of[md], factor, levels, m, sign[m]) for m in measured},
            }
            for md in models
        },
        "pooled": {
            "blocks_used": len(complete),
            "blocks_skipped": len(blocks) - len(complete),
            **{m: _pooled(complete, factor, levels, m, sign[m]) for m in measured},
        },
    }


def _session_means(made: list[dict], factor: str, names: list[str]) -> list[dict]:
    """Per session: its model, seed and level, and each measure's mean over its attempts."""
    out = []
    for s in dict.fromkeys(r["session"] for r in made):
        g = [r for r in made if r["session"] == s]
        means = {m: float(np.mean([r[m] for r in g])) for m in names if m != SUCCESS}
        out.append(
            {
                "model": g[0]["model"],
                "seed": g[0].get("seed"),
                "level": g[0][factor],
                **means,
                SUCCESS: float(np.mean([bool(r["success"]) for r in g])),
            }
        )
    return out


def _count(units: list[dict], levels: list) -> list[int]:
    """The sessions at each level."""
    return [sum(1 for u in units if u["level"] == lv) for lv in levels]


def _quiet(test, *args, **kw):
    """`test(*args, **kw)` without scipy's warnings for constant input: its NaN (or, for
    Wilcoxon's test of zero differences only, its p = 1) says it already."""
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore")
        return test(*args, **kw)


def _result(res, name: str) -> dict[str, float]:
    return {name: float(res.statistic), "p": float(res.pvalue)}


def _one_sided(factor: str, sign: int) -> str:
    """The name of the one-sided alternative: `untrained_greater`, `increasing`,
    `decreasing`."""
    if factor == "condition":
        return "untrained_greater" if sign > 0 else "trained_greater"
    return "increasing" if sign > 0 else "decreasing"


def _per_model(units: list[dict], factor: str, levels: list, m: str, sign: int) -> dict:
    """One model's test of measure `m` over its sessions' means (non-finite ones left out)."""
    samples = [
        np.array([u[m] for u in units if u["level"] == lv and np.isfinite(u[m])]) for lv in levels
    ]
    if factor == "condition":
        trained, untrained = samples
        out = {"mann_whitney_u": _result(_quiet(stats.mannwhitneyu, untrained, trained), "U")}
        if sign:
            alt = "greater" if sign > 0 else "less"
            res = _quiet(stats.mannwhitneyu, untrained, trained, alternative=alt)
            out[f"mann_whitney_{_one_sided(factor, sign)}"] = _result(res, "U")
        return out
    x = np.concatenate(
        [np.full(len(s), lv, dtype=float) for s, lv in zip(samples, levels, strict=True)]
    )
    return {
        "kruskal_wallis": _result(_quiet(stats.kruskal, *samples), "H"),
        f"spearman_vs_{factor}": _result(
            _quiet(stats.spearmanr, x, np.concatenate(samples)), "rho"
        ),
    }


def _pooled(blocks: list[list[dict]], factor: str, levels: list, m: str, sign: int) -> dict:
    """The blocks' test of measure `m`: a block's row is its session means in level order;
    blocks with a non-finite mean are left out."""
    rows = [[next(u[m] for u in b if u["level"] == lv) for lv in levels] for b in blocks]
    data = np.array([r for r in rows if np.isfinite(r).all()], dtype=float).reshape(-1, len(levels))
    out: dict = {"blocks": len(data)}
    if len(data) < 2:
        return {**out, "absent": "fewer than two blocks with every level"}
    if len(levels) == 2:
        d = data[:, 1] - data[:, 0]
        if sign:
            res = _quiet(stats.wilcoxon, sign * d, alternative="greater")
            out[f"wilcoxon_{_one_sided(factor, sign)}"] = _result(res, "W")
        out["wilcoxon"] = _result(_quiet(stats.wilcoxon, d), "W")
        return out
    if sign:
        res = _quiet(stats.page_trend_test, data if sign > 0 else data[:, ::-1])
        out[f"page_trend_{_one_sided(factor, sign)}"] = {**_result(res, "L"), "method": res.method}
    out["friedman"] = _result(_quiet(stats.friedmanchisquare, *data.T), "chi2")
    return out


def session_tests_text(tests: dict) -> list[str]:
    """The session tests as lines of the printed table: a line per model and measure, then
    per measure the pooled one; or a line saying why there are none."""
    if "absent" in tests:
        return [f"tests over sessions: none ({tests['absent']})"]
    pooled = tests["pooled"]
    lines = [
        f"tests over sessions (unit: a session's mean; pooled: (model, seed) blocks, "
        f"{pooled['blocks_used']} used, {pooled['blocks_skipped']} skipped with a level missing)"
    ]
    for scope, by_measure in [*tests["per_model"].items(), ("pooled", pooled)]:
        for m, t in by_measure.items():
            if not isinstance(t, dict) or m == "sessions":
                continue
            parts = [
                f"{name} " + ", ".join(f"{k}={x:.3g}" for k, x in v.items() if k != "method")
                for name, v in t.items()
                if isinstance(v, dict)
            ]
            lines.append(f"  {scope} {m}: " + ("; ".join(parts) or t.get("absent", "")))
    return lines
