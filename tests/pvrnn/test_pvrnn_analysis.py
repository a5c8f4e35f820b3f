"""Pattern classifier and transition estimate: exact on the teaching data, tolerant of drift,
never forcing a label on movement that matches no pattern."""

from __future__ import annotations

import numpy as np
import pytest

from tests.pvrnn_helpers import own_spec
from torobo.pvrnn import analysis, dataset
from torobo.pvrnn.errors import AnalysisError
from torobo.pvrnn.spec import TeachingSpec, paper_spec


@pytest.fixture(scope="module")
def paper_data():
    return dataset.generate(paper_spec(), sequences=10, cycles=200, seed=0)


def test_classifier_recovers_every_teaching_cycle_and_the_exact_transition_counts(paper_data):
    """On the paper's 10 x 200 cycles every cycle is labelled correctly, nothing is left
    unclassified, and the transition counts equal those of the PFSM states that generated it."""
    spec = paper_data.spec
    counts = np.zeros((4, 4), dtype=int)
    for n in range(paper_data.n_sequences):
        segments = analysis.classify(paper_data.sequence(n), spec)
        assert analysis.label_accuracy(segments, paper_data.cycle_labels[n], spec) == 1.0
        assert all(s.pattern is not None and s.length == 20 for s in segments)
        counts += analysis.transition_counts(segments, spec)
    truth = analysis.counts_from_states(paper_data.cycle_states, spec)
    np.testing.assert_array_equal(counts, truth)
    table = analysis.transition_table(counts, spec)
    for row in table["edges"]:
        s, t = row["edge"].split("->")
        i, j = spec.pfsm.state_names.index(s), spec.pfsm.state_names.index(t)
        assert row["count"] == truth[i, j]
        assert row["estimate_pct"] == pytest.approx(100 * truth[i, j] / truth[i].sum())
    assert [r["edge"] for r in table["edges"]] == ["S1->S2", "S1->S3", "S2->S4", "S3->S4", "S4->S1"]
    assert table["untrained_transitions"] == {}


def test_drifted_cycles_are_still_recognised():
    """Cycles stretched to 16-25 steps, scaled to 80-120 % amplitude and noisy (0.02 rad) are
    labelled correctly."""
    spec = paper_spec()
    rng = np.random.default_rng(0)
    order = ["A", "C", "D", "D", "A", "B", "D", "A"]
    parts = []
    for k, p in enumerate(order):
        length = [16, 25, 20, 18, 23, 21, 17, 24][k]
        cycle = (
            analysis._resample(spec.patterns[p] - spec.rest, length)
            * [0.8, 1.2, 1.1, 0.9, 1.0, 0.85, 1.15, 1.0][k]
        )
        parts.append(spec.rest + cycle)
    x = np.concatenate(parts) + rng.normal(0, 0.02, size=(sum(map(len, parts)), 4))
    segments = analysis.classify(x, spec)
    assert [s.pattern for s in segments] == order


def test_unmatched_movement_is_counted_not_forced():
    """A stretch of movement that is none of the patterns is reported unclassified, and no
    transition is counted across it."""
    spec = paper_spec()
    rng = np.random.default_rng(1)
    junk = spec.rest + np.cumsum(rng.normal(0, 0.08, size=(35, 4)), axis=0) + [0.5, -0.3, -0.4, 0.3]
    x = np.concatenate([spec.patterns["A"], spec.patterns["A"], junk, spec.patterns["B"]])
    segments = analysis.classify(x, spec)
    labels = [s.pattern for s in segments]
    assert labels[:2] == ["A", "A"]
    assert labels[-1] == "B"
    assert None in labels
    unclassified = sum(s.length for s in segments if s.pattern is None)
    assert 25 <= unclassified <= 45
    counts = analysis.transition_counts(segments, spec)
    assert counts.sum() == 1
    assert counts[0, 0] == 1


MODEL1_COUNTS = np.array(
    [[937, 28, 35, 0], [0, 844, 0, 156], [0, 0, 875, 125], [31, 0, 0, 969]]
)
"""Transition counts reproducing the paper's model 1 estimates: 2.8 %, 3.5 %, 15.6 %, 12.5 %,
3.1 %."""


def test_transition_table_mae_like_the_paper():
    """Estimates are count / total per state; the MAE is the mean absolute difference over the
    five edges in percentage points (model 1 of the paper: 2.74 pp)."""
    spec = paper_spec()
    table = analysis.transition_table(MODEL1_COUNTS, spec)
    assert [round(r["estimate_pct"], 1) for r in table["edges"]] == [2.8, 3.5, 15.6, 12.5, 3.1]
    assert table["mae_pp"] == pytest.approx((0.2 + 3.5 + 5.6 + 2.5 + 1.9) / 5)


def test_transition_standard_errors_match_the_spread_of_estimates():
    """Each edge's standard error is the binomial one of its source's visits, and the MAE's
    (delta method, edges of one source covarying) matches the spread of the MAE over 2000
    simulated count tables of a model whose edges miss their targets (by 5-10 pp)."""
    spec = paper_spec()
    table = analysis.transition_table(MODEL1_COUNTS, spec)
    se = [r["se_pp"] for r in table["edges"]]
    assert se[0] == pytest.approx(100 * np.sqrt(0.028 * 0.972 / 1000))
    assert se[2] == pytest.approx(100 * np.sqrt(0.156 * 0.844 / 1000))
    rng = np.random.default_rng(0)
    truth = np.array([[0.9, 0.08, 0.02, 0], [0, 0.8, 0, 0.2], [0, 0, 0.8, 0.2], [0.1, 0, 0, 0.9]])
    visits = np.array([600, 400, 500, 900])
    maes, ses = [], []
    for _ in range(2000):
        counts = np.stack([rng.multinomial(n, p) for n, p in zip(visits, truth, strict=True)])
        t = analysis.transition_table(counts, spec)
        maes.append(t["mae_pp"])
        ses.append(t["mae_se_pp"])
    assert np.median(ses) == pytest.approx(np.std(maes), rel=0.1)


def test_own_spec_round_trip():
    """With a user's spec (2 joints, a pattern given by samples) the classifier recovers the
    labels of data generated from it, and the counts equal the PFSM's."""
    spec = TeachingSpec.from_dict(own_spec())
    data = dataset.generate(spec, sequences=3, cycles=40, seed=5)
    counts = 0
    for n in range(3):
        segments = analysis.classify(data.sequence(n), spec)
        assert analysis.label_accuracy(segments, data.cycle_labels[n], spec) == 1.0
        counts = counts + analysis.transition_counts(segments, spec)
    np.testing.assert_array_equal(counts, analysis.counts_from_states(data.cycle_states, spec))


def test_ambiguous_pfsm_and_bad_trajectories_are_refused():
    """Transitions cannot be estimated when two states play one pattern; NaN or misshapen
    trajectories are refused."""
    d = own_spec()
    d["pfsm"]["states"]["Z"]["pattern"] = "up"
    spec = TeachingSpec.from_dict(d)
    segs = analysis.classify(np.tile(spec.patterns["up"], (3, 1)), spec)
    with pytest.raises(AnalysisError, match="pattern 'up' is played by states 'X' and 'Z'"):
        analysis.transition_counts(segs, spec)
    with pytest.raises(AnalysisError, match="contains NaN"):
        analysis.classify(np.full((30, 2), np.nan), spec)
    with pytest.raises(AnalysisError, match=r"expected \(steps, 2\)"):
        analysis.classify(np.zeros((30, 3)), spec)


def test_switch_lags_count_cycles_until_the_prediction_follows():
    """Three cycles of A, then B: a prediction that is right from B's second cycle has lag 1;
    one that never comes within FOLLOWED_RMS has None; a switch followed at once has 0."""
    length = 5
    labels = np.array([0, 0, 0, 1, 1, 1, 0])
    angles = np.repeat(labels.astype(float), length)[:, None]
    prediction = np.roll(angles, -1, axis=0)  # row t predicts row t + 1 exactly
    late = prediction.copy()
    late[3 * length : 4 * length] += 1.0  # B's first cycle predicted wrongly
    assert analysis.switch_lags(late, angles, labels, length) == [1, 0]
    never = prediction.copy()
    never[3 * length : 6 * length] += 2 * analysis.FOLLOWED_RMS
    assert analysis.switch_lags(never, angles, labels, length) == [None, 0]
    assert analysis.switch_lags(prediction, angles, labels, length) == [0, 0]
