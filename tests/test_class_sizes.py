"""No class of the library is over 250 lines or 20 instance attributes: a class that holds every
concern at once is cut into parts with one concern each (python-canopen's `LocalNode` is the
model: an SDO server, an NMT slave and an EMCY producer), each tested without a bus.

Measured on the source (ast): the lines of the class statement, and the distinct `self.X`
assigned in its methods (a part's own attributes count for the part, not for its owner)."""

from __future__ import annotations

import ast

from tests.test_layers import MODULES

MAX_LINES = 250
MAX_ATTRIBUTES = 20


def _attributes(cls: ast.ClassDef) -> set[str]:
    """The names `X` of every `self.X = ...` (also annotated or augmented) in `cls`'s methods."""
    names = set()
    for node in ast.walk(cls):
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign | ast.AugAssign):
            targets = [node.target]
        else:
            continue
        for target in targets:
            for sub in ast.walk(target):
                if (
                    isinstance(sub, ast.Attribute)
                    and isinstance(sub.value, ast.Name)
                    and sub.value.id == "self"
                ):
                    names.add(sub.attr)
    return names


def _sizes() -> dict[str, tuple[int, int]]:
    """Every class of the library by its qualified name: (lines, instance attributes)."""
    out = {}
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                lines = node.end_lineno - node.lineno + 1
                out[f"{module}.{node.name}"] = (lines, len(_attributes(node)))
    return out


SIZES = _sizes()


def _over(size: tuple[int, int]) -> bool:
    return size[0] > MAX_LINES or size[1] > MAX_ATTRIBUTES


def test_no_class_over_the_limits():
    """Every class is at most 250 lines and 20 instance attributes."""
    over = {name: size for name, size in SIZES.items() if _over(size)}
    assert not over, "over 250 lines or 20 attributes (lines, attributes): " + ", ".join(
        f"{name} {size}" for name, size in sorted(over.items())
    )


def test_the_measure_counts_lines_and_attributes():
    """The measure on a known class: its statement's lines and its distinct attributes."""
    source = "class A:\n    def f(self):\n        self.x = 1\n        self.x += 1\n"
    source += "        self.y: int = 2\n"
    (cls,) = ast.parse(source).body
    assert cls.end_lineno - cls.lineno + 1 == 5
    assert _attributes(cls) == {"x", "y"}
