"""The PV-RNN commands end to end on tiny settings: dataset, train (checkpoints, resume, log,
plot), generate, analyze, regress, bench; user errors exit 2 with one clear line."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch
import yaml

from tests.folder_holder import held_by_another_process
from tests.pvrnn_helpers import own_spec
from torobo.tools.cli import main

pytestmark = pytest.mark.integration

torch.set_num_threads(1)  # the test machine's cores are shared


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """Tiny data and a tiny model trained 6 epochs on two threads with checkpoints every 3."""
    root = tmp_path_factory.mktemp("cli")
    assert (
        main(
            [
                "dataset",
                "--sequences",
                "2",
                "--cycles",
                "4",
                "--seed",
                "1",
                "--out",
                str(root / "d.npz"),
            ]
        )
        == 0
    )
    args = [
        "train",
        str(root / "d.npz"),
        "--out",
        str(root / "run"),
        "--layers",
        "8:2:2,4:1:4",
        "--epochs",
        "6",
        "--checkpoint-every",
        "3",
        "--print-every",
        "3",
        "--lr",
        "0.01",
        "--threads",
        "2",
    ]
    assert main(args) == 0
    return root


def test_train_writes_model_card_log_plot_checkpoints(run_dir):
    """The run holds the model, its card (architecture, settings, data sha256, code version,
    format version), a 6-row log with KL per layer, the plot and two checkpoints."""
    run = run_dir / "run"
    card = json.loads((run / "model.json").read_text())
    assert card["format_version"] == 1
    assert [la["d"] for la in card["architecture"]["layers"]] == [8, 4]
    assert card["training"]["epochs"] == 6
    assert card["training"]["lr"] == 0.01
    assert len(card["data"]["sha256"]) == 64
    assert card["code_version"].startswith("torobo-hri")
    assert card["threads"] == 2  # --threads reaches the training
    with (run / "log.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["epoch"]) for r in rows] == [1, 2, 3, 4, 5, 6]
    assert set(rows[0]) >= {"loss", "pred_error", "kl_layer1", "kl_layer2"}
    assert (run / "training.png").stat().st_size > 1000
    assert sorted(p.name for p in (run / "checkpoints").glob("*.safetensors")) == [
        "epoch_000003.safetensors",
        "epoch_000006.safetensors",
    ]


def test_resume_and_its_refusals(run_dir, tmp_path, capsys):
    """--resume continues to the new epoch count; training into a used run without --resume,
    or resuming on other data, exits 2 with a message."""
    base = [
        "train",
        str(run_dir / "d.npz"),
        "--out",
        str(tmp_path / "r"),
        "--layers",
        "8:2:2,4:1:4",
        "--epochs",
        "2",
        "--print-every",
        "1",
    ]
    assert main(base) == 0
    assert main(base) == 2
    assert "already holds a model; pass --resume" in capsys.readouterr().err
    assert main([*base[:-4], "--epochs", "4", "--resume"]) == 0
    assert json.loads((tmp_path / "r" / "model.json").read_text())["training"]["epochs"] == 4
    with (tmp_path / "r" / "log.csv").open() as fh:
        assert [int(r["epoch"]) for r in csv.DictReader(fh)] == [1, 2, 3, 4]
    assert (
        main(
            [
                "dataset",
                "--sequences",
                "2",
                "--cycles",
                "4",
                "--seed",
                "9",
                "--out",
                str(tmp_path / "o.npz"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "train",
                str(tmp_path / "o.npz"),
                "--out",
                str(tmp_path / "r"),
                "--epochs",
                "5",
                "--resume",
            ]
        )
        == 2
    )
    assert "was trained on other data" in capsys.readouterr().err


def test_generate_analyze_regress(run_dir, tmp_path, capsys):
    """generate writes the trajectory (and latents); analyze prints the transition table as JSON
    (and scores teaching data against its labels); regress runs along a sequence."""
    assert (
        main(
            [
                "generate",
                str(run_dir / "run"),
                "--steps",
                "120",
                "--runs",
                "2",
                "--latents",
                "--out",
                str(tmp_path / "g.npz"),
            ]
        )
        == 0
    )
    with np.load(tmp_path / "g.npz") as z:
        assert z["angles"].shape == (2, 120, 4)
        assert z["d_layer1"].shape == (2, 120, 8)
    capsys.readouterr()
    assert main(["analyze", str(tmp_path / "g.npz"), "--out", str(tmp_path / "a.json")]) == 0
    result = json.loads((tmp_path / "a.json").read_text())
    assert [e["edge"] for e in result["transitions"]["edges"]] == [
        "S1->S2",
        "S1->S3",
        "S2->S4",
        "S3->S4",
        "S4->S1",
    ]
    assert result["steps"] == 240
    capsys.readouterr()
    assert main(["analyze", str(run_dir / "d.npz")]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["label_accuracy"] == 1.0
    assert "S1->S2" in out.err
    assert (
        main(
            [
                "regress",
                str(run_dir / "run"),
                str(run_dir / "d.npz"),
                "--steps",
                "12",
                "--window",
                "4",
                "--iterations",
                "2",
                "--out",
                str(tmp_path / "r.npz"),
            ]
        )
        == 0
    )
    with np.load(tmp_path / "r.npz") as z:
        assert z["prediction"].shape == (12, 4)


def test_regress_switches_reports_each_switch_of_pattern(run_dir, tmp_path, capsys):
    """--switches regresses every labelled sequence and reports one lag per switch of pattern
    (as many as the labels hold); data without labels is refused with one line."""
    from torobo.pvrnn import dataset

    data = dataset.load(run_dir / "d.npz")
    labels = data.cycle_labels
    expected = int(sum(np.count_nonzero(np.diff(row[row >= 0])) for row in labels))
    out = tmp_path / "s.json"
    args = ["regress", str(run_dir / "run"), str(run_dir / "d.npz"), "--switches"]
    small = ["--window", "4", "--iterations", "2", "--proposal", "0.1", "--out", str(out)]
    assert main([*args, *small]) == 0
    result = json.loads(out.read_text())
    assert result["switches"] == len(result["lags"]) == expected
    assert result["settings"]["proposal"] == 0.1
    assert f"{expected} switches" in capsys.readouterr().out
    unlabelled = tmp_path / "u.npz"
    dataset.TeachingData(data.angles, data.lengths, data.joint_names, data.joint_ranges).save(
        unlabelled
    )
    assert (
        main(["regress", str(run_dir / "run"), str(unlabelled), "--switches", "--out", str(out)])
        == 2
    )
    assert "--switches needs teaching data with cycle labels" in capsys.readouterr().err


def test_planner_from_a_trained_run(run_dir):
    """A planner loads from a run directory and plans the run's joints."""
    from torobo.pvrnn.planner import PvrnnPlanner
    from torobo.pvrnn.regression import RegressionSettings
    from torobo.pvrnn.spec import paper_spec

    spec = paper_spec()
    planner = PvrnnPlanner.from_checkpoint(
        run_dir / "run", RegressionSettings(window=3, iterations=2), joint_names=spec.joint_names
    )
    planner.reset(spec.rest)
    assert planner.step(spec.rest).shape == (4,)


def test_own_spec_from_yaml(tmp_path, capsys):
    """A user's YAML spec generates data; analyze recovers its labels with that spec."""
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(own_spec()))
    assert (
        main(
            [
                "dataset",
                "--spec",
                str(tmp_path / "s.yaml"),
                "--sequences",
                "1",
                "--cycles",
                "25",
                "--out",
                str(tmp_path / "d.npz"),
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["analyze", str(tmp_path / "d.npz"), "--spec", str(tmp_path / "s.yaml")]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["label_accuracy"] == 1.0
    assert [e["edge"] for e in result["transitions"]["edges"]] == ["X->Y", "Y->Z", "Z->X"]


def test_user_errors_exit_2_with_one_line(tmp_path, capsys):
    """NaN in a recording, a bad spec and a missing checkpoint are reported in one line."""
    (tmp_path / "nan.csv").write_text("# range j1 -1 1\nj1\n0.1\nnan\n0.2\n")
    assert main(["train", str(tmp_path / "nan.csv"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "nan.csv: angles contain 1 NaN or inf values" in err
    assert len(err.strip().splitlines()) == 1
    bad = own_spec()
    bad["pfsm"]["states"]["X"]["next"] = {"X": 0.7}
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert (
        main(["dataset", "--spec", str(tmp_path / "bad.json"), "--out", str(tmp_path / "d.npz")])
        == 2
    )
    assert "bad.json: pfsm.states.X.next: probabilities sum to 0.7" in capsys.readouterr().err
    assert main(["generate", str(tmp_path / "none"), "--out", str(tmp_path / "g.npz")]) == 2
    assert "no such checkpoint" in capsys.readouterr().err


@pytest.mark.slow  # 2 min: it compiles the kernels for each of its shapes in a fresh process
@pytest.mark.timeout(1800)
def test_bench_runs_on_small_settings(tmp_path):
    """`torobo bench pvrnn` times both implementations side by side and writes JSON. Its own
    timeout: each measuring process compiles the kernels it has no cache for (float32 and
    float64), which took more than the default 600 s beside two CPU-bound processes."""
    out = tmp_path / "b.json"
    args = ["bench", "pvrnn", "--epochs", "1", "--dtypes", "float64", "--er", "3:2"]
    args += ["--er-steps", "2", "--reference-er-steps", "1", "--skip-memory", "--out", str(out)]
    assert main([*args, "--pin", "0"]) == 0
    result = json.loads(out.read_text())
    assert result["pinned_cpu"] == 0
    training = result["train_epoch"]["float64"]
    assert training["fast"]["n"] == training["reference"]["n"] == 1
    assert {"median_s", "p99_s", "min_s"} <= set(training["fast"])
    assert set(training["warmup_s"]) == {"fast", "reference"}
    er = result["er_step"]["3x2"]
    assert er["fast_float32"]["n"] == 2
    assert er["reference_float64"]["n"] == 1
    assert er["speedup_reference_float64_over_fast_float32"]["median"] > 0
    assert set(er["warmup_s"]) == {"fast_float32", "fast_float64", "reference_float64"}
    # LibPvrnn's figures only as labelled reference values, never divided by
    assert "not in this run" in result["reference_values"]["source"]
    assert isinstance(result["vs_libpvrnn"], str)
    assert result["fast_engine_imported_torch"] is False  # its own process, no torch
    # float32, 30 x 30 and the commands' memory were not measured: the goals say so
    assert result["goals"]["train_epoch_s"]["measured"] == "not measured in this run"
    assert result["goals"]["run_planner_pvrnn_command_peak_rss_mib"]["goal"] == 200.0


def test_bench_goals_say_met_or_by_how_much_missed():
    """A goal met is `met`; a missed one carries measured / goal - 1."""
    from torobo.tools.bench.pvrnn import GOALS, goals

    out = goals({"train_epoch_s": 0.0975, "er_step_15x15_s": 0.3e-3})
    assert out["train_epoch_s"] == {
        "goal": 0.065,
        "measured": 0.0975,
        "met": False,
        "missed_by": pytest.approx(0.5),
    }
    assert out["er_step_15x15_s"]["met"] is True
    assert "missed_by" not in out["er_step_15x15_s"]
    assert set(out) == set(GOALS)


def test_bench_measures_a_whole_command_in_a_fresh_process(tmp_path):
    """The commands' peak RSS is the finished child's; a failing command raises with its
    error's last line."""
    from torobo.tools.bench.errors import BenchmarkError
    from torobo.tools.bench.pvrnn import _peak_rss_mib

    assert 5 < _peak_rss_mib(["--version"], None) < 200
    argv = ["train", "nope.npz", "--out", str(tmp_path / "r")]
    with pytest.raises(BenchmarkError, match=r"torobo train nope\.npz .* failed: .*nope\.npz"):
        _peak_rss_mib(argv, sorted(os.sched_getaffinity(0))[0])


def test_bench_refuses_a_cpu_it_may_not_use(capsys):
    """--pin names a CPU this process may not run on: one line, exit 2."""
    cpus = sorted(os.sched_getaffinity(0))
    assert main(["bench", "pvrnn", "--pin", str(cpus[-1] + 1)]) == 2
    assert f"this process may run on CPUs {cpus} only" in capsys.readouterr().err


def test_train_loads_neither_the_simulation_nor_torch(run_dir, tmp_path):
    """`torobo train` in a fresh process: no MuJoCo, Pinocchio or torch (the sweep package
    it takes its threads from once loaded the sessions' simulation: 413 MiB peak, now 290)."""
    code = (
        "import sys\nfrom torobo.tools.cli import main\n"
        f"assert main(['train', {str(run_dir / 'd.npz')!r}, '--out', {str(tmp_path / 'r')!r}, "
        "'--layers', '8:2:2,4:1:4', '--epochs', '1', '--quiet']) == 0\n"
        "print(sorted(m for m in ('mujoco', 'pinocchio', 'torch') if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True, timeout=300
    )
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_train_and_regress_refuse_bad_numbers(tmp_path, capsys):
    """Meta-priors that are not numbers and progress/checkpoint periods below 1 are refused
    with one line, before any model is written."""
    data = tmp_path / "d.npz"
    assert main(["dataset", "--out", str(data), "--sequences", "1", "--cycles", "2"]) == 0
    capsys.readouterr()
    run = tmp_path / "run"
    cases = [
        (["train", str(data), "--out", str(run), "--w", "abc"], "--w abc: give one number"),
        (["train", str(data), "--out", str(run), "--beta", "1,x"], "--beta 1,x: give one number"),
        (["train", str(data), "--out", str(run), "--print-every", "0"], "--print-every 0"),
        (["train", str(data), "--out", str(run), "--checkpoint-every", "0"], "must be at least 1"),
    ]
    for args, message in cases:
        assert main(args) == 2
        assert message in capsys.readouterr().err
    assert not (run / "model.safetensors").exists()


def test_training_stops_on_a_non_finite_loss(tmp_path, capsys, monkeypatch):
    """When the loss becomes NaN, training stops with a message and the last saved model is
    kept (never overwritten by the diverged state)."""
    from torobo.pvrnn.training import Trainer

    data = tmp_path / "d.npz"
    assert main(["dataset", "--out", str(data), "--sequences", "1", "--cycles", "2"]) == 0
    run = tmp_path / "run"
    args = ["train", str(data), "--out", str(run), "--layers", "6:2:2", "--epochs", "4"]
    assert main([*args, "--checkpoint-every", "2"]) == 0
    good = (run / "model.safetensors").read_bytes()
    original = Trainer.run_epoch

    def diverge(self):
        log = original(self)
        log.loss = float("nan")
        return log

    monkeypatch.setattr(Trainer, "run_epoch", diverge)
    capsys.readouterr()
    assert main([*args[:-1], "6", "--resume"]) == 2
    assert "the loss became nan at epoch 5" in capsys.readouterr().err
    assert (run / "model.safetensors").read_bytes() == good


def test_generate_and_regress_default_to_the_bundled_model(tmp_path):
    """Without a model argument, generate and regress use the bundled paper model 1."""
    data = tmp_path / "d.npz"
    assert main(["dataset", "--out", str(data), "--sequences", "1", "--cycles", "2"]) == 0
    assert main(["generate", "--steps", "50", "--out", str(tmp_path / "g.npz")]) == 0
    args = ["regress", str(data), "--steps", "20", "--window", "10", "--iterations", "3"]
    assert main([*args, "--out", str(tmp_path / "r.npz")]) == 0
    assert np.load(tmp_path / "r.npz")["prediction"].shape == (20, 4)


def test_resume_refuses_other_settings_and_a_folder_in_use(run_dir, tmp_path, capsys):
    """--resume with a --lr or --layers other than the run's is refused naming each, the
    value given and the run's (the run's own are kept otherwise); the run's own values are
    accepted; a run folder another process trains in is refused with its pid."""
    run = tmp_path / "run"
    shutil.copytree(run_dir / "run", run)
    base = ["train", str(run_dir / "d.npz"), "--out", str(run), "--epochs", "7", "--resume"]
    assert main([*base, "--lr", "0.02", "--layers", "8:2:2", "--seed", "0"]) == 2
    assert capsys.readouterr().err == (
        f"error: {run} holds a run of other settings (--layers 8:2:2 given, the run's "
        "8:2:2,4:1:4; --lr 0.02 given, the run's 0.01); resume without them (the run keeps its "
        "own) or train into another --out\n"
    )
    assert json.loads((run / "model.json").read_text())["training"]["epochs"] == 6
    with held_by_another_process(run, "training") as pid:
        assert main([*base, "--quiet"]) == 2
    assert capsys.readouterr().err == (
        f"error: {run} is in use by process {pid} (another training writing there); wait for "
        "it to end or choose another --out\n"
    )
    assert main([*base, "--lr", "1e-2", "--layers", "8:2:2,4:1:4", "--quiet"]) == 0
    assert json.loads((run / "model.json").read_text())["training"]["epochs"] == 7


def _cut(text: str) -> str:
    """The card cut right after its first key: where the cut lands does not depend on the
    card's numbers (cut at half its length, the JSON error depended on the training's wall
    time, and so on the machine's load)."""
    return text[: text.index(":") + 1]


def _card_edit(key: str, value: object):
    def edit(text: str) -> str:
        card = json.loads(text)
        section, _, name = key.partition(".")
        card[section][name] = value
        return json.dumps(card)

    return edit


@pytest.mark.parametrize(
    ("file", "edit", "message"),
    [
        ("model.json", _cut, "model.json: not a model card (Expecting value"),
        ("model.json", _card_edit("training.lr", "fast"), "training.lr is 'fast', not a number"),
        ("model.json", _card_edit("training.seed", -1), "training.seed is -1, not a whole"),
        ("model.json", _card_edit("data.path", [1]), "data.path is [1], not text"),
        ("log.csv", lambda t: t + "7,1\n", "log.csv: line 8 is not a row of the log (2 columns"),
        ("log.csv", lambda t: t + "x,1,1,1,1,1\n", "log.csv: line 8 is not a row of the log"),
        ("model.safetensors", lambda t: t[:100], "not a readable safetensors file"),
    ],
)
def test_a_tampered_run_is_one_line_to_resume_and_export(
    run_dir, tmp_path, capsys, file, edit, message
):
    """A run whose model card is cut short or holds a value of another type, whose log has an
    edited line, or whose model is truncated: `train --resume` and `export` exit 2 with one
    line naming the file and what is wrong, and change nothing."""
    run = tmp_path / "run"
    shutil.copytree(run_dir / "run", run)
    path = run / file
    path.write_bytes(edit(path.read_bytes().decode("latin1")).encode("latin1"))
    before = path.read_bytes()
    resume = ["train", str(run_dir / "d.npz"), "--out", str(run), "--epochs", "7", "--resume"]
    for args in ([*resume, "--quiet"], ["export", str(run), "--out", str(tmp_path / "e")]):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ")
        assert err.count("\n") == 1, err
        assert message in err
        assert str(path) in err or file == "model.safetensors"
    assert path.read_bytes() == before
