"""Files shared by the PV-RNN commands: teaching specs in YAML or JSON, and the code version
recorded in model cards."""

from __future__ import annotations

import json
import subprocess
import tomllib
from importlib import metadata
from pathlib import Path

import yaml

from torobo.pvrnn.errors import DataError
from torobo.pvrnn.spec import TeachingSpec, paper_spec


def load_spec(path: str | Path | None) -> TeachingSpec:
    """A teaching spec from a .yaml/.yml or .json file; None: the bundled paper spec."""
    if path is None:
        return paper_spec()
    path = Path(path)
    try:
        text = path.read_text()
        data = (
            yaml.safe_load(text) if path.suffix.lower() in (".yaml", ".yml") else json.loads(text)
        )
    except (OSError, yaml.YAMLError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: cannot read the teaching spec: {exc}") from exc
    try:
        return TeachingSpec.from_dict(data)
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from exc


def code_version() -> str:
    """`torobo-hri <version>`, plus the git commit (and `-dirty`) when run from a checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        version = metadata.version("torobo-hri")
    except metadata.PackageNotFoundError:  # run from a checkout: read pyproject.toml
        try:
            version = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            version = "unknown"

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()

    try:
        sha = git("rev-parse", "--short=12", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return f"torobo-hri {version}"
    return f"torobo-hri {version} (git {sha}{'-dirty' if dirty else ''})"
