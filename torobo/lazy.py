"""Package faces that import a module only when one of its names is first used (PEP 562), so
that importing a light module of a package does not load the heavy ones (torch, MuJoCo).

A face lists its names once, as imports under `if TYPE_CHECKING:`: type checkers and IDEs read
them there, and `exports` reads the same block to know which module holds each name (as
scientific Python's lazy_loader reads a package's stub)."""

from __future__ import annotations

import ast
import importlib
from collections.abc import Callable
from pathlib import Path


def exports(package: str, face: str) -> Callable[[str], object]:
    """The `__getattr__` of the face of `package`, the file `face` (its `__init__.py`), that
    re-exports each name the face imports under `if TYPE_CHECKING:`, from its module."""
    home = {
        alias.asname or alias.name: node.module
        for block in ast.parse(Path(face).read_text()).body
        if isinstance(block, ast.If) and ast.unparse(block.test) == "TYPE_CHECKING"
        for node in block.body
        if isinstance(node, ast.ImportFrom) and node.module is not None
        for alias in node.names
    }

    def attribute(name: str) -> object:
        if name not in home:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(home[name]), name)

    return attribute
