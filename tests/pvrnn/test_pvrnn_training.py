"""Training, Adam and checkpoints: the loss falls, runs are reproducible and resumable,
checkpoints round-trip and foreign ones are refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from tests.pvrnn_helpers import tiny_training_config
from torobo.pvrnn import dataset
from torobo.pvrnn.adam import AdamSettings, AdamState, adam_step
from torobo.pvrnn.checkpoint import load_checkpoint, load_model, save_checkpoint
from torobo.pvrnn.errors import CheckpointError, ModelConfigError
from torobo.pvrnn.spec import paper_spec
from torobo.pvrnn.training import Trainer, TrainSettings

torch.set_num_threads(1)  # the test machine's cores are shared


@pytest.fixture(scope="module")
def tiny():
    spec = paper_spec()
    data = dataset.generate(spec, sequences=2, cycles=4, seed=2)
    return spec, data, tiny_training_config(spec)


def test_adam_equals_torch_adam():
    """The written-out Adam gives torch.optim.Adam's parameters step after step."""
    g = torch.Generator().manual_seed(0)
    p_ref = torch.randn(5, 3, generator=g, dtype=torch.float64, requires_grad=True)
    p = {"x": p_ref.detach().numpy().copy()}
    opt = torch.optim.Adam([p_ref], lr=0.05, eps=1e-4)
    state = AdamState()
    for _ in range(20):
        grad = torch.randn(5, 3, generator=g, dtype=torch.float64)
        p_ref.grad = grad.clone()
        opt.step()
        adam_step(p, {"x": grad.numpy()}, state, AdamSettings(lr=0.05, eps=1e-4))
    np.testing.assert_allclose(p["x"], p_ref.detach().numpy(), rtol=1e-13, atol=1e-15)


def test_tiny_training_lowers_the_loss_tenfold(tiny):
    """150 epochs on 2 x 80 steps lower the free energy by more than 10x."""
    _, data, cfg = tiny
    trainer = Trainer(cfg, data, TrainSettings(lr=0.03, seed=0))
    first = trainer.run_epoch().loss
    for _ in range(149):
        last = trainer.run_epoch()
    assert first / last.loss > 10.0
    assert last.pred_error < last.loss  # the KL terms count too


def test_same_seed_same_result_other_seed_other_result(tiny):
    """Two runs with one seed end with identical weights; another seed differs."""
    _, data, cfg = tiny

    def train(seed):
        t = Trainer(cfg, data, TrainSettings(lr=0.01, seed=seed, dtype="float64"))
        for _ in range(15):
            t.run_epoch()
        return t.params

    a, b, c = train(0), train(0), train(1)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["output.W_o"], c["output.W_o"])


def test_result_does_not_depend_on_the_thread_count(tiny):
    """Two threads (the batch's halves at once, the next epoch's noise on the second thread)
    give bit for bit the weights, A and losses of one thread."""
    _, data, cfg = tiny

    def train(threads):
        t = Trainer(cfg, data, TrainSettings(lr=0.01, seed=4, dtype="float32", threads=threads))
        return t, [t.run_epoch().loss for _ in range(6)]

    (one, l1), (two, l2) = train(1), train(2)
    assert l1 == l2
    assert all(np.array_equal(one.params[k], two.params[k]) for k in one.params)
    pairs = zip(one.A_mu + one.A_sigma, two.A_mu + two.A_sigma, strict=True)
    assert all(np.array_equal(a, b) for a, b in pairs)


def test_resumed_run_equals_uninterrupted_run(tmp_path, tiny):
    """Training 8 epochs, saving, loading and training 7 more equals 15 epochs in one go."""
    _, data, cfg = tiny
    settings = TrainSettings(lr=0.01, seed=3, dtype="float64")
    straight = Trainer(cfg, data, settings)
    for _ in range(15):
        straight.run_epoch()
    first = Trainer(cfg, data, settings)
    for _ in range(8):
        first.run_epoch()
    save_checkpoint(tmp_path / "m.safetensors", first.checkpoint())
    resumed = Trainer(cfg, data, settings, resume=load_checkpoint(tmp_path / "m.safetensors"))
    assert resumed.epoch == 8
    for _ in range(7):
        resumed.run_epoch()
    for k in straight.params:
        np.testing.assert_array_equal(resumed.params[k], straight.params[k])
    np.testing.assert_array_equal(resumed.A_mu[0], straight.A_mu[0])


def test_checkpoint_round_trip(tmp_path, tiny):
    """Weights, A, Adam moments, epoch, spec and fingerprint come back unchanged; the card is
    written beside the tensors; load_model gives the weights in float64."""
    spec, data, cfg = tiny
    trainer = Trainer(cfg, data, TrainSettings(lr=0.01, seed=0))
    for _ in range(3):
        trainer.run_epoch()
    path = save_checkpoint(tmp_path / "m.safetensors", trainer.checkpoint(), card={"hello": 1})
    back = load_checkpoint(path, expect=cfg)
    assert back.epoch == 3
    assert back.cfg == cfg
    assert back.spec == spec.to_dict()
    assert back.fingerprint == data.fingerprint()
    for k, v in trainer.params.items():
        assert np.array_equal(back.params[k], v)
    assert np.array_equal(back.A_sigma[1], trainer.A_sigma[1])
    assert back.adam.step == 3
    assert np.array_equal(back.adam.v["train.layer1.A_mu"], trainer.adam.v["train.layer1.A_mu"])
    assert json.loads(path.with_suffix(".json").read_text()) == {"hello": 1}
    model = load_model(path)
    assert model.params["layer1.W_dd"].dtype == np.float64
    np.testing.assert_allclose(model.params["layer1.W_dd"], trainer.params["layer1.W_dd"])


def test_foreign_checkpoints_are_refused(tmp_path, tiny):
    """Another architecture, another format version, a missing or misshapen tensor, a file
    that is no checkpoint: each fails with a message saying what differs."""
    spec, data, cfg = tiny
    trainer = Trainer(cfg, data, TrainSettings(seed=0))
    path = save_checkpoint(tmp_path / "m.safetensors", trainer.checkpoint())
    other = tiny_training_config(spec, layers=((12, 3, 2.0), (6, 1, 6.0)))
    with pytest.raises(
        CheckpointError, match=r"checkpoint architecture .* differs from the expected"
    ):
        load_checkpoint(path, expect=other)
    with pytest.raises(CheckpointError, match="cannot resume: checkpoint architecture"):
        Trainer(other, data, TrainSettings(), resume=load_checkpoint(path))
    small = dataset.generate(spec, sequences=1, cycles=4, seed=2)
    with pytest.raises(
        CheckpointError, match=r"\(sequences, steps\) = \(2, 80\), the data has \(1, 80\)"
    ):
        Trainer(cfg, small, TrainSettings(), resume=load_checkpoint(path))

    tensors = load_file(str(path))
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        meta = f.metadata()
    save_file(tensors, str(tmp_path / "v2.safetensors"), metadata={**meta, "format_version": "2"})
    with pytest.raises(
        CheckpointError, match="checkpoint format version 2, this code reads version 1"
    ):
        load_checkpoint(tmp_path / "v2.safetensors")
    missing = {k: v for k, v in tensors.items() if k != "layer2.b_h"}
    save_file(missing, str(tmp_path / "missing.safetensors"), metadata=meta)
    with pytest.raises(CheckpointError, match=r"missing \['layer2.b_h'\]"):
        load_checkpoint(tmp_path / "missing.safetensors")
    bent = {**tensors, "layer1.W_zd": torch.zeros(12, 5)}
    save_file(bent, str(tmp_path / "bent.safetensors"), metadata=meta)
    with pytest.raises(
        CheckpointError, match=r"layer1.W_zd has shape \(12, 5\), expected \(12, 2\)"
    ):
        load_checkpoint(tmp_path / "bent.safetensors")
    save_file(tensors, str(tmp_path / "alien.safetensors"), metadata={"format": "something"})
    with pytest.raises(CheckpointError, match="not a PV-RNN checkpoint"):
        load_checkpoint(tmp_path / "alien.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="not a readable safetensors file"):
        load_checkpoint(tmp_path / "junk.safetensors")
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "nothing.safetensors")


def test_bad_training_settings(tiny):
    """Unknown dtype, non-positive learning rate and data of other joints are refused."""
    _, data, cfg = tiny
    with pytest.raises(ModelConfigError, match="dtype 'float16'"):
        TrainSettings(dtype="float16")
    with pytest.raises(ModelConfigError, match="learning rate must be > 0"):
        TrainSettings(lr=0.0)
    other = dataset.TeachingData(data.angles, data.lengths, ("a", "b", "c", "d"), data.joint_ranges)
    with pytest.raises(ModelConfigError, match="data joints"):
        Trainer(cfg, other, TrainSettings())
