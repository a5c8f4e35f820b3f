"""The unit of a sweep: a task (one interaction session, or one training run) and its key.

A task's key is a hash of every setting that defines it and of the content of the files it
reads (a model, a robot YAML, teaching data), not of their paths: a rerun skips a task whose
key has a result, and a retrained model under the same path is run again.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

KEY_CHARS = 16
"""Hex digits of a task's key (64 bits: no collision in any sweep of realistic size)."""


@dataclass(frozen=True)
class Task:
    """One session or training run of a sweep.

    Args:
        kind: `session` or `training`.
        name: its folder under the sweep's output (unique in the sweep, readable).
        params: every setting that defines it, flat and JSON-ready: the parameter columns of
            its rows in the sweep's table.
        key: `task_key(kind, params, inputs)`.
        cpus: cores it uses (Ray schedules it on as many).
    """

    kind: str
    name: str
    params: dict
    key: str
    cpus: int = 1


def task_key(kind: str, params: dict, inputs: dict[str, str]) -> str:
    """The hash of a task's settings (`params`, paths excluded by the caller) and of its
    input files' contents (`inputs`: role -> sha256)."""
    text = json.dumps({"kind": kind, "params": params, "inputs": inputs}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_CHARS]


def file_digest(path: str | Path) -> str:
    """sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
