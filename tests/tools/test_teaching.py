"""Kinaesthetic teaching through `torobo teach`: data that loads and trains, and unknown
patterns refused."""

from __future__ import annotations

from torobo.pvrnn import dataset
from torobo.tools.cli import main


def test_teach_records_data_that_trains(tmp_path):
    """`torobo teach` moves the compliant robot through the scripted cycles and saves teaching
    data that loads and trains."""
    data_file = tmp_path / "taught.npz"
    assert main(["teach", "--patterns", "AB", "--out", str(data_file)]) == 0
    data = dataset.load(data_file)
    assert data.angles.shape == (1, 40, 4)
    assert data.cycle_labels.tolist() == [[0, 1]]
    run = tmp_path / "run"
    assert (
        main(["train", str(data_file), "--out", str(run), "--epochs", "2", "--layers", "8:2:2"])
        == 0
    )
    assert (run / "model.safetensors").is_file()


def test_teach_rejects_unknown_patterns(tmp_path, capsys):
    """A pattern letter the spec does not have is refused, naming the spec's patterns."""
    assert main(["teach", "--patterns", "AXB", "--out", str(tmp_path / "t.npz")]) == 2
    assert "use the spec's patterns A, B, C, D" in capsys.readouterr().err
