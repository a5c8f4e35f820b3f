"""Online error regression and the PV-RNN planner: the window mechanics of LibPvrnn's
procedure, meta-priors, determinism, following a switching sequence, the planner interface."""

from __future__ import annotations

import copy
import subprocess
import sys

import numpy as np
import pytest
import torch

from tests.pvrnn_helpers import tiny_training_config
from torobo.controllers.planners.planner import Planner
from torobo.pvrnn import dataset
from torobo.pvrnn.checkpoint import Checkpoint, PvrnnModel, save_checkpoint
from torobo.pvrnn.errors import RegressionError
from torobo.pvrnn.generation import generate
from torobo.pvrnn.model import forward
from torobo.pvrnn.params import init_params
from torobo.pvrnn.planner import PvrnnPlanner
from torobo.pvrnn.reference import tensors
from torobo.pvrnn.regression import ErrorRegression, RegressionSettings, regress_sequence
from torobo.pvrnn.spec import paper_spec
from torobo.pvrnn.training import Trainer, TrainSettings

torch.set_num_threads(1)  # the test machine's cores are shared


@pytest.fixture(scope="module")
def spec():
    return paper_spec()


@pytest.fixture(scope="module")
def untrained(spec):
    cfg = tiny_training_config(spec)
    return PvrnnModel(cfg, init_params(cfg, 0, np.float64), spec.to_dict())


@pytest.fixture(scope="module")
def trained(spec):
    """A small network trained briefly on the paper's patterns (4 x 10 cycles)."""
    data = dataset.generate(spec, sequences=4, cycles=10, seed=1)
    cfg = tiny_training_config(spec, layers=((24, 3, 2.0), (10, 2, 6.0)))
    trainer = Trainer(cfg, data, TrainSettings(lr=0.03, seed=0))
    for _ in range(100):
        trainer.run_epoch()
    return PvrnnModel(cfg, trainer.params, spec.to_dict()).to(np.float64)


class ZeroNoise:
    """Stands in for the generator: eps = 0 everywhere."""

    def standard_normal(self, shape):
        return np.zeros(shape)


def test_window_grows_then_slides(untrained, spec):
    """The window holds 1, 2, ..., t_w observations, then the last t_w; it starts counting as
    t = 1 of the sequence (beta, N(0, 1) prior) until it first slides."""
    er = ErrorRegression(untrained, RegressionSettings(window=4, iterations=2))
    x = np.tile(spec.patterns["A"], (2, 1))
    sizes, starts = [], []
    for k in range(7):
        r = er.step(x[k])
        sizes.append(r.window)
        starts.append(er.at_start)
        assert er.A_mu[0].shape[1] == min(k + 2, 4)  # a copy of the newest A for the next step
    assert sizes == [1, 2, 3, 4, 4, 4, 4]
    assert starts == [True, True, True, False, False, False, False]
    # after the step the oldest observation has left: the next one completes the window again
    np.testing.assert_allclose(np.stack(er.targets), untrained.encoding.encode(x[4:7]))


def test_sliding_window_is_consistent_with_one_long_run(untrained, spec):
    """With no noise and A kept at its start value (lr ~ 0), the prediction at every step equals
    one forward run over the whole history then one prior step: the saved state at the window
    start follows the dropped steps exactly."""
    model, cfg = untrained, untrained.cfg
    settings = RegressionSettings(window=3, iterations=1, lr=1e-14, dtype="float64")
    er = ErrorRegression(model, settings)
    er.reset()
    er.rng = ZeroNoise()
    x = np.concatenate([spec.patterns["B"], spec.patterns["D"][:5]])
    for k in range(len(x)):
        pred = er.step(x[k]).prediction_softmax
        A = [torch.zeros(1, k + 1, z, dtype=torch.float64) for z in cfg.z_sizes]
        eps = [torch.zeros(1, k + 2, z, dtype=torch.float64) for z in cfg.z_sizes]
        ref = forward(tensors(model.params), cfg, A, A, eps).log_p[0, k + 1].exp().numpy()
        np.testing.assert_allclose(pred, ref, rtol=1e-8, atol=1e-10)


def test_only_the_window_adaptive_variables_change(untrained, spec):
    """Weights stay untouched; A inside the window move away from their initial guess."""
    before = {k: v.copy() for k, v in untrained.params.items()}
    er = ErrorRegression(untrained, RegressionSettings(window=5, iterations=5, lr=0.1))
    for q in spec.patterns["C"][:8]:
        er.step(q)
    assert all(np.array_equal(before[k], untrained.params[k]) for k in before)
    assert np.abs(er.A_mu[0]).max() > 0.05


def test_same_seed_same_predictions(untrained, spec):
    """Two regressions with one seed give identical predictions; another seed differs."""
    x = spec.patterns["D"][:6]

    def run(seed):
        er = ErrorRegression(untrained, RegressionSettings(window=3, iterations=3, seed=seed))
        return np.stack([er.step(q).prediction for q in x])

    np.testing.assert_array_equal(run(0), run(0))
    assert not np.array_equal(run(0), run(1))


def test_meta_prior_changes_between_steps(untrained, spec):
    """A large w pins the posterior to the prior (small KL); a w of 0 lets it go."""
    x = spec.patterns["A"]

    def kl_after(w):
        er = ErrorRegression(untrained, RegressionSettings(window=6, iterations=10, lr=0.1))
        for q in x[:6]:
            er.step(q)
        er.set_meta_priors(w=w)
        for q in x[6:12]:
            r = er.step(q)
        return sum(r.kl)

    assert kl_after([100.0, 100.0]) < 0.5 * kl_after([0.0, 0.0])


def test_error_regression_follows_a_switching_sequence_better_than_prior_generation(trained, spec):
    """On a sequence switching A -> C -> D -> A -> B, the one-step predictions of error
    regression are much closer to the movement than free-running prior generation is."""
    x = np.concatenate([spec.patterns[p] for p in "ACDAB"])
    out = regress_sequence(trained, x, RegressionSettings(window=8, iterations=8, lr=0.1))
    er_rms = np.sqrt(np.mean((out["prediction"][:-1] - x[1:]) ** 2))
    gen = generate(trained, steps=len(x), seed=0, batch=4)
    open_rms = np.sqrt(np.mean((gen.angles[:, 1:] - x[1:]) ** 2))
    assert er_rms < 0.6 * open_rms
    assert er_rms < 0.25


def test_planner_implements_the_interface(trained, spec):
    """PvrnnPlanner is a Planner: reset, step returns finite targets inside the joint ranges,
    diagnostics carry prediction error, KL and latent statistics per layer."""
    planner = PvrnnPlanner(
        trained, RegressionSettings(window=4, iterations=3), joint_names=spec.joint_names
    )
    assert isinstance(planner, Planner)
    assert planner.diagnostics() == {}
    planner.reset(spec.rest)
    for q in spec.patterns["A"][:5]:
        target = planner.step(q)
        assert target.shape == (4,)
        assert np.all(np.isfinite(target))
        assert np.all((target >= spec.joint_ranges[:, 0]) & (target <= spec.joint_ranges[:, 1]))
    d = planner.diagnostics()
    for key in (
        "prediction_error",
        "step_error",
        "kl_layer1",
        "kl_layer2",
        "mu_p_layer2",
        "sigma_q_layer1",
        "next_mu_p_layer1",
        "w_layer1",
    ):
        assert key in d
    assert d["mu_q_layer1"].shape == (3,)
    planner.set_meta_priors(w=[0.05, 0.05])
    planner.step(spec.patterns["A"][5])
    assert planner.diagnostics()["w_layer2"] == 0.05


def test_bad_settings_and_observations(untrained, spec):
    """Window or iterations < 1, a window longer than the sequence, NaN or misshapen
    observations, w of the wrong length and a model of other joints are refused."""
    with pytest.raises(RegressionError, match="window must be an integer >= 1"):
        RegressionSettings(window=0)
    with pytest.raises(RegressionError, match="iterations must be an integer >= 1"):
        RegressionSettings(iterations=0)
    with pytest.raises(RegressionError, match="lr must be > 0"):
        RegressionSettings(lr=-1.0)
    with pytest.raises(
        RegressionError, match="window of 30 steps is larger than the 20 steps of the sequence"
    ):
        regress_sequence(untrained, spec.patterns["A"], RegressionSettings(window=30))
    er = ErrorRegression(untrained, RegressionSettings(window=3, iterations=1))
    with pytest.raises(RegressionError, match="is not finite"):
        er.step(np.array([0.3, np.nan, 0.3, 1.2]))
    with pytest.raises(RegressionError, match=r"observation of shape \(3,\), expected \(4,\)"):
        er.step(np.zeros(3))
    with pytest.raises(RegressionError, match="w: give one finite value >= 0 per layer"):
        er.set_meta_priors(w=[0.1])
    with pytest.raises(RegressionError, match="the model plans"):
        PvrnnPlanner(untrained, joint_names=["right_arm/joint_1", "left_arm/joint_1", "a", "b"])
    planner = PvrnnPlanner(untrained)
    with pytest.raises(RegressionError, match="planner input of shape"):
        planner.reset(np.zeros(5))


@pytest.mark.integration
def test_planner_on_the_fast_path_never_loads_torch(tmp_path, untrained):
    """A process that loads a checkpoint and plans with the fast engine (as `torobo run
    --planner pvrnn`, the proposal regression included) has not imported torch; choosing the
    reference engine imports it."""
    path = save_checkpoint(tmp_path / "m.safetensors", Checkpoint(untrained.cfg, untrained.params))
    script = f"""
import sys
import numpy as np
from torobo.tools.cli.main import build_parser
from torobo.pvrnn.planner import PvrnnPlanner
from torobo.pvrnn.regression import RegressionSettings
build_parser()
engine = sys.argv[1]
planner = PvrnnPlanner.from_checkpoint(
    {str(path)!r}, RegressionSettings(window=3, iterations=2, proposal=0.5, engine=engine)
)
planner.reset(np.zeros(4))
for _ in range(4):
    planner.step(np.full(4, 0.1))
print("torch" in sys.modules)
"""
    for engine, loaded in (("fast", "False"), ("reference", "True")):
        out = subprocess.run(
            [sys.executable, "-c", script, engine], capture_output=True, text=True, check=True
        )
        assert out.stdout.split()[-1] == loaded, out.stderr


def test_window_of_one_keeps_the_warm_start(untrained, spec):
    """With a one-step window the next step starts from the newest regressed A (not from
    zero), as with longer windows."""
    er = ErrorRegression(untrained, RegressionSettings(window=1, iterations=3, lr=0.1))
    er.step(spec.patterns["A"][0])
    assert er.A_mu[0].shape[1] == 1
    assert np.abs(er.A_mu[0]).max() > 0.0


def test_proposal_keeps_the_window_of_lower_free_energy(trained, spec):
    """With a proposal, each step reports the lower of the two windows' free energies F^int at
    w: what the regression alone, and what the proposal at r w, would have reached from the
    state before the step (replayed on copies). On a switching sequence at a high w the
    proposal's window is taken at some steps and not at others; the same seed repeats it."""
    x = np.concatenate([spec.patterns[p] for p in "ACDAB"])
    settings = RegressionSettings(window=8, iterations=8, lr=0.1, w=(0.5, 0.5), proposal=0.1)
    er = ErrorRegression(trained, settings)
    taken, predictions = [], []
    for q in x:
        alone = copy.deepcopy(er)
        alone_step = alone._step(q, alone.w, alone.beta)
        proposal = copy.deepcopy(er._proposal)
        proposal_step = proposal._step(q, er.w, er.beta)
        step = er.step(q)
        assert step.free_energy == min(alone_step.free_energy, proposal_step.free_energy)
        taken.append(step.proposal_taken)
        predictions.append(step.prediction)
    assert any(taken)
    assert not all(taken)
    again = ErrorRegression(trained, settings)
    np.testing.assert_array_equal(
        np.stack(predictions), np.stack([again.step(q).prediction for q in x])
    )


def test_proposal_setting_is_checked():
    for bad in (0.0, 1.0, -0.5, "0.1"):
        with pytest.raises(RegressionError, match=r"proposal must be None or a factor of w"):
            RegressionSettings(proposal=bad)
