"""The tests' network guard (`sitecustomize.py`). A process started with this folder on its
path (a child of the tests, or a worker of `pytest -n`) has already run the guard as
`sitecustomize`; the tests then import that same module, so the process has one hook and one
record of refusals, not two."""

import sys
from pathlib import Path

_started = sys.modules.get("sitecustomize")
if _started is not None and Path(getattr(_started, "__file__", "")).resolve().parent == (
    Path(__file__).resolve().parent
):
    sys.modules[f"{__name__}.sitecustomize"] = _started
    sitecustomize = _started
