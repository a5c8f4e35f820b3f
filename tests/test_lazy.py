"""The lazy package faces (`torobo.lazy`): each name they list for type checkers is the name
they export, and it is the object of its own module."""

import importlib
import subprocess
import sys

import pytest

FACES = ("torobo.pvrnn", "torobo.tools.interaction", "torobo.tools.sweep")


@pytest.mark.parametrize("face", FACES)
def test_a_face_exports_what_it_lists(face):
    """Every name of `__all__` comes from the module its `if TYPE_CHECKING:` import names;
    an unlisted name is an AttributeError."""
    package = importlib.import_module(face)
    for name in package.__all__:
        value = getattr(package, name)
        assert getattr(importlib.import_module(value.__module__), name) is value, name
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        _ = package.nothing


def test_a_light_module_loads_no_torch():
    """The PV-RNN's face and its teaching spec import without torch."""
    code = "import sys, torobo.pvrnn.spec; print('torch' in sys.modules)"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "False"
