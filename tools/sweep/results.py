"""The results of a sweep on disk: a journal of every finished task, and the table of their
rows as CSV and Parquet, rewritten from the journal after every task.

    OUT/journal.jsonl   one line per finished task: key, name, status (`done` or `failed`),
                        its rows or its error, the tries and seconds; appended and synced, so
                        a kill loses at most the line being written: a torn last line (no
                        line end) is cut off when the journal is opened, and said so, so
                        that the next entry starts on a line of its own. Any other line
                        that is not an entry is refused (a journal edited by hand). The
                        source of resuming: a task whose key is `done` here is skipped by a
                        rerun.
    OUT/NAME.csv        every row of the sweep's done tasks, in the sweep's order (so a serial
                        and a parallel run write the same table); each row carries all its
                        task's parameters
    OUT/NAME.parquet    the same table, typed (with pyarrow installed: the `sweep` extra)
    OUT/failed.csv      the tasks that failed twice, with their errors (when there are any)

Both tables are written to a temporary file and renamed, so a reader never sees half a table.
"""

from __future__ import annotations

import csv
import json
import os
import time
from collections.abc import Callable
from pathlib import Path

from torobo.files import clip, quote
from torobo.tools.sweep.errors import SweepError
from torobo.tools.sweep.tasks import Task

JOURNAL = "journal.jsonl"
FAILED = "failed.csv"


class Results:
    """The journal and tables of the sweep `tasks` in `out`, read back from an earlier run.

    Args:
        out: the sweep's output folder (created).
        table: the table's file name without suffix (`attempts`, `trainings`).
        tasks: the sweep's tasks, in its order.
    """

    def __init__(
        self, out: Path, table: str, tasks: list[Task], say: Callable[[str], None] = print
    ) -> None:
        self.out, self.table, self.tasks = out, table, tasks
        out.mkdir(parents=True, exist_ok=True)
        self.path = out / JOURNAL
        self.entries = read_journal(self.path, say) if self.path.is_file() else {}

    def done(self, task: Task) -> bool:
        entry = self.entries.get(task.key)
        return entry is not None and entry["status"] == "done"

    def record(
        self,
        task: Task,
        rows: list[dict] | None,
        error: str | None,
        tries: int,
        seconds: float,
    ) -> None:
        """Journal a finished task (`rows`, or the `error` of its last try), then rewrite the
        tables."""
        entry = {
            "key": task.key,
            "name": task.name,
            "status": "done" if error is None else "failed",
            "tries": tries,
            "seconds": round(seconds, 3),
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
            **({"rows": rows} if error is None else {"error": error, "params": task.params}),
        }
        with self.path.open("a") as fh:
            fh.write(json.dumps(entry) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self.entries[task.key] = entry
        self.write_tables()

    def rows(self) -> list[dict]:
        """The rows of every done task of the sweep, in the sweep's order."""
        return [r for t in self.tasks if self.done(t) for r in self.entries[t.key]["rows"]]

    def failures(self) -> list[dict]:
        """The tasks of the sweep whose last run failed: name, key, error."""
        out = []
        for t in self.tasks:
            entry = self.entries.get(t.key)
            if entry is not None and entry["status"] == "failed":
                out.append({"name": t.name, "key": t.key, "error": entry["error"]})
        return out

    def write_tables(self) -> None:
        rows = self.rows()
        write_csv(rows, self.out / f"{self.table}.csv")
        write_parquet(rows, self.out / f"{self.table}.parquet")
        failed = self.failures()
        if failed:
            write_csv(failed, self.out / FAILED)
        else:
            (self.out / FAILED).unlink(missing_ok=True)


def read_journal(path: Path, say: Callable[[str], None]) -> dict[str, dict]:
    """The entries of the journal `path` by key, the last of a key winning; a torn last line
    (a sweep killed while writing it) is cut off the file, and `say` tells so. Its folder is
    held by this sweep (`runner.backend`), so no other process is appending to it.

    Raises:
        SweepError: a line that is not an entry of a finished task (the line's number and
            what is wrong with it).
    """
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        whole = data.rfind(b"\n") + 1
        os.truncate(path, whole)
        say(
            f"{path}: its last line was torn ({len(data) - whole} bytes, a sweep killed while "
            "writing it): cut off; its task runs again"
        )
        data = data[:whole]
    entries = {}
    for number, line in enumerate(data.split(b"\n")[:-1], 1):
        try:
            entry = json.loads(line)
            problem = _not_an_entry(entry)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            problem = f"not JSON ({clip(str(exc), 60)})"
        if problem:
            raise SweepError(
                f"{path}: line {number} is no task's entry ({problem}); restore the journal, "
                "or move it away to run every task again"
            )
        entries[entry["key"]] = entry
    return entries


def _not_an_entry(entry: object) -> str | None:
    """What keeps `entry` from being a journal entry, or None."""
    if not isinstance(entry, dict):
        return "not a mapping"
    for key in ("key", "name"):
        if not isinstance(entry.get(key), str):
            return f"`{key}` is not text"
    status = entry.get("status")
    if status == "failed":
        return None if isinstance(entry.get("error"), str) else "`error` is not text"
    if status != "done":
        return f"status {quote(status)}, not done or failed"
    rows = entry.get("rows")
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        return "`rows` is not a list of mappings"
    if any(isinstance(v, dict | list) for r in rows for v in r.values()):
        return "a row holds a list or a mapping, not a value"
    return None


def write_csv(rows: list[dict], path: Path) -> None:
    """`rows` as CSV (the columns of every row, in the order first seen), atomically."""
    columns = list(dict.fromkeys(k for r in rows for k in r))
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as fh:
        if columns:
            writer = csv.DictWriter(fh, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
    os.replace(tmp, path)


def write_parquet(rows: list[dict], path: Path) -> bool:
    """`rows` as Parquet, atomically; False (nothing written) without pyarrow."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    columns = dict.fromkeys(k for r in rows for k in r)
    try:
        table = pa.table({c: pa.array([r.get(c) for r in rows]) for c in columns})
    except pa.ArrowException as exc:  # rows of our tasks give each column one type
        raise SweepError(
            f"{path}: the rows of {JOURNAL} give a column values of two types "
            f"({clip(str(exc), 120)}); restore the journal, or move it away to run every task "
            "again"
        ) from None
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return True
