"""Reading the files a user hands the stack (robot YAML, settings, teaching specs, replay
trajectories, teaching data) without trusting them: every read is bounded in size, nesting
and expansion before anything is built from it, and every refusal is one line naming the
file. This module imports nothing of ours but the error root, so every layer may use it.

- YAML (`read_yaml`): UTF-8 only, at most `MAX_YAML_BYTES`; a key given twice in one
  mapping is refused (YAML says keys are unique; PyYAML would keep the last); anchors and
  aliases are bounded by the nodes they expand to (a billion-laughs file is refused before it
  is built), and so is the nesting. Plain scalars resolve as YAML 1.2's core schema, not
  PyYAML's YAML 1.1: `4e-3`, `1e9` and `1.0e9` are floats (1.1 made strings of them), `1:30`
  is a string (1.1: 90, base 60), `yes`/`no`/`on`/`off` are strings (booleans are `true` and
  `false`), `0o17` and `0x1f` are octal and hex, no dates; an integer with a leading zero
  (`075`: 61 in 1.1, 75 in 1.2) is refused as ambiguous, and so is a second merge key `<<` in
  one mapping (PyYAML lets its keys override the first's).
- numpy files (`read_npy`, `read_npz`): the header of every array is read and checked (plain
  numbers only, no objects or pickles; the claimed shape must fit in the file and under
  `MAX_ARRAY_BYTES`) before the array is read; a `.npz` member's size comes from the zip
  directory, so a zip bomb is refused before it is inflated.
- `quote(value)`, `clip(text)`: short values and texts for error messages, however large or
  deep the value.
- `hold_folder(folder)`: a folder one process writes into (a sweep, a training run): a second
  process is refused while the first holds it.
"""

from __future__ import annotations

import fcntl
import os
import re
import reprlib
import tokenize
import zipfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, ClassVar, Literal

import numpy as np
import yaml

from torobo.errors import ToroboError

MAX_YAML_BYTES = 1 << 20
"""Largest YAML file read [bytes]; the bundled robot YAML is about 10 kB."""
MAX_YAML_NODES = 100_000
"""Most nodes a YAML document may expand to, an alias counting as often as it is used."""
MAX_YAML_DEPTH = 64
"""Deepest nesting of mappings and sequences in a YAML document."""
MAX_ARRAY_BYTES = 1 << 30
"""Largest array (or sum of a .npz's arrays) read into memory [bytes]."""
QUOTE_CHARS = 80
"""Longest value quoted in an error message [characters]."""
LOCK_FILE = ".torobo.lock"
"""The file in a folder being written whose lock (`hold_folder`) marks it as taken."""


class FileFormatError(ToroboError, ValueError):
    """A file that cannot be read safely: too large, too deep, not UTF-8, a duplicate key, an
    array that is not plain numbers or does not fit its file."""


_quoter = reprlib.Repr()
_quoter.maxlevel, _quoter.maxstring, _quoter.maxother = 3, 60, 60
_quoter.maxlist = _quoter.maxdict = _quoter.maxtuple = _quoter.maxset = 8


def quote(value: object, limit: int = QUOTE_CHARS) -> str:
    """`repr(value)`, cut to at most `limit` characters: bounded in time for any value (an
    alias-expanded structure is not walked beyond a few levels and items)."""
    return clip(_quoter.repr(value), limit)


def clip(text: str, limit: int = QUOTE_CHARS) -> str:
    """`text` cut to at most `limit` characters (an exception's message, say)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


# -- YAML ---------------------------------------------------------------------------------
_INT = re.compile(r"[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+")
_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?")
_INF_NAN = re.compile(r"[-+]?\.(inf|Inf|INF)|\.(nan|NaN|NAN)")
_BOOL = {"true": True, "True": True, "TRUE": True, "false": False, "False": False, "FALSE": False}
_CORE_SCHEMA = [  # YAML 1.2's core schema, and the merge key `<<`
    ("tag:yaml.org,2002:null", re.compile(r"^(?:~|null|Null|NULL|)$"), ["~", "n", "N", ""]),
    ("tag:yaml.org,2002:bool", re.compile(f"^(?:{'|'.join(_BOOL)})$"), list("tTfF")),
    ("tag:yaml.org,2002:int", re.compile(f"^(?:{_INT.pattern})$"), list("-+0123456789")),
    (
        "tag:yaml.org,2002:float",
        re.compile(f"^(?:{_FLOAT.pattern}|{_INF_NAN.pattern})$"),
        list("-+.0123456789"),
    ),
    ("tag:yaml.org,2002:merge", re.compile(r"^(?:<<)$"), ["<"]),
]


_SafeLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _StrictLoader(_SafeLoader):
    """PyYAML's safe loader (libyaml when present: it parses, the resolving and constructing
    below are Python in both) with YAML 1.2's core schema, refusing duplicate keys, a second
    merge key in one mapping and integers with a leading zero."""

    yaml_implicit_resolvers: ClassVar[dict] = {}  # not YAML 1.1's (yes, 075, 1:30, dates)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # `<<: *defaults` is meant to be overridden by the keys beside it
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: the base class says so
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    f"key {quote(key)} is given twice in one mapping (the second is here)",
                    key_node.start_mark,
                )
            seen.add(key)
        return super().construct_mapping(node, deep)

    def flatten_mapping(self, node: yaml.MappingNode) -> None:
        """PyYAML lets the keys of a second `<<` override the first's: refuse it instead."""
        merges = [k for k, _ in node.value if k.tag == "tag:yaml.org,2002:merge"]
        if len(merges) > 1:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                "a second merge key `<<` in one mapping (its keys would override the first's); "
                "merge several as `<<: [*a, *b]`",
                merges[1].start_mark,
            )
        super().flatten_mapping(node)

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        """YAML 1.2: decimal, `0o` octal, `0x` hex; `075` is refused (61 in YAML 1.1)."""
        value = self.construct_scalar(node)
        if not _INT.fullmatch(value):
            raise self._refuse(node, f"{quote(value)} is not a YAML 1.2 integer")
        digits = value.lstrip("+-")
        if digits[:2] in ("0o", "0x"):
            return int(digits[2:], 8 if digits[1] == "o" else 16)
        if len(digits) > 1 and digits[0] == "0":
            raise self._refuse(
                node,
                f"{value}: an integer with a leading zero is octal in YAML 1.1 and decimal in "
                f"YAML 1.2; write {int(value)}",
            )
        return int(value)

    def construct_yaml_float(self, node: yaml.ScalarNode) -> float:
        """YAML 1.2: `1e9`, `1.0e9`, `.5`, `.inf`, `.nan`."""
        value = self.construct_scalar(node)
        if _INF_NAN.fullmatch(value):
            return float(value.lower().replace(".", ""))
        if not _FLOAT.fullmatch(value):
            raise self._refuse(node, f"{quote(value)} is not a YAML 1.2 float")
        return float(value)

    def construct_yaml_bool(self, node: yaml.ScalarNode) -> bool:
        """YAML 1.2: true or false only (`yes`, `no`, `on`, `off` are strings)."""
        value = self.construct_scalar(node)
        if value not in _BOOL:
            raise self._refuse(node, f"{quote(value)} is not a YAML 1.2 boolean (true, false)")
        return _BOOL[value]

    @staticmethod
    def _refuse(node: yaml.Node, problem: str) -> yaml.constructor.ConstructorError:
        return yaml.constructor.ConstructorError(None, None, problem, node.start_mark)


for _tag, _regexp, _first in _CORE_SCHEMA:
    _StrictLoader.add_implicit_resolver(_tag, _regexp, _first)
for _tag, _construct in (
    ("int", _StrictLoader.construct_yaml_int),
    ("float", _StrictLoader.construct_yaml_float),
    ("bool", _StrictLoader.construct_yaml_bool),
):
    _StrictLoader.add_constructor(f"tag:yaml.org,2002:{_tag}", _construct)


def parse_yaml(text: str, where: str, error: type[Exception] = FileFormatError) -> object:
    """The value of one YAML document in `text`, read strictly (see the module docstring);
    `where` names the source in messages (a file, or `--set KEY`).

    Raises:
        error: the text is too long, too deep, expands too far, repeats a key, or is not
            YAML; the message names `where`, the line and the column.
    """
    if len(text) > MAX_YAML_BYTES:
        raise error(f"{where}: longer than {MAX_YAML_BYTES} characters; not a settings file")
    try:
        _check_expansion(text, where, error)
        return yaml.load(text, Loader=_StrictLoader)  # a safe loader (SafeLoader or CSafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f" line {mark.line + 1}, column {mark.column + 1}:" if mark else ""
        problem = exc.problem or exc.context or "not YAML"
        if not isinstance(exc, yaml.constructor.ConstructorError):
            problem = f"YAML syntax error: {problem}"
        raise error(f"{where}:{at} {problem}") from None
    except yaml.YAMLError as exc:
        raise error(f"{where}: YAML error: {clip(str(exc), 200)}") from None


def read_yaml(path: str | Path, error: type[Exception] = FileFormatError) -> object:
    """The value of the YAML file `path`, read strictly (see `parse_yaml`).

    Raises:
        error: the file is missing, too large, not UTF-8, or refused by `parse_yaml`.
    """
    path = Path(path)
    return parse_yaml(read_text(path, error), str(path), error)


def read_text(
    path: str | Path, error: type[Exception] = FileFormatError, limit: int = MAX_YAML_BYTES
) -> str:
    """The UTF-8 text of the file `path`, at most `limit` bytes.

    Raises:
        error: the file is missing, unreadable, larger than `limit` or not UTF-8.
    """
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: no such file")
    try:
        with path.open("rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(f"{path}: larger than {limit} bytes; not a settings file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
            "save it as UTF-8"
        ) from None


def _check_expansion(text: str, where: str, error: type[Exception]) -> None:
    """Walk the parser's events once (no recursion, nothing built): refuse nesting deeper
    than MAX_YAML_DEPTH and documents whose aliases expand past MAX_YAML_NODES nodes."""
    sizes: dict[str, int] = {}  # anchor -> nodes of its subtree
    open_: list[tuple[str | None, int]] = []  # per open collection: (anchor, total at start)
    total = 0  # nodes so far, an alias counting as its anchor's subtree
    for event in yaml.parse(text, Loader=_StrictLoader):
        if isinstance(event, yaml.AliasEvent):
            if any(event.anchor == anchor for anchor, _ in open_):
                line = event.start_mark.line + 1
                raise error(f"{where}: line {line}: alias *{event.anchor} refers to itself")
            total += sizes.get(event.anchor, 1)  # undefined: the composer says so
        elif isinstance(event, yaml.ScalarEvent):
            total += 1
            if event.anchor is not None:
                sizes[event.anchor] = 1
        elif isinstance(event, yaml.CollectionStartEvent):
            total += 1
            open_.append((event.anchor, total - 1))
            if len(open_) > MAX_YAML_DEPTH:
                line = event.start_mark.line + 1
                raise error(f"{where}: line {line}: nested deeper than {MAX_YAML_DEPTH} levels")
        elif isinstance(event, yaml.CollectionEndEvent):
            anchor, start = open_.pop()
            if anchor is not None:
                sizes[anchor] = total - start
        if total > MAX_YAML_NODES:
            raise error(
                f"{where}: its anchors and aliases expand to more than {MAX_YAML_NODES} "
                "values; not a settings file"
            )


# -- numpy files --------------------------------------------------------------------------
def read_npy(
    path: str | Path,
    error: type[Exception] = FileFormatError,
    *,
    max_bytes: int = MAX_ARRAY_BYTES,
    mmap: bool = False,
) -> np.ndarray:
    """The array in the .npy file `path`, its header checked before the data is read;
    `mmap`: memory-mapped read only instead (any size: a long run's table), data beyond the
    header's shape ignored (a file still being appended to).

    Raises:
        error: not an .npy file (e.g. an .npz renamed), an array of Python objects, a shape
            the file does not hold, or (unless `mmap`) an array larger than `max_bytes`.
    """
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: no such file")
    try:
        with path.open("rb") as fh:
            size = path.stat().st_size
            if not mmap:
                return _read_array(fh, size, str(path), error, max_bytes)
            shape, fortran, dtype = _read_header(fh, size, str(path), error, size)
            if not np.prod(shape):  # no rows yet: nothing to map
                return np.empty(shape, dtype)
            order: Literal["C", "F"] = "F" if fortran else "C"
            return np.memmap(path, dtype, "r", offset=fh.tell(), shape=shape, order=order)
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None


def read_npz(
    path: str | Path,
    error: type[Exception] = FileFormatError,
    *,
    max_bytes: int = MAX_ARRAY_BYTES,
) -> dict[str, np.ndarray]:
    """Every array of the .npz file `path` by name, each header checked and the sizes the
    zip directory gives summed before anything is inflated.

    Raises:
        error: not a zip file (or a truncated one), a member that is not an .npy array of
            plain numbers, arrays larger than `max_bytes` together.
    """
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: no such file")
    try:
        with zipfile.ZipFile(path) as zf:
            members = zf.infolist()
            total = sum(m.file_size for m in members)
            if total > max_bytes:
                raise error(
                    f"{path}: its arrays would take {total / 2**20:.0f} MiB unpacked, more than "
                    f"the {max_bytes / 2**20:.0f} MiB read at most"
                )
            arrays = {}
            for m in members:
                name = m.filename.removesuffix(".npy")
                with zf.open(m) as fh:
                    arrays[name] = _read_array(fh, m.file_size, f"{path}: {name}", error, max_bytes)
            return arrays
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
        raise error(f"{path}: not a readable .npz file ({clip(str(exc), 120)})") from None


def _read_array(fh: IO[bytes], size: int, where: str, error: type[Exception], max_bytes: int):
    """Check the .npy header at the start of `fh` (`size` bytes in all), then read the data."""
    shape, fortran, dtype = _read_header(fh, size, where, error, max_bytes)
    need = int(np.prod(shape, dtype=object)) * dtype.itemsize
    data = np.frombuffer(fh.read(need), dtype=dtype, count=int(np.prod(shape)))
    return data.reshape(shape, order="F" if fortran else "C").copy()


def _read_header(fh: IO[bytes], size: int, where: str, error: type[Exception], max_bytes: int):
    """The shape, order and dtype of the .npy header at the start of `fh` (`size` bytes in
    all), checked: plain numbers, data that fit in the file and in `max_bytes`."""
    try:
        version = np.lib.format.read_magic(fh)
        read_header = {
            (1, 0): np.lib.format.read_array_header_1_0,
            (2, 0): np.lib.format.read_array_header_2_0,
        }.get(version)
        if read_header is None:
            raise error(f"{where}: .npy format version {version} is not read here (1.0, 2.0)")
        shape, fortran, dtype = read_header(fh, max_header_size=1 << 20)
    except (ValueError, SyntaxError, tokenize.TokenError, EOFError) as exc:  # numpy parses text
        raise error(f"{where}: not an .npy array ({clip(str(exc), 120)})") from None
    if dtype.hasobject or not _numeric(dtype):
        raise error(
            f"{where}: holds {dtype} values, not plain numbers or text (objects and pickles "
            "are never loaded)"
        )
    need = int(np.prod(shape, dtype=object)) * dtype.itemsize
    have = size - fh.tell()
    if need > max_bytes:
        raise error(
            f"{where}: its header claims {need / 2**20:.0f} MiB of data, more than the "
            f"{max_bytes / 2**20:.0f} MiB read at most"
        )
    if need > have:
        raise error(f"{where}: its header claims {need} bytes of data, the file holds {have}")
    return shape, fortran, dtype


def _numeric(dtype: np.dtype) -> bool:
    if dtype.names is not None:
        return all(_numeric(dtype[n]) for n in dtype.names)
    if dtype.subdtype is not None:
        return _numeric(dtype.subdtype[0])
    return dtype.kind in "biufcSU"


# -- folders one process writes -----------------------------------------------------------
@contextmanager
def hold_folder(folder: str | Path, what: str, error: type[Exception]) -> Iterator[Path]:
    """Hold `folder` (created) for this process while the block runs: an exclusive `flock` on
    its `LOCK_FILE`, which holds the holder's pid. Two processes appending to one sweep's
    journal or one run's log would interleave their lines past resuming; the kernel drops
    the lock with the process, so a killed holder leaves no stale lock.

    Raises:
        error: another process holds the folder (its pid named when it has written it), or
            the folder cannot be created.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(folder / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise error(f"{folder}: cannot hold it for the {what}: {exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.pread(fd, 20, 0).decode("ascii", "replace").strip()
            holder = f"process {pid}" if pid.isdigit() else "another process"
            raise error(
                f"{folder} is in use by {holder} (another {what} writing there); wait for it "
                "to end or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield folder
    finally:
        os.close(fd)  # closing drops the lock
