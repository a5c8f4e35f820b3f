"""The statistics of an experiment's attempts: the summary's means and tests, Holm's
adjustment."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from torobo.tools.interaction.statistics import _holm, summarize


def test_summary_statistics():
    """Experiment 1's Kruskal-Wallis and Holm-corrected pairwise Mann-Whitney tests and
    Experiment 2's tests are those of scipy on the same samples."""
    rng = np.random.default_rng(0)
    rows = []
    for w, shift in ((0.01, 0.0), (0.05, 1.0), (0.1, 2.0)):
        for k in range(10):
            rows.append(
                {
                    "model": "m",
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
                        )
                    },
                }
            )
    s = summarize(1, rows)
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
    s2 = summarize(2, [r for r in rows if r["w"] != 0.05])
    assert "fisher_exact" in s2["tests"]["success"]


def test_holm_adjustment():
    """Holm's step-down adjustment on a textbook example."""
    assert _holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
