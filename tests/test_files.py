"""torobo.files: the bounded readers of the files users hand the stack. Every refusal is one
line naming the file; hostile files (alias bombs, deep nesting, huge or lying headers, zip
bombs) are refused at once, before anything is built or inflated. A folder one process
writes is refused to a second."""

from __future__ import annotations

import os
import zipfile

import numpy as np
import pytest

from tests.folder_holder import held_by_another_process
from torobo.files import (
    LOCK_FILE,
    MAX_YAML_DEPTH,
    FileFormatError,
    hold_folder,
    parse_yaml,
    quote,
    read_npy,
    read_npz,
    read_text,
    read_yaml,
)


def _refused(call, *args, **kwargs) -> str:
    with pytest.raises(FileFormatError) as info:
        call(*args, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    return message


def alias_bomb(levels: int = 9, width: int = 9) -> str:
    """The billion-laughs YAML: each level a list of `width` aliases of the one below."""
    lines = ["a0: &a0 [" + ", ".join(["lol"] * width) + "]"]
    for k in range(1, levels + 1):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("safety: {a: 1}\nsafety: {b: 2}\n", "line 2, column 1: key 'safety' is given twice"),
        ("pid: {kp: 350, kp: 0}\n", "line 1, column 16: key 'kp' is given twice"),
        ("joints:\n  j1: {home: 0}\n  j1: {home: 1}\n", "line 3, column 3: key 'j1' is given"),
        ("a: [1, 2\n", "YAML syntax error"),
        ("a: *nowhere\n", "found undefined alias"),
        ("a: &x [1, *x]\n", "line 1: alias *x refers to itself"),
        ("[" * 100 + "]" * 100, f"nested deeper than {MAX_YAML_DEPTH} levels"),
    ],
)
def test_yaml_refusals_name_the_place(text, message):
    """Duplicate keys at any depth (PyYAML keeps the last one silently), syntax errors,
    undefined and self-referring aliases, deep nesting: one line with the line number."""
    assert message in _refused(parse_yaml, text, "robot.yaml")


def test_yaml_merge_keys_may_be_overridden():
    """`<<: *defaults` beside an explicit key is YAML's override, not a duplicate."""
    data = parse_yaml("d: &d {kp: 1, kd: 2}\nj: {<<: *d, kp: 5}\n", "x.yaml")
    assert data["j"] == {"kp": 5, "kd": 2}


def test_yaml_floats_as_yaml_1_2_writes_them():
    """`4e-3` is a number (YAML 1.1 read it as a string); quoted it stays a string."""
    assert parse_yaml("[4e-3, 1E6, -2e+2, '4e-3', 1.5e-3, 12]", "x") == [
        0.004,
        1e6,
        -200.0,
        "4e-3",
        0.0015,
        12,
    ]


def test_yaml_numbers_and_booleans_are_yaml_1_2():
    """YAML 1.2's core schema, not PyYAML's 1.1: `1e9` and `1.0e9` are floats (1.1: strings),
    `1:30` a string (1.1: 90), `yes`/`no`/`on`/`off` strings (1.1: booleans), `0o17` octal."""
    text = "[1.0e9, 1e9, -.inf, 1:30, yes, no, on, off, true, False, 0o17, 0x1f, 75, 2001-12-14]"
    assert parse_yaml(text, "x") == [
        1e9, 1e9, float("-inf"), "1:30", "yes", "no", "on", "off", True, False, 15, 31, 75,
        "2001-12-14",
    ]  # fmt: skip
    assert parse_yaml(".nan", "x") != parse_yaml(".nan", "x")  # NaN


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("kp: 075\n", "line 1, column 5: 075: an integer with a leading zero is octal in YAML 1.1"),
        ("a: [1, -007]\n", "line 1, column 8: -007: an integer with a leading zero"),
        (
            "a: &a {kp: 1}\nb: &b {kp: 2}\nj: {<<: *a, <<: *b}\n",
            "line 3, column 13: a second merge key `<<` in one mapping",
        ),
        ("on: !!bool yes\n", "line 1, column 5: 'yes' is not a YAML 1.2 boolean"),
    ],
)
def test_yaml_ambiguous_numbers_and_merges_are_refused(text, message):
    """`075` (61 in YAML 1.1, 75 in 1.2) and a second `<<` (PyYAML let it override the first)
    are refused with the line, not read one way or the other silently."""
    assert message in _refused(parse_yaml, text, "robot.yaml")


def test_yaml_merge_keys_as_a_list_merge():
    """Several mappings merge as `<<: [*a, *b]`, the first winning as YAML says."""
    data = parse_yaml("a: &a {kp: 1}\nb: &b {kp: 2, kd: 3}\nj: {<<: [*a, *b]}\n", "x")
    assert data["j"] == {"kp": 1, "kd": 3}


def test_bundled_yaml_files_read_alike_in_yaml_1_1():
    """Every YAML file of configs/ reads the same under PyYAML's YAML 1.1 loader: none uses a
    spelling (yes, 075, 1:30, 4e-3) whose meaning changed."""
    import yaml

    from torobo.configs import ROBOTS_DIR

    files = sorted(ROBOTS_DIR.parent.rglob("*.yaml"))
    assert len(files) >= 4
    for path in files:
        assert read_yaml(path) == yaml.safe_load(path.read_text()), path


@pytest.mark.timeout(30)  # a hang guard: PyYAML and pydantic would expand 9^10 values
def test_alias_bomb_is_refused_at_once():
    """A billion-laughs file (9^10 values in 400 bytes) is refused from the parser's events,
    before any value is built."""
    text = alias_bomb()
    message = _refused(parse_yaml, text, "bomb.yaml")
    assert "anchors and aliases expand to more than" in message


@pytest.mark.timeout(30)  # a hang guard: parsing 7.8 MB of YAML takes minutes
def test_large_and_non_utf8_files_are_refused(tmp_path):
    """A file over the size limit is refused without being parsed; bytes that are not UTF-8
    are named with their offset."""
    big = tmp_path / "big.yaml"
    big.write_text("a: [" + "1, " * 2_600_000 + "1]\n")  # 7.8 MB
    assert "larger than 1048576 bytes" in _refused(read_yaml, big)
    latin = tmp_path / "latin1.yaml"
    latin.write_bytes("name: d\xe9j\xe0\n".encode("latin-1"))
    assert "not UTF-8 text (byte 0xe9 at offset 7)" in _refused(read_yaml, latin)
    assert "no such file" in _refused(read_text, tmp_path / "missing.yaml")


@pytest.mark.timeout(30)  # a hang guard: repr() of this value is 10^30 characters
def test_quote_is_short_for_any_value():
    """Error messages quote at most 80 characters of a value, even an alias-expanded one."""
    nested = ["x" * 1000]
    for _ in range(30):
        nested = [nested] * 10
    assert len(quote(nested)) <= 80
    assert quote("short") == "'short'"


# -- numpy files --------------------------------------------------------------------------
def test_npy_round_trip(tmp_path):
    """A plain array reads back equal, C or Fortran order, structured or not."""
    a = np.arange(12.0).reshape(3, 4)
    for name, value in (("c", a), ("f", np.asfortranarray(a)), ("s", np.zeros(3, "i4,f8"))):
        np.save(tmp_path / f"{name}.npy", value)
        np.testing.assert_array_equal(read_npy(tmp_path / f"{name}.npy"), value)


def test_npy_refusals(tmp_path):
    """Objects and pickles, an .npz renamed .npy, a header claiming 30 GiB in 128 bytes, a
    truncated file: refused from the header, nothing unpickled or allocated."""
    np.save(tmp_path / "objects.npy", np.array([{"a": 1}, None], dtype=object))
    assert "holds object values, not plain numbers" in _refused(read_npy, tmp_path / "objects.npy")
    np.savez(tmp_path / "data.npz", a=np.zeros(3))
    (tmp_path / "renamed.npy").write_bytes((tmp_path / "data.npz").read_bytes())
    assert "not an .npy array" in _refused(read_npy, tmp_path / "renamed.npy")
    claims = tmp_path / "claims.npy"
    with claims.open("wb") as fh:
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "<f8", "fortran_order": False, "shape": (4_000_000_000,)}
        )
    assert claims.stat().st_size == 128
    assert "claims 30518 MiB of data, more than the 1024 MiB" in _refused(read_npy, claims)
    np.save(tmp_path / "cut.npy", np.zeros(100))
    (tmp_path / "cut.npy").write_bytes((tmp_path / "cut.npy").read_bytes()[:-8])
    message = _refused(read_npy, tmp_path / "cut.npy")
    assert "claims 800 bytes of data, the file holds 792" in message


@pytest.mark.timeout(60)  # a hang guard: inflating the bomb
def test_npz_refusals(tmp_path):
    """A zip bomb (here 128 MiB of zeros in 130 kB, read with a 64 MiB limit; the default
    limit is 1 GiB) is refused from the zip directory's sizes before inflating; a truncated
    zip and a member holding objects are refused by name."""
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as zf, zf.open("a.npy", "w") as fh:
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "<f8", "fortran_order": False, "shape": (2**24,)}
        )
        block = bytes(1 << 20)
        for _ in range(128):
            fh.write(block)
    assert bomb.stat().st_size < 200_000
    message = _refused(read_npz, bomb, max_bytes=2**26)
    assert "would take 128 MiB unpacked, more than the 64 MiB" in message
    np.savez(tmp_path / "ok.npz", a=np.arange(3.0), names=np.array(["x", "y"]))
    arrays = read_npz(tmp_path / "ok.npz")
    assert arrays["names"].tolist() == ["x", "y"]
    (tmp_path / "cut.npz").write_bytes((tmp_path / "ok.npz").read_bytes()[:-30])
    assert "not a readable .npz file" in _refused(read_npz, tmp_path / "cut.npz")
    np.savez(tmp_path / "obj.npz", a=np.array([None], dtype=object))
    assert "obj.npz: a: holds object values" in _refused(read_npz, tmp_path / "obj.npz")


def test_a_held_folder_is_refused_to_a_second_process_until_it_ends(tmp_path):
    """While another process holds a folder, holding it is refused naming the folder, the
    holder's pid and what it does; once the holder has ended, the folder is free again."""
    folder = tmp_path / "out"
    with (
        held_by_another_process(folder, "sweep") as pid,
        pytest.raises(FileFormatError) as refused,
        hold_folder(folder, "sweep", FileFormatError),
    ):
        pass
    assert str(refused.value) == (
        f"{folder} is in use by process {pid} (another sweep writing there); wait for it to "
        "end or choose another --out"
    )
    with hold_folder(folder, "sweep", FileFormatError) as held:
        assert (held / LOCK_FILE).read_text() == f"{os.getpid()}\n"
