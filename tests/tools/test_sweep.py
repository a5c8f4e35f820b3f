"""Sweep files and running sweeps in this process: the grid's validation with its messages,
its tasks and keys, retry once then report, skip and resume from the journal, the tables,
and a small sweep of sessions end to end through `torobo sweep --serial`."""

from __future__ import annotations

import csv
import json
import shutil

import pytest
import yaml

from tests.folder_holder import held_by_another_process
from torobo.configs import DEFAULT_MODEL, PAPER_MODELS
from torobo.controllers.recording.recorder import Recorder
from torobo.tools.cli import main
from torobo.tools.sweep import cluster, runner
from torobo.tools.sweep.errors import SweepError
from torobo.tools.sweep.results import JOURNAL, Results
from torobo.tools.sweep.runner import Serial, run_sweep
from torobo.tools.sweep.sessions import _remove_earlier_try
from torobo.tools.sweep.spec import load_sweep
from torobo.tools.sweep.tasks import Task

TINY = {"first": 20, "every": 31, "duration": 30, "steps": 50}
"""A session with one attempt, ~3 s."""


def write(tmp_path, data: dict | str, name: str = "sweep.yaml"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize(
    ("sweep", "message"),
    [
        ({"sessions": {"w": [0.01]}, "trainings": {"data": "d.npz"}}, "give one of"),
        ({"sessions": {"wi": [0.01]}}, "sessions.wi: unknown key"),
        ({"sessions": {"w": [0.01, -1]}}, "sessions.w.1: Input should be greater than 0"),
        ({"sessions": {"w": [0.01, 0.01]}}, "sessions.w: each value once"),
        ({"sessions": {"w": []}}, "sessions.w: Value should have at least 1 item"),
        ({"sessions": {"condition": "both"}}, "sessions.condition.0: Input should be 'trained'"),
        ({"sessions": {"record": "all"}}, "sessions.record.0: Input should be 'full'"),
        ({"sessions": {"proposal": [0.1, 2]}}, "sessions.proposal.1"),
        ({"sessions": {"every": 30, "duration": 30}}, "attempts every 30 steps cannot last 30"),
        ({"sessions": {"models": ["nowhere"]}}, "nowhere"),
        ({"trainings": {"seed": [1]}}, "trainings.data: missing key"),
        ({"trainings": {"data": "d.npz", "dtype": "float16"}}, "trainings.dtype.0"),
        ({"sessions": {"w": 0.01}, "name": "{model}_{colour}"}, "'colour' is not a parameter"),
        ({"sessions": {"seed": [0, 1]}, "name": "{model}"}, "two tasks would share the folder"),
        ({"sessions": {}, "name": "a/{model}"}, "no slashes"),
    ],
)
def test_bad_sweep_files_are_refused_with_their_key(tmp_path, sweep, message):
    """Every problem of a sweep file is one line naming the file and the key."""
    with pytest.raises(SweepError) as err:
        load_sweep(write(tmp_path, sweep))
    assert message in str(err.value)
    assert "sweep.yaml" in str(err.value)


def test_a_sweep_file_that_is_no_mapping_is_refused(tmp_path):
    with pytest.raises(SweepError, match="expected a mapping"):
        load_sweep(write(tmp_path, "- sessions\n"))
    with pytest.raises(SweepError, match="key 'sessions' is given twice"):
        load_sweep(write(tmp_path, "sessions: {}\nsessions: {}\n"))


def test_grid_order_names_and_keys(tmp_path):
    """Models outermost, then the parameters in their order; folders name the swept values;
    a key covers the settings and the model's contents, not its path."""
    copy = tmp_path / "copy"
    shutil.copytree(DEFAULT_MODEL, copy)
    sweep = {
        "sessions": {
            "models": {"a": str(DEFAULT_MODEL), "b": "copy"},
            "w": [0.01, 0.1],
            "seed": [0, 1],
            **TINY,
        }
    }
    table, tasks = load_sweep(write(tmp_path, sweep))
    assert table == "attempts"
    assert [t.name for t in tasks[:4]] == [
        "a_w0.01_trained_seed0",
        "a_w0.01_trained_seed1",
        "a_w0.1_trained_seed0",
        "a_w0.1_trained_seed1",
    ]
    assert tasks[4].params["model_path"] == str(copy)  # relative to the sweep file
    assert len({t.key for t in tasks}) == 8
    renamed = {**sweep, "sessions": {**sweep["sessions"], "models": {"a": "copy", "b": "copy"}}}
    assert [t.key for t in load_sweep(write(tmp_path, renamed))[1]] == [t.key for t in tasks]
    shutil.rmtree(copy)
    shutil.copytree(PAPER_MODELS["model2"], copy)  # another model under the same path
    changed = load_sweep(write(tmp_path, sweep))[1]
    assert [t.key for t in changed[:4]] == [t.key for t in tasks[:4]]
    assert all(a.key != b.key for a, b in zip(changed[4:], tasks[4:], strict=True))


def fake_tasks(n: int) -> list[Task]:
    return [Task("session", f"t{i}", {"i": i, "x": f"v{i}"}, f"k{i}") for i in range(n)]


def test_a_failed_task_runs_once_more_then_is_reported(tmp_path, monkeypatch):
    """A task that fails once is run again and kept; one that fails twice is journaled with
    its error, listed in failed.csv, and run again by the next sweep."""
    tries = {}

    def flaky(task, out, hooks=None):
        tries[task.name] = tries.get(task.name, 0) + 1
        if (task.name == "t1" and tries["t1"] == 1) or task.name == "t2":
            raise RuntimeError(f"{task.name} broke")
        return [{**task.params, "y": 2 * task.params["i"]}], 0.1

    monkeypatch.setattr(runner, "run_task", flaky)
    tasks = fake_tasks(3)
    report = run_sweep(tasks, tmp_path, "rows", Serial(tmp_path))
    assert tries == {"t0": 1, "t1": 2, "t2": 2}
    assert report.failed == [{"name": "t2", "key": "k2", "error": "RuntimeError: t2 broke"}]
    assert [r["y"] for r in report.rows] == [0, 2]
    failed = list(csv.DictReader((tmp_path / "failed.csv").open()))
    assert failed == [{"name": "t2", "key": "k2", "error": "RuntimeError: t2 broke"}]
    tries.clear()
    monkeypatch.setattr(runner, "run_task", lambda t, o, h=None: ([dict(t.params)], 0.1))
    again = run_sweep(tasks, tmp_path, "rows", Serial(tmp_path))
    assert (again.skipped, again.ran, again.failed) == (2, 1, [])
    assert not (tmp_path / "failed.csv").exists()


def test_an_interrupted_sweep_resumes_where_it_stopped(tmp_path, monkeypatch):
    """Ctrl-C keeps every finished task; the rerun runs only the others, and a torn last
    journal line (a kill while writing) is cut off and said so, the next entry on a line of
    its own, no entry lost; the table is in the sweep's order."""
    ran = []

    def stop_at_t2(task, out, hooks=None):
        if task.name == "t2":
            raise KeyboardInterrupt
        ran.append(task.name)
        return [dict(task.params)], 0.1

    monkeypatch.setattr(runner, "run_task", stop_at_t2)
    tasks = fake_tasks(4)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(tasks, tmp_path, "rows", Serial(tmp_path))
    journal = tmp_path / JOURNAL
    whole = journal.read_text()
    with journal.open("a") as fh:
        fh.write('{"key": "k3", "na')
    said = []
    assert [e for e in Results(tmp_path, "rows", tasks, said.append).entries] == ["k0", "k1"]
    assert said == [
        f"{journal}: its last line was torn (17 bytes, a sweep killed while writing it): cut "
        "off; its task runs again"
    ]
    assert journal.read_text() == whole

    def run_all(task, out, hooks=None):
        ran.append(task.name)
        return [dict(task.params)], 0.1

    monkeypatch.setattr(runner, "run_task", run_all)
    report = run_sweep(tasks, tmp_path, "rows", Serial(tmp_path))
    assert ran == ["t0", "t1", "t2", "t3"]
    assert report.skipped == 2
    lines = journal.read_text().splitlines()
    assert [json.loads(line)["key"] for line in lines] == ["k0", "k1", "k2", "k3"]
    table = list(csv.DictReader((tmp_path / "rows.csv").open()))
    assert [r["x"] for r in table] == ["v0", "v1", "v2", "v3"]
    pq = pytest.importorskip("pyarrow.parquet")
    assert pq.read_table(tmp_path / "rows.parquet").to_pylist() == [t.params for t in tasks]


@pytest.mark.integration
def test_sweep_of_sessions_serial_end_to_end(tmp_path, capsys):
    """`torobo sweep --serial` runs every session, writes the attempts with all their
    parameters, the summary by the swept parameter and its figures; a rerun skips them all."""
    sweep = write(
        tmp_path, {"sessions": {"models": [str(DEFAULT_MODEL)], "stiffness": [200, 400], **TINY}}
    )
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--serial", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "attempts.csv").open()))
    assert [r["stiffness"] for r in rows] == ["200.0", "400.0"]
    assert {"model", "w", "seed", "steps", "window", "record", "key", "session"} <= set(rows[0])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["factor"] == "stiffness"
    assert set(summary["conditions"]) == {"200.0", "400.0"}
    assert (out / "by_stiffness.png").stat().st_size > 10_000
    assert (out / "sessions" / "model1_w0.01_trained_stiffness400" / "ticks.npy").is_file()
    capsys.readouterr()
    assert main(["sweep", str(sweep), "--serial", "--out", str(out), "--by", "w"]) == 0
    assert "0 run now, 2 done before" in capsys.readouterr().out
    assert json.loads((out / "summary.json").read_text())["factor"] == "w"
    assert main(["sweep", str(sweep), "--serial", "--out", str(out), "--by", "colour"]) == 2
    assert "--by colour: not a parameter of the sweep" in capsys.readouterr().err


def test_sweep_options_refused(tmp_path, capsys):
    """--address with --serial, and fewer than one worker, are refused before any task."""
    sweep = write(tmp_path, {"sessions": {"models": [str(DEFAULT_MODEL)], **TINY}})
    out = tmp_path / "out"
    cases = [
        (["--serial", "--address", "127.0.0.1:6379"], "cannot go with --serial"),
        (["--workers", "0"], "--workers 0: give at least 1"),
    ]
    for args, message in cases:
        assert main(["sweep", str(sweep), "--out", str(out), *args]) == 2
        assert message in capsys.readouterr().err
    assert not (out / JOURNAL).exists()


@pytest.mark.parametrize(
    ("address", "loopback"),
    [
        ("127.0.0.1:6379", True),
        ("ray://localhost:10001", True),
        ("[::1]:6379", True),
        ("10.0.0.5:6379", False),
        ("head.example.org:6379", False),
        ("auto", False),
    ],
)
def test_cluster_addresses_on_loopback_are_told_apart(address, loopback):
    """Only a loopback cluster address is joined as a loopback node (docs/sweep.md)."""
    assert cluster._on_loopback(address) is loopback


def test_only_an_earlier_try_of_a_session_is_removed(tmp_path):
    """Before a session runs again, its folder is removed when it holds a run (an earlier
    try); a folder there that holds no run, or a link, is refused naming it, and kept."""
    earlier = tmp_path / "earlier"
    Recorder(earlier, {}).close(status="fault")
    _remove_earlier_try(earlier)
    assert not earlier.exists()
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("keep me")
    link = tmp_path / "link"
    link.symlink_to(theirs)
    for folder in (theirs, link):
        with pytest.raises(SweepError) as err:
            _remove_earlier_try(folder)
        assert str(err.value) == (
            f"{folder} exists and is not a session's recording; it is not removed: move it, "
            "or choose another --out"
        )
    assert (theirs / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize(
    ("line", "problem"),
    [
        ("not json", "not JSON"),
        ("[1, 2]", "not a mapping"),
        ('{"name": "t0", "status": "done", "rows": []}', "`key` is not text"),
        ('{"key": "k0", "name": "t0", "status": "maybe"}', "status 'maybe', not done or failed"),
        ('{"key": "k0", "name": "t0", "status": "done", "rows": {"x": 1}}', "`rows` is not a"),
        ('{"key": "k0", "name": "t0", "status": "done", "rows": [{"x": [1]}]}', "holds a list"),
        ('{"key": "k0", "name": "t0", "status": "failed", "error": 3}', "`error` is not text"),
        ("\xff\xfe", "not JSON"),
    ],
)
def test_an_edited_journal_line_is_refused_with_its_number(tmp_path, line, problem):
    """A whole journal line that is no task's entry is refused before any task runs, naming
    the line and what is wrong: never a traceback, never skipped."""
    tasks = fake_tasks(2)
    good = {"key": "k1", "name": "t1", "status": "done", "rows": [{"x": "v1"}]}
    (tmp_path / JOURNAL).write_bytes((json.dumps(good) + "\n" + line + "\n").encode("latin1"))
    with pytest.raises(SweepError) as refused:
        run_sweep(tasks, tmp_path, "rows", Serial(tmp_path), quiet=True)
    assert str(refused.value).startswith(f"{tmp_path / JOURNAL}: line 2 is no task's entry (")
    assert problem in str(refused.value)
    assert "\n" not in str(refused.value)


def test_journal_rows_of_two_types_in_a_column_are_refused(tmp_path):
    """A value of the journal edited to another type (text for a number) is refused before
    any task runs, rather than failing the table after the first."""
    pytest.importorskip("pyarrow")
    tasks = fake_tasks(3)
    rows = [{"x": 1.5}, {"x": "a"}]
    (tmp_path / JOURNAL).write_text(
        "".join(
            json.dumps({"key": f"k{i}", "name": f"t{i}", "status": "done", "rows": [r]}) + "\n"
            for i, r in enumerate(rows)
        )
    )
    with pytest.raises(SweepError, match=r"rows of journal\.jsonl give a column values of two"):
        run_sweep(tasks, tmp_path, "rows", Serial(tmp_path), quiet=True)


def test_a_grid_larger_than_the_limit_is_refused_unless_allowed(tmp_path, capsys):
    """A grid of a million sessions is refused at once with its size; `--max-tasks` (or
    `max_tasks`) lets a larger grid than the default through."""
    lists = {k: list(range(1, 11)) for k in ("seed", "every", "duration", "steps", "window")}
    huge = write(tmp_path, {"sessions": {"models": [str(DEFAULT_MODEL)], "w": [0.1] , **lists,
                                         "iterations": list(range(1, 11))}})  # fmt: skip
    assert main(["sweep", str(huge), "--serial", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"error: {huge}: its grid makes 1,000,000 tasks, more than 10,000; shorten its lists, "
        "or give --max-tasks 1000000 to run them all\n"
    )
    assert not (tmp_path / "o").exists()
    small = write(tmp_path, {"sessions": {"models": [str(DEFAULT_MODEL)], "seed": [0, 1, 2]}})
    with pytest.raises(SweepError, match="makes 3 tasks, more than 2;"):
        load_sweep(small, max_tasks=2)
    assert len(load_sweep(small, max_tasks=3)[1]) == 3


def test_a_second_sweep_on_one_folder_is_refused(tmp_path, capsys):
    """While a sweep holds its folder, a second `torobo sweep` on it is refused in one line
    naming the folder and the first's pid, and writes nothing there."""
    sweep = write(tmp_path, {"sessions": {"models": [str(DEFAULT_MODEL)], **TINY}})
    out = tmp_path / "out"
    with held_by_another_process(out, "sweep") as pid:
        assert main(["sweep", str(sweep), "--serial", "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"error: {out} is in use by process {pid} (another sweep writing there); wait for it "
        "to end or choose another --out\n"
    )
    assert not (out / JOURNAL).exists()
