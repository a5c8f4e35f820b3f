"""The bundled paper models: they load as the paper's network with their teaching spec, their
error regression predicts unseen teaching data better than "the next step equals this one"
(model 1's does not: a strict expected failure records it), and their prior generation plays
the four patterns."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from torobo.configs import PAPER_MODELS
from torobo.pvrnn import dataset
from torobo.pvrnn.analysis import analyze
from torobo.pvrnn.checkpoint import load_model
from torobo.pvrnn.config import paper_config
from torobo.pvrnn.generation import generate
from torobo.pvrnn.regression import RegressionSettings, regress_sequence
from torobo.pvrnn.spec import TeachingSpec, paper_spec


@pytest.mark.parametrize("name", list(PAPER_MODELS))
def test_bundled_model_is_the_papers_network(name):
    """Each bundled model is the paper's architecture, carries the paper's teaching spec and
    a model card of its training (seed, epochs, data fingerprint)."""
    folder = PAPER_MODELS[name]
    model = load_model(folder)
    assert model.cfg.architecture() == paper_config().architecture()
    assert TeachingSpec.from_dict(model.spec).patterns.keys() == paper_spec().patterns.keys()
    card = json.loads((folder / "model.json").read_text())
    assert card["training"]["epochs"] >= 5000
    assert len(card["data"]["sha256"]) == 64
    assert (folder / "training.png").stat().st_size > 10_000


INTERACTION_PROPOSAL = 0.1  # the error regression of the interaction (SessionSettings.proposal)


@pytest.mark.integration
@pytest.mark.parametrize("name", list(PAPER_MODELS))
def test_error_regression_beats_repeating_the_last_step(name):
    """On unseen teaching data (another seed: A, then C, then D), a bundled model's one-step
    predictions with the interaction's error regression (the proposal r = 0.1) are closer to
    the movement than repeating the current posture. Without the proposal, model 1 does not
    follow the switch from A to C for four cycles (one-step RMS 2.1x that of repeating; with
    it 0.75x; docs/pvrnn.md)."""
    model = load_model(PAPER_MODELS[name])
    x = dataset.generate(paper_spec(), sequences=1, cycles=40, seed=5).sequence(0)
    out = regress_sequence(model, x, RegressionSettings(proposal=INTERACTION_PROPOSAL))
    er_rms = np.sqrt(np.mean((out["prediction"][:-1] - x[1:]) ** 2))
    repeat_rms = np.sqrt(np.mean((x[:-1] - x[1:]) ** 2))
    assert er_rms < 0.8 * repeat_rms


def test_prior_generation_plays_the_four_patterns():
    """Free-running from the prior, the bundled model 1 plays recognisable patterns (at least
    90 % of the steps are classified) and more than one of them."""
    model = load_model(PAPER_MODELS["model1"])
    angles = generate(model, steps=4000, seed=0).angles[0]
    result = analyze(angles, paper_spec())
    assert result["unclassified_fraction"] < 0.1
    assert sum(1 for n in result["cycles_per_pattern"].values() if n > 0) >= 2


TRAINED = sorted((Path(__file__).resolve().parents[2] / "trained" / "paper").glob("model*"))


@pytest.mark.parametrize("folder", TRAINED, ids=lambda f: f.name)
def test_trained_50000_epoch_model_is_the_papers_network_with_its_evaluation(folder):
    """The 50,000-epoch models waiting to be bundled (trained/) load as the paper's network,
    and each card holds the evaluation it was chosen by (trained/README.md)."""
    model = load_model(folder)
    assert model.cfg.architecture() == paper_config().architecture()
    card = json.loads((folder / "model.json").read_text())
    assert card["training"]["epochs"] == 50_000
    evaluation = card["evaluation"]
    assert evaluation["prior_transitions"]["steps"] == 200_000
    assert set(evaluation["error_regression_switches"]["followed"]) == {
        "w0.01", "w0.1", "w0.01_proposal0.1", "w0.1_proposal0.1"
    }
    assert evaluation["selection"]


def test_the_three_trained_models_are_there():
    assert [f.name for f in TRAINED] == ["model1", "model2", "model3"]
