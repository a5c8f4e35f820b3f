"""The statistics of an experiment's attempts: the summary's means and tests, Holm's
adjustment."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from torobo.tools.interaction.metrics import ONSETS
from torobo.tools.interaction.statistics import _holm, summarize, summary_text


def _rows(per_level: int = 10) -> list[dict]:
    """Attempts of three w^i levels whose measures grow with w."""
    rng = np.random.default_rng(0)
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
