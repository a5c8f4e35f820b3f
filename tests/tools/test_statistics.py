"""The statistics of an experiment's attempts: the summary's means and tests, Holm's
adjustment, and the intervals over replicated sessions: Wilson's for a success rate, the
session bootstrap's for a mean and a ratio, Cliff's delta."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from torobo.tools.interaction.metrics import ONSETS
from torobo.tools.interaction.statistics import (
    _holm,
    cliffs_delta,
    cluster_bootstrap,
    ratio_of,
    summarize,
    summary_text,
    wilson,
)


def _rows(per_level: int = 10, seed: int = 0) -> list[dict]:
    """Attempts of three w^i levels whose measures grow with w."""
    rng = np.random.default_rng(seed)
    rows = []
    for w, shift in ((0.01, 0.0), (0.05, 1.0), (0.1, 2.0)):
        for k in range(per_level):
            rows.append(
                {
                    "model": "m",
                    "session": f"m_w{w:g}",
                    "w": w,
                    "condition": "trained",
                    "transition": "AB",
                    "start": k,
                    "success": k % 3 != 0,
                    "note": "",
                    **{
                        name: float(rng.normal(shift, 1.0))
                        for name in (
                            "excess_torque",
                            "prediction_error",
                            "kl_layer1",
                            "kl_layer2",
                            "excess_torque_true",
                            "hand_force",
                            "transition_force",
                            "peak_force",
                        )
                    },
                    "follow_cycles": 1 + k % 4 if k < 8 else None,
                    **{f"onset_{e}": k for e in ONSETS},
                }
            )
    return rows


def test_summary_statistics():
    """Experiment 1's Kruskal-Wallis and Holm-corrected pairwise Mann-Whitney tests and
    Experiment 2's tests are those of scipy on the same samples."""
    rows = _rows()
    s = summarize(rows, "w")
    x = [[r["excess_torque"] for r in rows if r["w"] == w] for w in (0.01, 0.05, 0.1)]
    assert s["tests"]["excess_torque"]["kruskal_wallis"]["p"] == pytest.approx(
        stats.kruskal(*x).pvalue
    )
    raw = [stats.mannwhitneyu(x[i], x[j]).pvalue for i, j in ((0, 1), (0, 2), (1, 2))]
    assert list(s["tests"]["excess_torque"]["mann_whitney_holm"].values()) == pytest.approx(
        _holm(raw)
    )
    assert s["conditions"]["0.01"]["attempts"] == 10
    assert s["conditions"]["0.01"]["succeeded"] == 6
    for r in rows:
        r["condition"] = "trained" if r["w"] == 0.01 else "untrained"
    s2 = summarize([r for r in rows if r["w"] != 0.05], "condition")
    assert "fisher_exact" in s2["tests"]["success"]


def test_holm_adjustment():
    """Holm's step-down adjustment on a textbook example."""
    assert _holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])


def test_summary_orders_follow_and_event_lags():
    """Per model, whether the means rise (torque, prediction error) or fall (KL) with w^i as
    the paper found; the share of attempts whose prediction followed within 2 cycles; and the
    median lag of each event's onset after the excess torque's."""
    rows = []
    for model, bad in (("m1", False), ("m2", True)):
        for w, level in ((0.01, 0.0), (0.05, 1.0), (0.1, 2.0)):
            for k in range(4):
                kl = 2.0 - level if not bad else level  # m2's KL rises with w
                rows.append(
                    _attempt(
                        model,
                        f"{model}_w{w:g}",
                        w,
                        "trained",
                        level,
                        k,
                        kl_layer1=kl + 0.1 * k,
                        follow_cycles=(1, 2, 3, None)[k],
                        onset_kl_layer1=6 + k,
                        onset_prediction=None if k == 3 else 20,
                    )
                )
    s = summarize(rows, "w")
    assert s["order"]["excess_torque"] == {
        "direction": 1,
        "per_model": {"m1": True, "m2": True},
        "all_models": True,
    }
    assert s["order"]["kl_layer1"]["per_model"] == {"m1": True, "m2": False}
    assert not s["order"]["kl_layer1"]["all_models"]
    assert s["follow"]["0.01"] == {"attempts": 8, "within_2_cycles": 4, "share": 0.5, "never": 2}
    lags = s["event_lags"]
    assert lags["prediction_error"]["median_steps_after_excess_torque"] == 3.0
    assert lags["kl_layer1"]["median_steps_after_excess_torque"] == 5.5
    assert lags["prediction"] == {
        "median_steps_after_excess_torque": 18.0,
        "attempts": 18,
        "before_excess_torque": 0,
    }


def test_comparison_marks_n_and_the_pairwise_tests(tmp_path):
    """The experiment figure's brackets carry the summary's Holm-corrected pairwise p-values
    as stars (n.s. at p >= 0.05), and the printed table marks the tests illustrative below
    ten attempts per condition."""
    from torobo.tools.interaction.figures import _pairs, _stars, comparison

    rows = _rows()
    s = summarize(rows, "w")
    pairs = _pairs("w", [0.01, 0.05, 0.1], s["tests"]["excess_torque"])
    holm = s["tests"]["excess_torque"]["mann_whitney_holm"]
    assert [p for _, _, p in pairs] == list(holm.values())
    assert [(a, b) for a, b, _ in pairs] == [(1, 2), (1, 3), (2, 3)]
    assert [_stars(p) for p in (0.2, 0.04, 0.009, 1e-4)] == ["n.s.", "*", "**", "***"]
    comparison(rows, "w", tmp_path / "experiment1.png", "Experiment 1", s["tests"])
    assert (tmp_path / "experiment1.png").stat().st_size > 10_000
    assert "illustrative" not in summary_text(s)
    few = summarize(_rows(per_level=3), "w")
    assert "tests (illustrative only: n = 3 attempts" in summary_text(few)
    assert "kruskal" not in summary_text(few, tests=False)


def test_experiment2_order_expects_every_measure_larger_untrained():
    """In Experiment 2 the paper finds untrained transitions larger in excess torque,
    prediction error and KL alike: a model whose KL is larger untrained is in the paper's
    order (in Experiment 1 the KL's direction is the opposite, falling with w^i)."""
    rows = [
        _attempt("m1", f"m1_{condition}", 0.01, condition, level, k)
        for condition, level in (("trained", 0.0), ("untrained", 1.0))
        for k in range(3)
    ]
    order = summarize(rows, "condition")["order"]
    for measure in ("excess_torque", "prediction_error", "kl_layer1"):
        assert order[measure] == {"direction": 1, "per_model": {"m1": True}, "all_models": True}


def _attempt(model, session, w, condition, level, k, **changed) -> dict:
    """One attempt's row whose measures are `level` (+ 0.1 k for the paper's three), with
    the onsets in the paper's order; `changed` overrides any column."""
    row = {
        "model": model,
        "session": session,
        "w": w,
        "condition": condition,
        "transition": "AB" if condition == "trained" else "BA",
        "start": k,
        "success": True,
        "note": "",
        "excess_torque": level + 0.1 * k,
        "prediction_error": level + 0.1 * k,
        "kl_layer1": level + 0.1 * k,
        "excess_torque_true": level,
        "hand_force": level,
        "transition_force": level,
        "peak_force": level,
        "follow_cycles": 1,
        "onset_excess_torque": 2,
        "onset_prediction_error": 5,
        "onset_kl_layer1": 6,
        "onset_prediction": 20,
    }
    return {**row, **changed}


def test_wilson_interval_of_27_of_30_is_the_analytic_one():
    """27 of 30: the Wilson score bounds (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) /
    (1 + z^2/n), z the normal's 97.5 % quantile; no attempt: no interval."""
    n, p, z = 30, 0.9, stats.norm.ppf(0.975)
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    assert wilson(27, 30) == pytest.approx((centre - half, centre + half), abs=1e-12)
    assert wilson(27, 30) == pytest.approx((0.7438, 0.9654), abs=1e-4)
    assert np.isnan(wilson(0, 0)).all()


def _sessions(means: list[float], per_session: int = 5, seed: int = 0) -> list[np.ndarray]:
    """Sessions of `per_session` attempts each, normal around the given session means."""
    rng = np.random.default_rng(seed)
    return [rng.normal(m, 0.5, per_session) for m in means]


def test_session_bootstrap_covers_the_mean_and_is_deterministic():
    """The interval of two models' sessions holds their attempts' mean, is the same on a
    second call (seeded), and has no bounds where a model has a single session."""
    strata = [_sessions([1.0, 1.4, 0.8, 1.2]), _sessions([2.0, 2.5, 1.7], seed=1)]
    mean, low, high = cluster_bootstrap([strata])
    assert mean == pytest.approx(np.concatenate([*strata[0], *strata[1]]).mean())
    assert low < mean < high
    assert cluster_bootstrap([strata]) == (mean, low, high)
    one = cluster_bootstrap([[strata[0], strata[1][:1]]])
    assert np.isfinite(one[0])
    assert np.isnan(one[1:]).all()


def test_session_bootstrap_ratio_holds_the_true_ratio():
    """Two normal samples of means 3 and 2 in 12 sessions each: the ratio's estimate is
    near 1.5 and its interval holds 1.5 (and not 1: the means differ)."""
    rng = np.random.default_rng(3)
    numerator = [[rng.normal(3.0, 0.3, 6) for _ in range(12)]]
    denominator = [[rng.normal(2.0, 0.3, 6) for _ in range(12)]]
    ratio, low, high = cluster_bootstrap([numerator, denominator], ratio_of)
    assert ratio == pytest.approx(1.5, abs=0.05)
    assert 1.0 < low < 1.5 < high


def test_cliffs_delta_counts_pairs():
    """P(x > y) - P(x < y): 5 of 6 pairs greater and one smaller is 2/3; ties count zero;
    every x above every y is 1."""
    assert cliffs_delta(np.array([2.0, 3.0, 4.0]), np.array([1.0, 2.5])) == pytest.approx(2 / 3)
    assert cliffs_delta(np.array([1.0, 2.0]), np.array([1.0, 2.0])) == pytest.approx(0.0)
    assert cliffs_delta(np.array([5.0, 6.0]), np.array([1.0, 2.0])) == pytest.approx(1.0)


def test_summary_intervals_per_model_and_pooled():
    """Two models x two replicate sessions x three w^i: per level, pooled and per model, the
    Wilson interval of the successes, each measure's mean (the table's) inside its bootstrap
    interval; the ratio w=0.1 / w=0.01 of the means and Cliff's delta between their
    attempts; and the printed table's interval lines."""
    rows = [
        {**r, "model": model, "session": f"{model}_{r['session']}_r{rep}"}
        for i, model in enumerate(("m1", "m2"))
        for rep in range(2)
        for r in _rows(per_level=4, seed=2 * i + rep)
    ]
    s = summarize(rows, "w")
    iv = s["intervals"]
    assert iv["confidence"] == 0.95
    assert iv["bootstrap"].startswith("percentile")
    pooled = iv["levels"]["0.01"]["pooled"]
    assert (pooled["sessions"], pooled["attempts"]) == (4, 16)
    assert pooled["succeeded"] == s["conditions"]["0.01"]["succeeded"]
    rate = pooled["success_rate"]
    assert (rate["low"], rate["high"]) == pytest.approx(wilson(pooled["succeeded"], 16))
    for m in ("excess_torque", "transition_force", "prediction_error", "kl_layer1", "kl_layer2"):
        c = pooled[m]
        assert c["mean"] == pytest.approx(s["conditions"]["0.01"][m]["mean"])
        assert c["low"] < c["mean"] < c["high"]
        one = iv["levels"]["0.01"]["m1"][m]
        assert one["low"] < one["mean"] < one["high"]
    contrast = iv["contrast"]
    assert contrast["levels"] == ["0.1", "0.01"]
    assert contrast["label"] == "w=0.1 / w=0.01"
    tau = contrast["ratio"]["m2"]["excess_torque"]
    means = s["per_model_means"]["m2"]
    assert tau["ratio"] == pytest.approx(
        means["0.1"]["excess_torque"] / means["0.01"]["excess_torque"]
    )
    x = [[r["excess_torque"] for r in rows if r["w"] == w] for w in (0.1, 0.01)]
    assert contrast["cliffs_delta"]["pooled"]["excess_torque"] == pytest.approx(
        cliffs_delta(np.array(x[0]), np.array(x[1]))
    )
    text = summary_text(s)
    assert "95 % intervals: success rate Wilson; means and ratios bootstrap (percentile" in text
    r = pooled["success_rate"]
    line = next(x for x in text.splitlines() if x.startswith("      0.01   pooled"))
    assert line.split()[2:6] == [
        "4",
        f"{pooled['succeeded']}/16",
        f"{r['rate']:.3g}",
        f"[{r['low']:.3g},",
    ]
    assert "  ratio w=0.1 / w=0.01, m1: excess_torque " in text
    assert "  Cliff's delta (w=0.1 / w=0.01), pooled: excess_torque " in text


def _replicated(levels: dict, models=("m1", "m2"), replicates: int = 3, **per_block) -> list:
    """Attempts (three per session) of `models` x `replicates` blocks, a block a model's
    sessions of one seed, one per level: `levels` maps (w, condition) to a function of the
    block's index b giving the session's level (`_attempt`'s); `per_block(b, level)` may
    give other columns."""
    rows = []
    for i, model in enumerate(models):
        for rep in range(replicates):
            b = i * replicates + rep
            for (w, condition), level_of in levels.items():
                level = level_of(b)
                extra = {k: f(b, level) for k, f in per_block.items()}
                session = f"{model}_w{w:g}_{condition}_r{rep}"
                rows += [
                    _attempt(model, session, w, condition, level, k, seed=10 * i + rep, **extra)
                    for k in range(3)
                ]
    return rows


def test_session_tests_of_untrained_above_trained_in_every_block_are_the_exact_ones():
    """Experiment 2, two models x three seeds: untrained above trained in all n = 6 blocks
    by distinct differences, so Wilcoxon's exact one-sided p is 1/2^6 (every sign positive,
    one of 2^6 equally likely sign patterns) and the two-sided one 2/2^6; per model, the
    three untrained sessions above the three trained: Mann-Whitney U = 9, p = 1/C(6,3)."""
    rows = _replicated(
        {(0.01, "trained"): lambda b: 0.5 + 0.01 * b, (0.01, "untrained"): lambda b: 2 + 0.1 * b}
    )
    st = summarize(rows, "condition")["session_tests"]
    assert st["levels"] == ["trained", "untrained"]
    assert (st["pooled"]["blocks_used"], st["pooled"]["blocks_skipped"]) == (6, 0)
    for m in ("excess_torque", "transition_force", "prediction_error", "kl_layer1"):
        pooled = st["pooled"][m]
        assert pooled["blocks"] == 6
        assert pooled["wilcoxon_untrained_greater"] == {"W": 21.0, "p": pytest.approx(1 / 64)}
        assert pooled["wilcoxon"]["p"] == pytest.approx(2 / 64)
        one = st["per_model"]["m1"][m]["mann_whitney_untrained_greater"]
        assert one == {"U": 9.0, "p": pytest.approx(1 / 20)}
        assert st["per_model"]["m1"][m]["mann_whitney_u"]["p"] == pytest.approx(2 / 20)
    assert st["per_model"]["m2"]["sessions"] == {"trained": 3, "untrained": 3}
    assert set(st["pooled"]["success_rate"]) == {"blocks", "wilcoxon"}  # no direction expected
    text = summary_text(summarize(rows, "condition"))
    assert (
        "tests over sessions (unit: a session's mean; pooled: (model, seed) blocks, 6 used" in text
    )
    assert "  pooled excess_torque: wilcoxon_untrained_greater W=21, p=0.0156; wilcoxon " in text


def test_session_tests_of_a_monotone_trend_in_every_block_page_and_friedman():
    """Experiment 1, four blocks whose excess torque rises with w^i and KL falls: Page's
    exact p of four perfectly ordered blocks of three levels is (1/3!)^4 in the paper's
    direction (L = 4 (1 + 4 + 9) = 56), for KL in the decreasing order; Friedman's chi2 =
    2 n = 8, p = exp(-4) (chi2 with 2 degrees of freedom); a block with a level missing is
    skipped and counted."""
    rank = {0.01: 0, 0.05: 1, 0.1: 2}
    rows = _replicated(
        {(w, "trained"): (lambda b, j=j: 1 + j + 0.01 * b) for w, j in rank.items()},
        replicates=2,
        kl_layer1=lambda b, level: 5.0 - level,
    )
    s = summarize(rows, "w")
    st = s["session_tests"]
    for m, test in (
        ("excess_torque", "page_trend_increasing"),
        ("kl_layer1", "page_trend_decreasing"),
    ):
        pooled = st["pooled"][m]
        assert pooled[test] == {"L": 56.0, "p": pytest.approx(1 / 6**4), "method": "exact"}
        assert pooled["friedman"] == {"chi2": pytest.approx(8.0), "p": pytest.approx(np.exp(-4))}
    one = st["per_model"]["m1"]["excess_torque"]
    means = [[1e-2 * b + 1 + j + 0.1 for b in (0, 1)] for j in range(3)]
    assert one["kruskal_wallis"]["p"] == pytest.approx(stats.kruskal(*means).pvalue)
    rho = stats.spearmanr([0.01, 0.01, 0.05, 0.05, 0.1, 0.1], np.ravel(means))
    assert one["spearman_vs_w"] == {
        "rho": pytest.approx(rho.statistic),
        "p": pytest.approx(rho.pvalue),
    }
    dropped = [r for r in rows if r["session"] != "m2_w0.05_trained_r1"]
    dropped += [
        {**r, "session": "m2_w0.05_trained_r9", "seed": 99}
        for r in rows
        if r["session"] == "m2_w0.05_trained_r0"
    ]
    pooled = summarize(dropped, "w")["session_tests"]["pooled"]
    assert (pooled["blocks_used"], pooled["blocks_skipped"]) == (3, 2)
    assert pooled["excess_torque"]["page_trend_increasing"]["p"] == pytest.approx(1 / 6**3)


def test_session_tests_absent_with_the_reason_with_one_session_per_model():
    """One session per model and level gives no session-level test: the block says why."""
    st = summarize(_rows(), "w")["session_tests"]
    assert st == {
        "absent": "fewer than 2 sessions of m at w=0.01, m at w=0.05, m at w=0.1: tests over "
        "sessions need replicates (--seeds 2 or more)"
    }
    assert "tests over sessions: none (fewer than 2 sessions of m at w=0.01" in summary_text(
        summarize(_rows(), "w")
    )


def test_intervals_figure_written_with_replicates_only(tmp_path):
    """`intervals.png` is a PNG when every model has two sessions per level, and not written
    with one session per model."""
    from torobo.tools.interaction.figures import intervals

    rows = _replicated(
        {(0.01, "trained"): lambda b: 0.5 + 0.01 * b, (0.01, "untrained"): lambda b: 2 + 0.1 * b}
    )
    path = tmp_path / "intervals.png"
    assert intervals(summarize(rows, "condition"), path, "Experiment 2")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > 10_000
    assert not intervals(summarize(_rows(), "w"), tmp_path / "none.png", "Experiment 1")
    assert not (tmp_path / "none.png").exists()
