"""A second process holding a folder (`torobo.files.hold_folder`), for the tests of the
commands that refuse to write into a folder another process writes."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

HOLD = """
import sys
from torobo.files import hold_folder
with hold_folder(sys.argv[1], sys.argv[2], RuntimeError):
    print("held", flush=True)
    sys.stdin.read()
"""


@contextmanager
def held_by_another_process(folder: Path, what: str) -> Iterator[int]:
    """`folder` held by a child process while the block runs (entered once it holds it, no
    waiting on the clock); yields the child's pid."""
    child = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(folder), what],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline() == "held\n"
        yield child.pid
    finally:
        child.stdin.close()  # its read returns: it lets go and ends
        child.wait(timeout=30)
