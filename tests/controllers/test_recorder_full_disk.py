"""A run on a disk that fills up (a 4 MiB tmpfs of its own, in a private mount namespace):
the run faults into the safe stop, run.json says why, and the command prints its summary,
not a traceback. Needs root and `unshare` (as CI has); skipped elsewhere."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = """
mount -t tmpfs -o size=4m tmpfs "$1" || exit 99
"$2" -m torobo.tools run --duration 5 --out "$1/run" --quiet
rc=$?
echo "=== run.json"
cat "$1/run/run.json"
ls "$1/run"
exit $rc
"""


def test_full_disk_ends_the_run_as_a_fault_with_its_status(tmp_path):
    """The ticks table fills the 4 MiB disk after its first block: the loop stops in the
    safe hold, exits 1, prints the fault's reason, and run.json (written in the space the
    recorder reserved) says `fault` with the file that could not be written."""
    if shutil.which("unshare") is None:
        pytest.skip("needs util-linux's unshare")
    probe = subprocess.run(
        ["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o size=1m tmpfs {tmp_path}"],
        capture_output=True,
        text=True,
    )
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {probe.stderr.strip()}")
    done = subprocess.run(
        ["unshare", "-m", "sh", "-c", SCRIPT, "sh", str(tmp_path), sys.executable],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    out, meta_text = done.stdout.split("=== run.json\n")
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert "run stopped by a fault" in out
    assert "No space left on device" in out
    meta = json.loads(meta_text[: meta_text.rindex("}") + 1])
    assert meta["status"] == "fault"
    assert meta["reason"].startswith("recording failed: writing ")
    assert "ticks.npy failed: [Errno 28] No space left on device" in meta["reason"]
    assert "run.json.reserve" not in meta_text[meta_text.rindex("}") :]
