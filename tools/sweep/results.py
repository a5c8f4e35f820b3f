"""The results of a sweep on disk: a journal of every finished task, and the table of their
rows as CSV and Parquet, rewritten from the journal after every task.

    OUT/journal.jsonl   one line per finished task: key, name, status (`done` or `failed`),
                        its rows or its error, the tries and seconds; appended and synced, so
                        a kill loses at most the line being written (a torn last line is
                        ignored). The source of resuming: a task whose key is `done` here is
                        skipped by a rerun.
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
from pathlib import Path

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

    def __init__(self, out: Path, table: str, tasks: list[Task]) -> None:
        self.out, self.table, self.tasks = out, table, tasks
        out.mkdir(parents=True, exist_ok=True)
        self.path = out / JOURNAL
        self.entries: dict[str, dict] = {}
        if self.path.is_file():
            for line in self.path.read_text().splitlines():
                try:
                    entry = json.loads(line)
                except json.JSONDecodeError:
                    continue  # the torn last line of a killed run
                self.entries[entry["key"]] = entry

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
    table = pa.table({c: pa.array([r.get(c) for r in rows]) for c in columns})
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return True
