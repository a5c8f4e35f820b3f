"""Package faces that import a module only when one of its names is first used (PEP 562), so
that importing a light module of a package does not load the heavy ones (torch, MuJoCo)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence


def exports(package: str, modules: Mapping[str, Sequence[str]]) -> Callable[[str], object]:
    """The `__getattr__` of the face of `package` that re-exports, from each of its
    `modules` (by name within the package), the names listed."""
    home = {name: module for module, names in modules.items() for name in names}

    def attribute(name: str) -> object:
        if name not in home:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{home[name]}"), name)

    return attribute
