"""Recording of a run: every signal of every tick and planner step, written incrementally to a
run folder that numpy and pandas users open in one line, readable at any moment.

Layout of a run folder::

    run.json      metadata: config, seed, mode, planner, columns and units of every table,
                  status (running, completed, interrupted, fault), fault reason, loop stats
    ticks.npy     one row per control tick
    planner.npy   one row per planner step (absent if no step was taken)

A table is a standard `.npy` file holding a 1-D structured array whose fields are all float64
(float32 in a compact recording's decimated table) columns named `signal` or `signal.label`
(e.g. `q.right_arm/joint_4`), so

    ticks = np.load("run/ticks.npy")            # ticks["q.right_arm/joint_4"], ticks["time"]
    df = pd.DataFrame(np.load("run/ticks.npy"))

The column names live in the .npy header, which np.load reads up to 10000 characters by
default: about 320 columns (the bundled robot's ticks table has about 245, 7.4 kB). A longer
table still loads with `np.load(path, max_header_size=N)`, N noted in run.json.

Rows are buffered in blocks and appended by a writer thread (off the control loop's critical
path); after each block the header's row count is rewritten in place. Data are written before
the count that covers them, so a crash or kill leaves a file that loads with every row of
every block written so far. `load_run(folder)` returns tables, metadata and per-signal arrays.

A full disk does not lose the run's end: the recorder keeps `run.json.reserve`, space set
aside when it starts (and refuses to start without it), which it gives up to write run.json
when the disk is full; the table that could not be written is named in the run's reason.
"""

from __future__ import annotations

import errno
import json
import math
import os
import queue
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from torobo.controllers.errors import RecordingError
from torobo.files import quote, read_npy, read_text

FORMAT = "torobo-run/1"
NUMPY_MAX_HEADER = 10000  # np.load refuses longer .npy headers unless told (numpy >= 1.24)
_MAGIC = b"\x93NUMPY"
_ROW_DIGITS = 20  # room reserved in the header for the row count
CONTROL_FACTS = ("joint_names", "planner_joints", "control_period_s", "planner_every_ticks")
"""The facts of run.json a run of the control loop holds (`torobo.build`) and its figures
read."""
MAX_RUN_JSON_BYTES = 64 << 20
"""Largest run.json read [bytes]; a session's is about 30 kB, a long run's stats more."""
RESERVE_BYTES = 1 << 20
"""Space kept for the last run.json when the disk fills [bytes] (the bundled robot's final
run.json is about 30 kB)."""


_NOT_OURS = "{path} exists, not written by this run: it is kept; choose another folder"


class Signal(NamedTuple):
    """A recorded signal: `labels` name its columns (`name.label`; None for one column
    called `name`), `unit` is stored in run.json."""

    name: str
    unit: str
    labels: tuple[str, ...] | None = None

    @property
    def columns(self) -> list[str]:
        return [self.name] if self.labels is None else [f"{self.name}.{x}" for x in self.labels]


class _NpyFile:
    """An .npy file of float columns (`dtype`: "<f8" or "<f4") that grows by appending raw
    rows."""

    def __init__(self, path: Path, columns: list[str], dtype: str = "<f8") -> None:
        if len(set(columns)) != len(columns):
            dup = sorted({c for c in columns if columns.count(c) > 1})
            raise RecordingError(f"{path.name}: duplicate column names {', '.join(dup)}")
        self.path = path
        self.dtype = np.dtype([(c, dtype) for c in columns])
        self._row_dtype = np.dtype(dtype)
        self._descr = repr(np.lib.format.dtype_to_descr(self.dtype))
        longest = len(self._text(10**_ROW_DIGITS - 1))
        for self._version, prefix, most in ((1, 10, 2**16 - 1), (2, 12, 2**32 - 1)):
            self._header_size = -(-(prefix + longest + 1) // 64) * 64  # numpy aligns to 64
            if self._header_size - prefix <= most:
                break
        self.header_chars = self._header_size - prefix  # what np.load's max_header_size checks
        self.rows = 0
        try:  # a file of that name in the folder is not ours to overwrite
            self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            raise RecordingError(_NOT_OURS.format(path=path)) from None
        os.write(self._fd, self._header())

    def _text(self, rows: int) -> str:
        return f"{{'descr': {self._descr}, 'fortran_order': False, 'shape': ({rows},), }}"

    def _header(self) -> bytes:
        length = self._header_size - (10 if self._version == 1 else 12)
        text = self._text(self.rows).ljust(length - 1) + "\n"
        size = length.to_bytes(2 if self._version == 1 else 4, "little")
        return _MAGIC + bytes([self._version, 0]) + size + text.encode("latin1")

    def append(self, block: np.ndarray) -> None:
        """Append rows (a C-contiguous float64 array of shape (rows, columns), stored in the
        file's dtype), then make them visible in the header."""
        block = np.ascontiguousarray(block, dtype=self._row_dtype)
        # numpy's stub declares the buffer protocol from Python 3.12 on only
        view = memoryview(block).cast("B")  # type: ignore[arg-type]
        written = 0
        while written < len(view):
            written += os.write(self._fd, view[written:])
        self.rows += len(block)
        os.pwrite(self._fd, self._header(), 0)

    def close(self) -> None:
        try:
            os.fsync(self._fd)
        finally:
            os.close(self._fd)


class Table:
    """One table of a run: the caller fills rows in place, the recorder writes them.

    Use `row()` on the hot path: it returns the next row (a float64 view, NaN-filled) to fill
    through `slices[signal]`; a full block goes to the writer thread.
    """

    def __init__(
        self,
        recorder: Recorder,
        name: str,
        signals: Sequence[Signal],
        block_rows: int,
        dtype: str = "<f8",
    ) -> None:
        self.name = name
        self.signals = tuple(signals)
        columns, self.slices, start = [], {}, 0
        for s in self.signals:
            cols = s.columns
            self.slices[s.name] = slice(start, start + len(cols)) if s.labels else start
            columns += cols
            start += len(cols)
        self.columns = columns
        self._recorder = recorder
        self._file = _NpyFile(recorder.folder / f"{name}.npy", columns, dtype)
        self._rows = block_rows
        self._spare: queue.SimpleQueue[np.ndarray] = queue.SimpleQueue()
        self._spare.put(self._new_block())  # the writer recycles written blocks into _spare
        self._block = self._new_block()
        self._used = 0

    def _new_block(self) -> np.ndarray:
        return np.empty((self._rows, len(self.columns)))

    def row(self) -> np.ndarray:
        """The next row to fill (length = number of columns), NaN where not filled."""
        if self._used == self._rows:
            self._recorder.flush()  # every table: rare rows (planner steps) go out with ticks
        row = self._block[self._used]
        row.fill(np.nan)  # here, not in the writer: a long fill there would hold the GIL
        self._used += 1
        return row

    def flush(self) -> None:
        """Hand the rows filled so far to the writer thread and continue in a fresh block."""
        if self._used:
            self._recorder._submit(self, self._block, self._used)
            try:
                self._block = self._spare.get_nowait()
            except queue.Empty:  # the writer is behind: allocate rather than wait
                self._block = self._new_block()
            self._used = 0

    def _write(self, block: np.ndarray, used: int) -> None:
        """Writer thread: append the rows (the GIL is released while writing), then recycle
        the block."""
        self._file.append(block[:used])
        self._spare.put(block)


class Recorder:
    """A run folder being written.

    Args:
        folder: the run folder (created; must not hold a previous run).
        metadata: JSON-serializable facts about the run (config, seed, ...), stored in
            run.json with the tables' columns and units and the run's status.
        block_rows: rows per block written at once (1000 ticks: 1 s at 1 kHz; a hard crash
            loses at most the block being filled).
    """

    def __init__(self, folder: str | Path, metadata: dict, block_rows: int = 1000) -> None:
        self.folder = Path(folder)
        if (self.folder / "run.json").exists():
            raise RecordingError(f"{self.folder} already holds a run; choose another folder")
        self.block_rows = block_rows
        self.metadata = {"format": FORMAT, **metadata, "status": "running", "tables": {}}
        self.tables: dict[str, Table] = {}
        self.error: str | None = None
        self._reserve = self.folder / "run.json.reserve"
        try:
            self.folder.mkdir(parents=True, exist_ok=True)  # FileExistsError: a file is there
            try:
                with self._reserve.open("xb") as fh:  # created here: the only one close() removes
                    os.posix_fallocate(fh.fileno(), 0, RESERVE_BYTES)
            except FileExistsError:
                raise RecordingError(_NOT_OURS.format(path=self._reserve)) from None
            self._write_metadata()
        except OSError as exc:
            raise RecordingError(
                f"cannot record into {self.folder}: {exc.strerror or exc}; choose another "
                "--out (a writable folder with space)"
            ) from None
        self._queue: queue.Queue = queue.Queue()
        self._writer = threading.Thread(target=self._write_blocks, name="recorder", daemon=True)
        self._writer.start()

    def table(
        self,
        name: str,
        signals: Sequence[Signal],
        block_rows: int | None = None,
        dtype: str = "<f8",
        **facts: object,
    ) -> Table:
        """Start table `name` with these signals (columns fixed from now on), stored as
        `dtype`. A full block of any table flushes all tables; `block_rows` (default: the
        recorder's) sizes this table's blocks, smaller for rare rows. `facts` go into the
        table's entry in run.json (e.g. its rate)."""
        table = Table(self, name, signals, block_rows or self.block_rows, dtype)
        self.tables[name] = table
        self.metadata["tables"][name] = {
            "file": f"{name}.npy",
            "signals": {s.name: {"unit": s.unit, "columns": s.columns} for s in signals},
            **facts,
        }
        if table._file.header_chars > NUMPY_MAX_HEADER:
            self.metadata["tables"][name]["np_load"] = (
                f"np.load(path, max_header_size={table._file.header_chars}): "
                "the header is longer than numpy loads by default"
            )
        self._write_metadata()
        return table

    def flush(self) -> None:
        """Write every filled row of every table (asynchronously)."""
        for table in self.tables.values():
            table.flush()

    def update(self, **metadata: object) -> None:
        """Merge facts into run.json (rewritten atomically)."""
        self.metadata.update(metadata)
        self._write_metadata()

    def close(self, **metadata: object) -> None:
        """Write everything, wait for the writer, store the final metadata (on a full disk in
        the space reserved for it)."""
        self.flush()
        self._queue.put(None)
        self._writer.join()
        for table in self.tables.values():
            try:
                table._file.close()
            except OSError as exc:
                self.error = self.error or f"writing {table._file.path} failed: {exc}"
        if self.error and metadata.get("status", "fault") != "fault":
            metadata.update(status="fault", reason=f"recording failed: {self.error}")
        self.update(**metadata)
        self._reserve.unlink(missing_ok=True)

    def _submit(self, table: Table, block: np.ndarray, used: int) -> None:
        self._queue.put((table, block, used))

    def _write_blocks(self) -> None:
        while (item := self._queue.get()) is not None:
            table, block, used = item
            if self.error is None:
                try:
                    table._write(block, used)
                except OSError as exc:
                    self.error = f"writing {table._file.path} failed: {exc}"

    def _write_metadata(self) -> None:
        """run.json, replaced atomically; on a full disk the reserve is given up for it."""
        text = json.dumps(self.metadata, indent=2, default=_json_default) + "\n"
        tmp = self.folder / "run.json.tmp"
        try:
            tmp.write_text(text)
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT) or not self._reserve.exists():
                raise
            self._reserve.unlink()
            tmp.write_text(text)
        os.replace(tmp, self.folder / "run.json")


def _json_default(value: object) -> object:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    raise TypeError(f"cannot store {type(value).__name__} in run.json")


@dataclass
class Run:
    """A recorded run: `meta` (run.json) and its tables by name (structured arrays, or None
    when a table was not written): `ticks` (one row per control tick), `planner` (one per
    planner step) and, in a compact recording, `decimated` (`torobo.controllers.recording.
    levels`)."""

    folder: Path
    meta: dict
    tables: dict[str, np.ndarray | None]

    @property
    def ticks(self) -> np.ndarray | None:
        return self.tables.get("ticks")

    @property
    def planner(self) -> np.ndarray | None:
        return self.tables.get("planner")

    def has(self, name: str, table: str = "ticks") -> bool:
        """Whether `table` records the signal `name`."""
        return name in self.meta["tables"].get(table, {}).get("signals", {})

    def signal(
        self, name: str, table: str = "ticks", labels: Sequence[str] | None = None
    ) -> np.ndarray:
        """All columns of one signal as a float64 array, (rows,) or (rows, labels): e.g.
        `run.signal("q")` is (ticks, joints) in config order; `labels` picks columns by
        label, in that order (`run.signal("tau_ext", labels=planner_joints)`).

        Raises:
            RecordingError: the table does not record the signal or one of the labels.
        """
        data = self.tables.get(table)
        info = self.meta["tables"].get(table, {}).get("signals", {}).get(name)
        if data is None or info is None:
            raise RecordingError(f"{self.folder}: the {table} table does not record `{name}`")
        columns = info["columns"]
        if labels is not None:
            missing = [x for x in labels if f"{name}.{x}" not in columns]
            if missing:
                raise RecordingError(
                    f"{self.folder}: the {table} table records `{name}` without {missing}"
                )
            columns = [f"{name}.{x}" for x in labels]
        if len(columns) == 1 and columns[0] == name:
            return np.asarray(data[name], dtype=float)
        return np.column_stack([data[c] for c in columns]).astype(float, copy=False)


def load_run(folder: str | Path, control: bool = False) -> Run:
    """Open a run folder, also one still being written or cut off by a crash. The tables are
    memory-mapped (read only), so a long run (an interaction session's ticks.npy is about
    400 MB) is read only as far as it is used. What readers rely on is checked first
    (`_meta_problem`, `_table_problem`): a run.json or table cut short or edited is refused
    here, not met as a traceback in a figure. `control`: the run must be one of the control
    loop (its `CONTROL_FACTS` given), as a figure of it needs.

    Raises:
        RecordingError: run.json is missing, not JSON, or not a run's; a table is not an
            .npy file of float columns holding the columns run.json lists.
    """
    folder = Path(folder)
    path = folder / "run.json"
    try:
        meta = json.loads(read_text(path, RecordingError, MAX_RUN_JSON_BYTES))
    except json.JSONDecodeError as exc:
        raise RecordingError(f"{path}: not a run's run.json ({exc})") from None
    problem = _meta_problem(meta, control)
    if problem:
        raise RecordingError(f"{path}: {problem}; not a run's run.json")
    tables: dict[str, np.ndarray | None] = {}
    for name, info in meta["tables"].items():
        table = folder / info["file"]
        if not table.is_file():
            tables[name] = None
            continue
        array = tables[name] = read_npy(table, RecordingError, mmap=True)
        problem = _table_problem(array, info)
        if problem:
            raise RecordingError(f"{table}: {problem}, not the table run.json describes")
    return Run(folder, meta, tables)


def _meta_problem(meta: object, control: bool) -> str | None:
    """What keeps `meta` from being a run's metadata, or None: the tables (each its file, a
    plain name, and its signals' columns) must be there; the joints and rates of
    `CONTROL_FACTS` valid where given, and given if `control`."""
    if not isinstance(meta, dict):
        return "not a JSON mapping"
    missing = [k for k in CONTROL_FACTS if k not in meta] if control else []
    if missing:
        return f"{', '.join(missing)} missing (not a run of the control loop)"
    for key in ("joint_names", "planner_joints"):
        names = meta.get(key, [])
        if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
            return f"`{key}` is not a list of names"
    for key in ("control_period_s", "planner_every_ticks"):
        value = meta.get(key, 1)
        if not (isinstance(value, int | float) and not isinstance(value, bool) and value > 0):
            return f"{key} is {quote(value)}, not a number > 0"
        if not math.isfinite(value):
            return f"{key} is {quote(value)}, not a finite number"
    tables = meta.get("tables")
    if not isinstance(tables, dict):
        return "`tables` is not a mapping"
    for name, info in tables.items():
        if not isinstance(info, dict) or not isinstance(info.get("signals"), dict):
            return f"table {quote(name)} has no mapping of signals"
        file = info.get("file")
        if not isinstance(file, str) or Path(file).name != file or file in ("", ".", ".."):
            return f"table {quote(name)}'s file {quote(file)} is not a file name"
        for signal, facts in info["signals"].items():
            columns = facts.get("columns") if isinstance(facts, dict) else None
            if not (
                isinstance(columns, list) and columns and all(isinstance(c, str) for c in columns)
            ):
                return f"signal {quote(signal)} of table {quote(name)} lists no columns"
    return None


def _table_problem(data: np.ndarray, info: dict) -> str | None:
    """What keeps `data` from being the table `info` (of run.json) describes, or None."""
    fields = data.dtype.names or ()
    if data.ndim != 1 or not fields:
        return f"holds a {data.ndim}-D array of {data.dtype}, not rows of named columns"
    if any(data.dtype[f].kind != "f" or data.dtype[f].shape for f in fields):
        return "has columns that are not floats"
    listed = [c for facts in info["signals"].values() for c in facts["columns"]]
    missing = [c for c in listed if c not in fields]
    if missing:
        return f"lacks the columns {quote(missing)}"
    return None
