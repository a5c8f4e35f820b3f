"""Teaching spec, PFSM and teaching data: the paper's data meets its requirements; users' specs
and recordings load; bad ones are refused with clear messages."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from tests.pvrnn_helpers import own_spec
from torobo.pvrnn import dataset
from torobo.pvrnn.errors import DataError
from torobo.pvrnn.spec import TeachingSpec, paper_spec


@pytest.fixture(scope="module")
def paper_data():
    return dataset.generate(paper_spec(), sequences=10, cycles=200, seed=0)


def test_paper_data_shape_labels_and_seed(paper_data):
    """10 x 4000 steps, one label per 20-step cycle matching the cycle's angles; same seed,
    same data; another seed, other data."""
    spec = paper_spec()
    assert paper_data.angles.shape == (10, 4000, 4)
    assert paper_data.cycle_labels.shape == (10, 200)
    for n in (0, 9):
        for c in (0, 57, 199):
            pattern = spec.pattern_names[paper_data.cycle_labels[n, c]]
            np.testing.assert_array_equal(
                paper_data.angles[n, 20 * c : 20 * c + 20], spec.patterns[pattern]
            )
    again = dataset.generate(spec, 10, 200, seed=0)
    assert again.fingerprint() == paper_data.fingerprint()
    assert dataset.generate(spec, 10, 200, seed=1).fingerprint() != paper_data.fingerprint()


def test_paper_patterns_are_safe_smooth_and_distinct():
    """Every cycle starts at the home posture [0.3, 1.2, 0.3, 1.2] and returns to it, stays
    >= 0.15 rad inside the limits, moves <= 0.15 rad per 0.1 s step, and the patterns differ."""
    spec = paper_spec()
    home = np.array([0.3, 1.2, 0.3, 1.2])
    np.testing.assert_array_equal(spec.rest, home)
    lo, hi = spec.joint_ranges[:, 0] + 0.15, spec.joint_ranges[:, 1] - 0.15
    templates = spec.templates()
    for x in templates:
        np.testing.assert_allclose(x[0], home)
        assert np.all((x >= lo) & (x <= hi))
        assert np.abs(np.diff(np.vstack([x, home]), axis=0)).max() <= 0.15
    for a in range(4):
        for b in range(a + 1, 4):
            assert np.sqrt(np.mean((templates[a] - templates[b]) ** 2)) > 0.15


def test_pfsm_frequencies_follow_the_probabilities():
    """Transition frequencies over many cycles approach the PFSM's probabilities."""
    spec = paper_spec()
    states = spec.pfsm.sample(np.random.default_rng(0), 100_000)
    names = spec.pfsm.state_names
    idx = np.array([names.index(s) for s in states])
    counts = np.zeros((4, 4))
    np.add.at(counts, (idx[:-1], idx[1:]), 1)
    freq = counts / counts.sum(1, keepdims=True)
    for s, nxt in spec.pfsm.transitions.items():
        for t, p in nxt.items():
            assert freq[names.index(s), names.index(t)] == pytest.approx(p, abs=0.01)


def test_save_load_round_trip(tmp_path, paper_data):
    """The .npz keeps angles, labels, states, joints and spec (loaded without pickle)."""
    path = paper_data.save(tmp_path / "d.npz")
    back = dataset.load(path)
    assert back.fingerprint() == paper_data.fingerprint()
    np.testing.assert_array_equal(back.cycle_labels, paper_data.cycle_labels)
    np.testing.assert_array_equal(back.cycle_states, paper_data.cycle_states)
    assert back.spec.to_dict() == paper_data.spec.to_dict()


def test_csv_recording_loads_with_sequences_and_ranges(tmp_path):
    """A CSV with range comments, a sequence column and joint columns becomes padded sequences."""
    text = (
        "# range j1 -1 1\n# range j2 0 2\nsequence,j1,j2\n"
        "0,0.1,1.0\n0,0.2,1.1\n0,0.3,1.2\n1,-0.1,0.5\n1,-0.2,0.6\n"
    )
    (tmp_path / "rec.csv").write_text(text)
    d = dataset.load(tmp_path / "rec.csv")
    assert d.joint_names == ("j1", "j2")
    np.testing.assert_array_equal(d.lengths, [3, 2])
    np.testing.assert_allclose(d.angles[1], [[-0.1, 0.5], [-0.2, 0.6], [-0.2, 0.6]])
    np.testing.assert_allclose(d.joint_ranges, [[-1, 1], [0, 2]])
    np.testing.assert_array_equal(d.mask(), [[1, 1, 1], [1, 1, 0]])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("# range j1 -1 1\nj1\n0.1\nnan\n", "NaN or inf"),
        ("# range j1 -1 1\nj1\n0.1\n1.5\n", r"j1 = 1.5 rad is outside its range"),
        ("j1\n0.1\n0.2\n", r"no '# range <joint> <lo> <hi>' line for \['j1'\]"),
        (
            "# range j1 -1 1\n# range j2 0 1\nj1,j2\n0.1,0.2\n0.1\n",
            "data row 2 has 1 columns, the header 2",
        ),
        ("# range j1 -1 1\nj1\n0.1\n", r"steps >= 2"),
    ],
)
def test_bad_recordings_are_refused(tmp_path, text, message):
    """NaN, out-of-range angles, missing ranges, ragged rows and too-short sequences fail with
    a message naming the file and the problem."""
    (tmp_path / "bad.csv").write_text(text)
    with pytest.raises(DataError, match=message):
        dataset.load(tmp_path / "bad.csv")


def test_wrong_shape_arrays_are_refused():
    """Angles that are not (sequences, steps, joints) or disagree with the joints are refused."""
    with pytest.raises(DataError, match=r"expected \(sequences, steps >= 2, joints\)"):
        dataset.TeachingData(np.zeros((5, 2)), [5], ("a", "b"), [[0, 1], [0, 1]])
    with pytest.raises(DataError, match="angles have 3 joints, joint_names 2"):
        dataset.TeachingData(np.zeros((1, 5, 3)), [5], ("a", "b"), [[0, 1], [0, 1]])


def test_own_spec_generates_data(tmp_path):
    """A user's spec (from JSON) generates labelled data with its own joints and patterns."""
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(own_spec()))
    spec = TeachingSpec.load(path)
    d = dataset.generate(spec, sequences=2, cycles=30, seed=3)
    assert d.angles.shape == (2, 300, 2)
    assert d.joint_names == ("j1", "j2")
    states = [spec.pfsm.state_names[i] for i in d.cycle_states[0]]
    assert states[0] == "X"
    assert all(b == "Z" for a, b in itertools.pairwise(states) if a == "Y")  # Y always goes to Z


def _broken(path: str, value):
    spec = own_spec()
    node = spec
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[k]
    if value is None:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return spec


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (
            "pfsm.states.X.next",
            {"X": 0.5, "Y": 0.4},
            r"pfsm.states.X.next: probabilities sum to 0.9",
        ),
        ("pfsm.states.Y.next", {"W": 1.0}, r"unknown state 'W'"),
        ("pfsm.states.Y.pattern", "jump", r"unknown pattern 'jump'"),
        ("pfsm.initial", "Q", r"pfsm.initial: unknown state 'Q'"),
        (
            "patterns.up.j1",
            [{"amplitude": 0.9, "from": 0.0, "to": 1.0}],
            r"patterns.up: step 5 puts j1 at 0.9000 rad, outside",
        ),
        (
            "patterns.up.j1",
            [{"amplitude": 0.5, "from": 0.0, "to": 0.3}],
            r"moves .* rad in one step",
        ),
        ("patterns.up.j3", [], r"unknown joint 'j3'"),
        (
            "patterns.wave.samples",
            [[0.0, 0.0]] * 9,
            r"patterns.wave.samples: shape \(9, 2\), expected \(10, 2\)",
        ),
        ("cycle_length", 1, "cycle_length: an integer >= 2"),
        ("rest", None, "rest: missing"),
        ("colour", "red", r"unknown keys \['colour'\]"),
    ],
)
def test_bad_specs_are_refused(path, value, message):
    """PFSM rows not summing to 1, unknown states/patterns/joints, patterns outside the limits
    or too fast, bad shapes, missing or unknown keys: each refused with its key path."""
    with pytest.raises(DataError, match=message):
        TeachingSpec.from_dict(_broken(path, value))
