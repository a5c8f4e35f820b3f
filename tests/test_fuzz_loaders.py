"""Property-based tests (hypothesis) of the loaders of users' files: the robot YAML, teaching
specs, teaching data, replay trajectories, checkpoints, model cards and run folders. Each gets
FUZZ_EXAMPLES generated inputs, derived from a valid file by random edits (values replaced by
odd ones: NaN, inf, huge, negative, wrong types; keys dropped, added or repeated; bytes cut or
flipped). Every input must load into something valid or be refused with the loader's own
error: never a traceback, never a hang, never an accepted value the stack cannot use.

Deterministic: hypothesis derives its examples from a fixed seed (`derandomize`)."""

from __future__ import annotations

import contextlib
import copy
import json
import math
import shutil

import numpy as np
import pytest
import torch
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from safetensors.torch import save_file

from tests.pvrnn_helpers import own_spec, tiny_training_config
from torobo.config import RobotConfig, load_robot_config
from torobo.configs import DEFAULT_MODEL, DEFAULT_ROBOT
from torobo.controllers.errors import PlannerError, RecordingError
from torobo.controllers.planners.replay import ReplayPlanner
from torobo.controllers.recording.recorder import Recorder, Signal, load_run
from torobo.errors import ToroboError
from torobo.hal.errors import ConfigError
from torobo.pvrnn import dataset
from torobo.pvrnn.checkpoint import Checkpoint, load_checkpoint, read_card, save_checkpoint
from torobo.pvrnn.errors import CheckpointError, DataError
from torobo.pvrnn.params import init_params
from torobo.pvrnn.spec import TeachingSpec

pytestmark = pytest.mark.integration

FUZZ_EXAMPLES = 2000
"""Generated inputs per loader in the default run (README: the fuzz counts)."""

FUZZ = settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# -- odd values and edits of nested documents ---------------------------------------------
ODD_FLOATS = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, -1.0,
                              1e-320, 4e-3, 2.0**53])  # fmt: skip
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    ODD_FLOATS,
    st.text(max_size=12),
)
VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4),
    st.dictionaries(st.text(max_size=6), SCALARS, max_size=3),
)


def _paths(node, prefix=()) -> list[tuple]:
    """Every key path of a nested dict/list document."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*prefix, i))
    return out


def _edit(doc, path: tuple, how: str, value):
    """Replace, delete, or add a key beside the node at `path` (in place)."""
    parent = doc
    for part in path[:-1]:
        parent = parent[part]
    key = path[-1]
    if how == "replace":
        parent[key] = value
    elif how == "delete":
        del parent[key]
    elif isinstance(parent, dict):
        parent[f"{key}_extra"] = value
    else:
        parent.append(value)


def edited(base) -> st.SearchStrategy:
    """Documents made from `base` by one to four random edits."""
    paths = _paths(base)
    edit = st.tuples(st.sampled_from(paths), st.sampled_from(["replace", "delete", "add"]), VALUES)

    def apply(edits):
        doc = copy.deepcopy(base)
        for path, how, value in edits:
            # an earlier edit may have removed or replaced the path
            with contextlib.suppress(KeyError, IndexError, TypeError, AttributeError):
                _edit(doc, path, how, value)
        return doc

    return st.lists(edit, min_size=1, max_size=4).map(apply)


def text_edited(text: str) -> st.SearchStrategy:
    """`text` with a random slice cut, repeated, or replaced by random characters."""
    lines = text.splitlines(keepends=True)

    def apply(args):
        how, i, j, junk = args
        i, j = sorted((i % (len(text) + 1), j % (len(text) + 1)))
        if how == "cut":
            return text[:i] + text[j:]
        if how == "repeat_line":
            k = i % len(lines)
            return "".join(lines[: k + 1] + lines[k:])
        return text[:i] + junk + text[j:]

    return st.tuples(
        st.sampled_from(["cut", "repeat_line", "junk"]),
        st.integers(0, 10**6),
        st.integers(0, 10**6),
        st.text(max_size=8),
    ).map(apply)


def _finite_numbers(node) -> bool:
    if isinstance(node, dict):
        return all(_finite_numbers(v) for v in node.values())
    if isinstance(node, list | tuple):
        return all(_finite_numbers(v) for v in node)
    return not isinstance(node, float) or math.isfinite(node)


def _refusal(exc: ToroboError) -> None:
    """A refusal says something, briefly: no value quoted at length."""
    text = str(exc)
    assert text
    assert all(len(line) < 600 for line in text.splitlines())


# -- the robot YAML -----------------------------------------------------------------------
ROBOT_TEXT = DEFAULT_ROBOT.read_text()
ROBOT = yaml.safe_load(ROBOT_TEXT)


def _dump(doc) -> str:
    return yaml.dump(doc, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper))


@pytest.fixture(scope="module")
def robot_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz_robot")
    (folder / "torobo.xml").write_text((DEFAULT_ROBOT.parent / "torobo.xml").read_text())
    return folder / "robot.yaml"


@FUZZ
@given(st.one_of(edited(ROBOT).map(_dump), text_edited(ROBOT_TEXT)))
def test_fuzz_robot_yaml(robot_file, text):
    """Edited robot YAMLs load into a config whose every number is finite, or are refused
    with a ConfigError (the model check is left out for speed: it has its own tests)."""
    robot_file.write_text(text)
    try:
        config = load_robot_config(robot_file, check_model=False)
    except ConfigError as exc:
        _refusal(exc)
        return
    assert isinstance(config, RobotConfig)
    assert _finite_numbers(config.model_dump())


# -- teaching specs -----------------------------------------------------------------------
SPEC = own_spec()


@FUZZ
@given(st.one_of(edited(SPEC), st.just(SPEC)))
def test_fuzz_teaching_spec(data):
    """Edited specs parse into a spec with finite patterns inside the ranges, or DataError."""
    try:
        spec = TeachingSpec.from_dict(data)
    except DataError as exc:
        _refusal(exc)
        return
    templates = spec.templates()
    assert np.isfinite(templates).all()
    lo, hi = spec.joint_ranges[:, 0], spec.joint_ranges[:, 1]
    assert np.all((templates >= lo) & (templates <= hi))


# -- teaching data ------------------------------------------------------------------------
def _teaching_arrays() -> dict[str, np.ndarray]:
    data = dataset.generate(TeachingSpec.from_dict(SPEC), sequences=2, cycles=3, seed=0)
    return {
        "format": np.array(dataset.DATA_FORMAT),
        "version": np.array(dataset.DATA_VERSION),
        "angles": data.angles,
        "lengths": data.lengths,
        "joint_names": np.array(data.joint_names),
        "joint_ranges": data.joint_ranges,
        "spec": np.array(json.dumps(SPEC)),
        "cycle_labels": data.cycle_labels,
        "cycle_states": data.cycle_states,
    }


TEACHING = _teaching_arrays()


def _filled(shape: tuple, fill: float, dtype: str) -> np.ndarray:
    with np.errstate(invalid="ignore", over="ignore"):  # NaN as an integer: whatever it gives
        return np.full(shape, fill).astype(dtype)


ARRAYS = st.one_of(
    st.builds(np.array, SCALARS.filter(lambda v: not isinstance(v, int) or abs(v) < 2**63)),
    st.builds(
        _filled,
        st.lists(st.integers(0, 4), max_size=3).map(tuple),
        ODD_FLOATS,
        st.sampled_from(["f8", "f4", "i8", "i2", "U3", "bool"]),
    ),
)
CSV_TEXT = (
    "# range j1 -1 1\n# range j2 -1 1\nsequence,j1,j2\n0,0.1,0.2\n0,0.2,0.1\n1,0,0\n1,0.3,0\n"
)


def _write_teaching(path, args) -> None:
    kind, changes, cut = args
    if kind == "csv":
        path.with_suffix(".csv").write_text(changes)
        return
    arrays = dict(TEACHING)
    for key, value in changes:
        if value is None:
            arrays.pop(key, None)
        else:
            arrays[key] = value
    np.savez(path, **arrays)
    if cut:
        raw = path.read_bytes()
        path.write_bytes(raw[: cut % len(raw)])


TEACHING_FILES = st.one_of(
    st.tuples(
        st.just("npz"),
        st.lists(
            st.tuples(st.sampled_from([*TEACHING, "extra"]), st.one_of(st.none(), ARRAYS)),
            min_size=1,
            max_size=3,
        ),
        st.one_of(st.just(0), st.integers(1, 10**6)),
    ),
    st.tuples(st.just("csv"), text_edited(CSV_TEXT), st.just(0)),
)


@FUZZ
@given(TEACHING_FILES)
def test_fuzz_teaching_data(tmp_path_factory, args):
    """Edited .npz teaching data (arrays dropped, replaced, the zip cut short) and edited
    CSV recordings load into valid data or are refused with DataError."""
    path = tmp_path_factory.mktemp("t") / "data.npz"
    _write_teaching(path, args)
    if args[0] == "csv":
        path = path.with_suffix(".csv")
    try:
        data = dataset.load(path)
    except DataError as exc:
        _refusal(exc)
        return
    assert np.isfinite(data.angles).all()
    assert np.isfinite(data.joint_ranges).all()
    if data.cycle_labels is not None and data.cycle_labels.size:
        assert data.cycle_labels.max() < len(data.spec.pattern_names)


# -- replay trajectories ------------------------------------------------------------------
REPLAY_JOINTS = ("a", "b", "c", "d")


def _write_replay(path, args) -> None:
    kind, array, cut, flip = args
    if kind == "csv":
        path.with_suffix(".csv").write_text(array)
        return
    np.save(path, array, allow_pickle=True)
    raw = bytearray(path.read_bytes())
    if flip is not None:
        raw[flip % len(raw)] ^= 0xFF
    path.write_bytes(bytes(raw[: cut % (len(raw) + 1)] if cut else raw))


REPLAY_FILES = st.one_of(
    st.tuples(
        st.just("npy"),
        st.one_of(
            ARRAYS,
            st.builds(lambda n, v: np.full((n, 4), v), st.integers(1, 5), ODD_FLOATS),
            st.just(np.array([{"q": 1}], dtype=object)),
        ),
        st.one_of(st.just(0), st.integers(1, 10**4)),
        st.one_of(st.none(), st.integers(0, 10**4)),
    ),
    st.tuples(
        st.just("csv"),
        text_edited("a,b,c,d\n0.1,0.2,0.3,0.4\n0.2,0.2,0.3,0.4\n"),
        st.just(0),
        st.none(),
    ),
)


@FUZZ
@given(REPLAY_FILES)
def test_fuzz_replay_file(tmp_path_factory, args):
    """Odd, object, cut or flipped .npy files and edited CSVs: a planner with a finite
    (steps, 4) trajectory, or PlannerError."""
    path = tmp_path_factory.mktemp("r") / "traj.npy"
    _write_replay(path, args)
    if args[0] == "csv":
        path = path.with_suffix(".csv")
    try:
        planner = ReplayPlanner.from_file(path, REPLAY_JOINTS)
    except PlannerError as exc:
        _refusal(exc)
        return
    assert planner.trajectory.ndim == 2
    assert planner.trajectory.shape[1] == 4
    assert np.isfinite(planner.trajectory).all()


# -- checkpoints --------------------------------------------------------------------------
def _checkpoint_parts(tmp_path_factory):
    spec = TeachingSpec.from_dict(SPEC)
    cfg = tiny_training_config(spec, layers=((4, 1, 2.0),))
    path = save_checkpoint(
        tmp_path_factory.mktemp("c") / "model.safetensors",
        Checkpoint(cfg, init_params(cfg, seed=0), epoch=3, spec=SPEC),
    )
    from safetensors.torch import safe_open

    with safe_open(str(path), framework="pt") as f:
        return dict(f.metadata()), {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118


META_KEYS = ["format", "format_version", "config", "epoch", "adam_step", "spec", "extra"]
TENSOR_EDITS = st.sampled_from(["nan", "inf", "reshape", "drop", "float16", "int", "empty"])
META_VALUES = st.one_of(st.text(max_size=20), st.sampled_from(['{"layers": []}', "[]", "{",
                        "-1", "1e3", "null", '{"joint_names": 3}']))  # fmt: skip


def _edit_tensor(t: torch.Tensor, how: str) -> torch.Tensor | None:
    if how in ("nan", "inf"):
        return torch.full_like(t, float(how), dtype=torch.float32)
    if how == "reshape":
        return t.reshape(-1)
    if how == "float16":
        return t.to(torch.float16)
    if how == "int":
        return t.to(torch.int32)
    if how == "empty":
        return torch.zeros(0)
    return None


@pytest.fixture(scope="module")
def checkpoint_parts(tmp_path_factory):
    return _checkpoint_parts(tmp_path_factory)


@FUZZ
@given(
    st.lists(st.tuples(st.integers(0, 100), TENSOR_EDITS), max_size=2),
    st.lists(st.tuples(st.sampled_from(META_KEYS), st.one_of(st.none(), META_VALUES)), max_size=2),
    st.one_of(st.none(), st.integers(0, 10**6)),
)
def test_fuzz_checkpoint(checkpoint_parts, tmp_path_factory, tensor_edits, meta_edits, flip):
    """Checkpoints with tensors made NaN, misshapen, retyped or dropped, metadata replaced or
    dropped, a byte flipped: a checkpoint with finite weights of the right shapes, or
    CheckpointError."""
    meta, tensors = copy.deepcopy(checkpoint_parts)
    names = sorted(tensors)
    for i, how in tensor_edits:
        name = names[i % len(names)]
        if name not in tensors:
            continue  # dropped by an earlier edit
        edited_tensor = _edit_tensor(tensors[name], how)
        if edited_tensor is None:
            tensors.pop(name, None)
        else:
            tensors[name] = edited_tensor
    for key, value in meta_edits:
        if value is None:
            meta.pop(key, None)
        else:
            meta[key] = value
    path = tmp_path_factory.mktemp("k") / "model.safetensors"
    save_file({k: v.contiguous() for k, v in tensors.items()}, str(path), metadata=meta)
    if flip is not None:
        raw = bytearray(path.read_bytes())
        raw[flip % len(raw)] ^= 0x5A
        path.write_bytes(bytes(raw))
    try:
        ckpt = load_checkpoint(path)
    except CheckpointError as exc:
        _refusal(exc)
        return
    assert ckpt.epoch >= 0
    for t in ckpt.params.values():
        assert np.isfinite(t).all()


# -- model cards and run folders ----------------------------------------------------------
CARD_TEXT = (DEFAULT_MODEL / "model.json").read_text()
CARD = json.loads(CARD_TEXT)


@FUZZ
@given(st.one_of(edited(CARD).map(json.dumps), text_edited(CARD_TEXT)))
def test_fuzz_model_card(tmp_path_factory, text):
    """A bundled model's card with values replaced, keys dropped or added, text cut or
    replaced: a card whose entries resuming, exporting and a sweep read are of their types,
    or CheckpointError."""
    path = tmp_path_factory.mktemp("card") / "model.safetensors"
    path.with_suffix(".json").write_text(text)
    try:
        card = read_card(path)
    except CheckpointError as exc:
        _refusal(exc)
        return
    t = card["training"]
    assert t["lr"] > 0
    assert isinstance(t["seed"], int)
    assert t["seed"] >= 0
    assert isinstance(t["dtype"], str)
    assert isinstance(card.get("data", {}).get("path", ""), str)
    assert card.get("wall_seconds", 0) >= 0


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A run folder as the control loop writes it (the recorder, its facts), 5 ticks of the
    planner joints and 2 planner steps."""
    folder = tmp_path_factory.mktemp("run") / "run"
    facts = {"joint_names": ["a", "b"], "planner_joints": ["b"], "control_period_s": 0.001,
             "planner_every_ticks": 40}  # fmt: skip
    rec = Recorder(folder, facts, block_rows=2)
    ticks = rec.table("ticks", [Signal("time", "s"), Signal("q", "rad", ("a", "b"))])
    planner = rec.table("planner", [Signal("time", "s"), Signal("kl_layer1", "nats")])
    for i in range(5):
        ticks.row()[:] = [i * 0.001, 0.1 * i, -0.1 * i]
    for i in range(2):
        planner.row()[:] = [i * 0.04, 0.5]
    rec.close(status="completed")
    return folder


RUN_FILES = st.sampled_from(["run.json", "ticks.npy", "planner.npy"])


@FUZZ
@given(RUN_FILES, st.integers(0, 10**6), st.sampled_from(["cut", "flip", "edit"]), st.data())
def test_fuzz_run_folder(run_folder, tmp_path_factory, name, at, how, data):
    """A run folder with run.json or a table cut at any byte, a byte flipped, or run.json's
    values replaced and keys dropped: a run whose tables hold the columns run.json lists
    and whose facts a figure reads are of their types, or RecordingError."""
    folder = tmp_path_factory.mktemp("r") / "run"
    shutil.copytree(run_folder, folder)
    path = folder / name
    raw = path.read_bytes()
    if how == "cut":
        raw = raw[: at % len(raw)]
    elif how == "flip":
        flipped = bytearray(raw)
        flipped[at % len(raw)] ^= 0x5A
        raw = bytes(flipped)
    elif name == "run.json":
        raw = json.dumps(data.draw(edited(json.loads(raw)))).encode()
    path.write_bytes(raw)
    try:
        run = load_run(folder, control=True)
    except RecordingError as exc:
        _refusal(exc)
        return
    assert all(isinstance(j, str) for j in run.meta["planner_joints"])
    assert run.meta["control_period_s"] > 0
    for table, info in run.meta["tables"].items():
        if run.tables[table] is not None:
            for signal in info["signals"]:
                assert run.signal(signal, table).shape[0] == len(run.tables[table])
