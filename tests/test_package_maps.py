"""The package maps keep up with the packages: the README's "What is where" table and each
package's docstring name every subpackage, and the README's `torobo bench` line names every
benchmark, so that a new room is found where a reader looks first."""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

import pytest

from torobo.tools.bench.registry import BENCHMARKS

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
README = (ROOT / "README.md").read_text()


def _folder(package: str) -> str:
    """The folder of `package` from the repository root, with a trailing slash: its import
    path followed through torobo/'s links to the top-level folders (torobo/hal ->
    torobo_hal/)."""
    return (ROOT / package.replace(".", "/")).resolve().relative_to(ROOT).as_posix() + "/"


def _subpackages(package: str) -> list[str]:
    return [p for p in PACKAGES if p.rpartition(".")[0] == package]


def _table() -> dict[str, str]:
    """The rows of the README's "What is where" table: folder cell -> the row's text."""
    section = README[README.index("## What is where") :].split("\n## ")[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        folder = re.fullmatch(r"`([^`]+/)`", cells[0])
        if line.startswith("|") and folder:
            rows[folder.group(1)] = line
    return rows


def test_the_table_names_every_package():
    """Each package has a row of the table (its folder, or one inside it), or is named as
    `name/` in its parent's row."""
    rows = _table()
    for package in PACKAGES:
        folder = _folder(package)
        own = any(f.startswith(folder) for f in rows)
        parent = _folder(package.rpartition(".")[0]) if "." in package else None
        named = parent in rows and f"`{folder.removeprefix(parent)}`" in rows[parent]
        assert own or named, f"README's What is where table does not name {folder} ({package})"


@pytest.mark.parametrize("package", [p for p in PACKAGES if _subpackages(p)])
def test_each_docstring_names_its_subpackages(package):
    """A package's docstring names each subpackage by its folder (`name/`) or its import name."""
    init = ROOT / _folder(package) / "__init__.py"
    doc = ast.get_docstring(ast.parse(init.read_text())) or ""
    for sub in _subpackages(package):
        folder = _folder(sub).removeprefix(_folder(package))
        assert folder in doc or sub in doc, f"{init.relative_to(ROOT)} does not name {folder}"


def test_the_readme_lists_every_benchmark():
    """The README's `torobo bench` line names every benchmark of the registry, and no other."""
    line = re.search(r"^\| `torobo bench ([^`]+)`", README, re.MULTILINE)
    assert line, "README has no `torobo bench` line in its commands table"
    names = {n.strip() for n in line.group(1).split("\\|")}
    assert names == set(BENCHMARKS)
