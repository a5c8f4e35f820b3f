"""The README's "your own patterns" recipe, command by command as the README writes it (read
from the README), on small sizes: a spec, its teaching data, a short training, a prior
generation analysed, the trained model driving the simulated robot, and its figure."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from torobo.tools.cli import main

pytestmark = pytest.mark.integration

README = Path(__file__).resolve().parents[2] / "README.md"
SMALL = {  # the recipe's commands on sizes a test can afford
    "dataset --spec": ["--sequences", "2", "--cycles", "8"],
    "train": ["--epochs", "3", "--checkpoint-every", "3", "--quiet"],
    "generate": ["--steps", "200", "--quiet"],
    "run": ["--duration", "1", "--quiet"],
}


def _recipe() -> list[list[str]]:
    """The commands of the README's recipe block, each split into its words."""
    text = README.read_text()
    block = re.search(r"## Your own patterns.*?```bash\n(.*?)```", text, re.S).group(1)
    commands = []
    for line in block.splitlines():
        code = line.split("#")[0]
        for part in code.split("&&"):
            words = shlex.split(part)
            if words:
                assert words[0] == "torobo", line
                commands.append(words[1:])
    return commands


def test_readme_recipe_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    commands = _recipe()
    assert len(commands) == 6  # five lines, one of two commands
    for words in commands:
        if words[:2] == ["dataset", "--print-spec"]:
            assert main(words[:2]) == 0
            Path(words[3] if len(words) > 3 else "my_spec.json").write_text(capsys.readouterr().out)
            continue
        words = [w for w in words if w != ">"]
        if words[0] == "train":
            i = words.index("--minutes")
            del words[i : i + 2]
        if words[0] == "run":
            i = words.index("--duration")
            del words[i : i + 2]
            words += ["--out", "runs/played"]
        key = next((k for k in SMALL if " ".join(words).startswith(k)), None)
        assert main(words + SMALL.get(key, [])) == 0, words
    assert main(["view", "runs/played"]) == 0
    assert Path("runs/played/view.png").stat().st_size > 10_000
