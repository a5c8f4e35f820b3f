"""The layering rules of README.md and docs/architecture.md, checked on the source: one import
root, arrows that point down only (between the packages, and inside the HAL, the controllers
and the tools), no import circle, no top-level import of ours but `torobo`, no choice by
`backend.type` outside the backend registry, and no class over 250 lines or 20 attributes.

Every import counts, also one deferred into a function or made for type checking only."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
# package: folder (the root package's own, and each folder linked into torobo/ as a subpackage)
LINKS = sorted(p for p in (ROOT / "torobo").iterdir() if p.is_symlink())
FOLDERS = {"torobo": "torobo"} | {f"torobo.{p.name}": str(p.readlink().name) for p in LINKS}
OLD_NAMES = ("torobo_hal", "estimators", "controllers", "pvrnn", "tools", "configs")
TEST_HELPERS = tuple(
    p.stem for p in (ROOT / "tests").glob("*.py") if not p.stem.startswith("test_")
)

# What each layer may import of ours (the root package's modules are layers of their own:
# errors, schema, files and compiling at the bottom, config, build and schema_doc composing the
# layers above).
# (import_root: the check of each top-level face that it is loaded by its `torobo.` name.)
BASE = {
    "torobo.errors",
    "torobo.schema",
    "torobo.files",
    "torobo.lazy",
    "torobo.compiling",
    "torobo.import_root",
}
LIBRARY = {*BASE, "torobo.configs", "torobo.hal", "torobo.estimators", "torobo.controllers"}
ALLOWED = {
    "torobo": {"torobo.errors"},
    "torobo.errors": set(),
    "torobo.schema": set(),
    "torobo.files": {"torobo.errors"},
    "torobo.lazy": set(),
    "torobo.compiling": set(),
    "torobo.import_root": set(),
    "torobo.configs": {"torobo.import_root"},
    "torobo.hal": BASE,
    "torobo.estimators": BASE,
    "torobo.pvrnn": {
        "torobo.errors",
        "torobo.files",
        "torobo.lazy",
        "torobo.compiling",
        "torobo.import_root",
    },
    "torobo.controllers": {
        *BASE,
        "torobo.configs",
        "torobo.hal",
        "torobo.estimators",
        "torobo.pvrnn",
    },
    "torobo.config": LIBRARY,
    "torobo.build": {*LIBRARY, "torobo.config"},
    "torobo.schema_doc": {"torobo.config"},
    "torobo.tools": {
        *LIBRARY,
        "torobo.pvrnn",
        "torobo.config",
        "torobo.build",
        "torobo.schema_doc",
    },
}
# Inside a package: each part may import the parts listed before it, not those after.
ORDER = {
    "torobo.controllers": ["errors", "law", "planners", "recording", "runtime"],
    "torobo.tools": ["interaction", "sweep", "view", "bench", "cli"],
}
HAL_BACKENDS = ("torobo.hal.can", "torobo.hal.master_controller", "torobo.hal.mujoco")
REGISTRY = "torobo.hal.backends"


def _modules() -> dict[str, Path]:
    """Every module of the installed tree by its import name."""
    out = {}
    for package, folder in FOLDERS.items():
        base = ROOT / folder
        for path in base.rglob("*.py"):
            parts = path.relative_to(base).with_suffix("").parts
            if package == "torobo" and len(parts) > 1:
                continue  # torobo/ holds modules only; its subpackages live in other folders
            name = ".".join((package, *parts)).removesuffix(".__init__")
            out[name] = path
    return out


MODULES = _modules()


def _imports(path: Path) -> list[str]:
    """The modules `path` imports, by absolute name (`from a import b` names a.b when b is
    a module)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.append(node.module)
            names += [f"{node.module}.{a.name}" for a in node.names]
    return [n for n in names if n in MODULES or n.split(".")[0] != "torobo"]


def _ours(path: Path) -> set[str]:
    return {n for n in _imports(path) if n in MODULES}


def _layer(module: str) -> str:
    return max((k for k in ALLOWED if module == k or module.startswith(k + ".")), key=len)


def _within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def test_one_import_root():
    """pyproject installs every package folder, each under `torobo` and nothing else; each
    folder is linked into torobo/ by a relative link to a top-level folder of the project."""
    assert set(FOLDERS.values()) == {*OLD_NAMES, "torobo"}
    assert all(not p.readlink().is_absolute() and p.resolve().parent == ROOT for p in LINKS)
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    packages = {m for m, p in MODULES.items() if p.name == "__init__.py"}
    assert listed == packages
    assert all(_within(p, "torobo") for p in listed)
    assert PYPROJECT["project"]["scripts"]["torobo"].startswith("torobo.")


@pytest.mark.parametrize("module", sorted(MODULES))
def test_arrows_point_down(module):
    """Each module imports only its own package and the layers below it."""
    layer = _layer(module)
    allowed = ALLOWED[layer]
    for name in _ours(MODULES[module]):
        if not _within(name, layer):
            assert any(_within(name, a) for a in allowed), f"{module} imports {name}"


def test_pvrnn_imports_no_robot_code():
    """Every pvrnn module imports only the standard library, numpy, torch, safetensors, numba
    (the compiled fast path), SciPy's BLAS (which numba's products call) and threadpoolctl
    (BLAS on the fast path's threads), pvrnn itself, the error root, the bounded file readers,
    the lazy package face, the kernels' warm-up announcement and the import root's check
    (arrows point down)."""
    allowed = set(sys.stdlib_module_names) | {"numpy", "torch", "safetensors", "numba"}
    allowed |= {"scipy", "threadpoolctl"}
    for module, path in MODULES.items():
        if _within(module, "torobo.pvrnn"):
            for name in _imports(path):
                base = (
                    "torobo.errors",
                    "torobo.files",
                    "torobo.lazy",
                    "torobo.compiling",
                    "torobo.import_root",
                )
                ours = _within(name, "torobo.pvrnn") or name in base
                assert ours or name.split(".")[0] in allowed, f"{module} imports {name}"


def test_only_the_planner_registry_knows_the_pvrnn():
    """The controllers reach the PV-RNN through the planner registry alone: the planner is a
    plug-in, matched by its protocol."""
    for module, path in MODULES.items():
        if _within(module, "torobo.controllers"):
            pvrnn = {n for n in _ours(path) if _within(n, "torobo.pvrnn")}
            assert not pvrnn or module == "torobo.controllers.planners.registry", module


@pytest.mark.parametrize("package", sorted(ORDER))
def test_parts_of_a_package_point_down(package):
    """Inside controllers/ (errors, law, planners, recording, runtime) and tools/
    (interaction, sweep, view, bench, cli) a part imports only the parts before it."""
    parts = ORDER[package]
    for module, path in MODULES.items():
        part = module.removeprefix(package + ".").split(".")[0]
        if not _within(module, package) or part not in parts:
            continue
        for name in _ours(path):
            other = name.removeprefix(package + ".").split(".")[0]
            if _within(name, package) and other in parts:
                assert parts.index(other) <= parts.index(part), f"{module} imports {name}"


def test_hal_backends_do_not_know_each_other():
    """The MuJoCo, CAN and master-controller backends import neither each other nor the
    registry; the HAL's interface, config and helpers import no backend: only the registry
    (`torobo.hal.backends`) knows them all."""
    for module, path in MODULES.items():
        if not _within(module, "torobo.hal"):
            continue
        mine = next((b for b in HAL_BACKENDS if _within(module, b)), None)
        for name in _ours(path):
            assert name != REGISTRY or mine is None or module == name, module
            backend = next((b for b in HAL_BACKENDS if _within(name, b)), None)
            if backend is not None and backend != mine:
                assert module == REGISTRY, f"{module} imports {name}"


def _backend_type_dispatches(tree: ast.AST) -> list[int]:
    """The lines that choose by a backend's type: a comparison (`==`, `!=`, `in`), a `match`
    or a lookup keyed on `backend.type` (or on `self.type` in `BackendConfig`). Formatting
    the type into a message, or taking the section it names, chooses nothing."""

    def is_type(node: ast.AST, in_backend_config: bool) -> bool:
        if not (isinstance(node, ast.Attribute) and node.attr == "type"):
            return False
        owner = node.value
        named_backend = isinstance(owner, ast.Attribute) and owner.attr == "backend"
        named_backend |= isinstance(owner, ast.Name) and owner.id == "backend"
        return named_backend or (in_backend_config and ast.unparse(owner) == "self")

    found = []

    def visit(node: ast.AST, in_backend_config: bool) -> None:
        if isinstance(node, ast.ClassDef):
            in_backend_config = node.name == "BackendConfig"
        keys: list[ast.AST] = []
        if isinstance(node, ast.Compare):
            keys = [node.left, *node.comparators]
        elif isinstance(node, ast.Match):
            keys = [node.subject]
        elif isinstance(node, ast.Subscript):
            keys = [node.slice]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            keys = node.args[:1] if node.func.attr in ("get", "pop") else []
        if any(is_type(k, in_backend_config) for k in keys):
            found.append(node.lineno)
        for child in ast.iter_child_nodes(node):
            visit(child, in_backend_config)

    visit(tree, False)
    return found


def test_only_the_backend_registry_chooses_by_backend_type():
    """No module but the registry (`torobo.hal.backends`) compares, matches or looks up
    `backend.type`: what differs between backends is each one's registry entry and section,
    so that a new backend is its folder, its section and one entry."""
    for module, path in MODULES.items():
        if module != REGISTRY:
            lines = _backend_type_dispatches(ast.parse(path.read_text()))
            assert not lines, f"{module} chooses by backend.type on line(s) {lines}"


@pytest.mark.parametrize(
    ("code", "chooses"),
    [
        ("if config.backend.type == 'can': pass", True),
        ("ok = backend.type in ('can', 'mujoco')", True),
        ("match cfg.backend.type:\n    case 'can': pass", True),
        ("make = MAKERS[config.backend.type]", True),
        ("make = MAKERS.get(config.backend.type)", True),
        ("class BackendConfig:\n    def f(self):\n        return self.type != 'can'", True),
        ("print(f'backend {config.backend.type}')", False),
        ("class BackendConfig:\n    def f(self):\n        return getattr(self, self.type)", False),
    ],
)
def test_the_backend_type_rule_sees_a_choice(code, chooses):
    """The rule above finds each way of choosing by the type, and not a message."""
    assert bool(_backend_type_dispatches(ast.parse(code))) == chooses


def test_interaction_is_a_library():
    """The interaction experiments use no argparse: the command line parses, they run."""
    for module, path in MODULES.items():
        if _within(module, "torobo.tools.interaction"):
            assert "argparse" not in _imports(path), module


def test_no_import_circle():
    """No module reaches itself through the modules it imports. A module's import of its own
    package's face is no circle: Python has begun that face before the module, so the face
    never runs again (and a face only re-exports its modules)."""
    graph = {m: _ours(p) - {m} for m, p in MODULES.items()}
    done: set[str] = set()

    def visit(module: str, path: list[str]) -> None:
        if module in path:
            raise AssertionError("import circle: " + " -> ".join([*path, module]))
        if module in done:
            return
        for name in graph[module]:
            if not _within(module, name):
                visit(name, [*path, module])
        done.add(module)

    for module in graph:
        visit(module, [])


def _sources() -> list[tuple[str, str]]:
    """Every Python source of the project, with the docs' Python examples."""
    files = [p for p in ROOT.rglob("*.py") if not ({".venv", "build"} & set(p.parts))]
    out = [(str(p.relative_to(ROOT)), p.read_text()) for p in files]
    for doc in [*(ROOT / "docs").glob("*.md"), ROOT / "README.md"]:
        for k, code in enumerate(re.findall(r"```python\n(.*?)```", doc.read_text(), re.DOTALL)):
            out.append((f"{doc.name} example {k + 1}", code))
    return out


def test_no_bare_top_level_import_of_ours():
    """Nothing imports the old top-level names (`import tools`, `from pvrnn ...`) or a test
    helper without its package (`tests.`), and nothing runs `python -m` on an old name."""
    bare = (*OLD_NAMES, *TEST_HELPERS)
    for where, text in _sources():
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                assert name.split(".")[0] not in bare, f"{where} imports {name}"
        for name in OLD_NAMES:
            assert f'"-m", "{name}"' not in text, where
            assert f"-m {name} " not in text, where


@pytest.mark.parametrize("folder", OLD_NAMES)
def test_a_folder_by_its_own_name_is_refused(folder):
    """From the project's root, where each folder is on the path, `import pvrnn` fails and
    names the right import (it would load a second copy, whose classes are not ours)."""
    home = next(package for package, f in FOLDERS.items() if f == folder)
    run = subprocess.run(
        [sys.executable, "-c", f"import {folder}"], cwd=ROOT, capture_output=True, text=True
    )
    assert run.returncode == 1
    assert run.stderr.splitlines()[-1] == (
        f"ImportError: {folder!r} is the folder of the package {home!r}: import {home} instead "
        f"(as {folder!r} it would be a second copy, whose classes and errors are not torobo's)"
    )


# -- the classes' sizes -------------------------------------------------------------------
# No class of the library is over 250 lines or 20 instance attributes: a class that holds every
# concern at once is cut into parts with one concern each (python-canopen's `LocalNode` is the
# model: an SDO server, an NMT slave and an EMCY producer), each tested without a bus. Measured
# on the source (ast): the lines of the class statement, and the distinct `self.X` assigned in
# its methods (a part's own attributes count for the part, not for its owner).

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
