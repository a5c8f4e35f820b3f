"""Running a sweep: its tasks in this process one after another, or as Ray tasks on a
cluster, each retried once when it fails, journaled as it finishes (`results.py`), under a
progress bar with the sessions done, the time left and the number of workers.

Both ways run the same function (`run_task`) on the same tasks and write the table in the
sweep's order, so they give the same table. A rerun skips every task whose key the journal
has as done: an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import time
from collections import Counter, deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from torobo.files import clip, hold_folder
from torobo.tools.sweep.cluster import ray_cluster, ray_installed
from torobo.tools.sweep.errors import SweepError, TaskInterruptedError
from torobo.tools.sweep.results import Results
from torobo.tools.sweep.sessions import run_session_task
from torobo.tools.sweep.tasks import Task
from torobo.tools.sweep.training import run_training_task

MAX_TRIES = 2
"""A failed task runs once more; a second failure is reported with its error."""
ERROR_CHARS = 2000
"""Longest error message kept in the journal [characters]."""


def run_task(task: Task, out: str, extra_hooks: Callable | None = None) -> tuple[list[dict], float]:
    """Run `task` with its folder under `out`: its rows and wall time [s]. Module-level, so
    that Ray ships it to a worker by reference. `extra_hooks(robot, experimenter)` may add
    loop hooks to a session (in this process only)."""
    t0 = time.perf_counter()
    if task.kind == "session":
        rows = run_session_task(task, Path(out), extra_hooks)
    else:
        rows = run_training_task(task, Path(out))
    return rows, time.perf_counter() - t0


Finished = tuple[Task, list[dict] | None, BaseException | None, float]
"""A task that ended: its rows, or the exception it raised; its wall time [s]."""


class Serial:
    """The tasks in this process, in the order submitted.

    Args:
        out: the sweep's folder.
        extra_hooks: `(task, robot, experimenter) -> hooks` for sessions (e.g. a video).
    """

    workers = 1

    def __init__(self, out: Path, extra_hooks: Callable | None = None) -> None:
        self.out, self.extra_hooks = out, extra_hooks
        self.queue: deque[Task] = deque()

    @property
    def pending(self) -> int:
        return len(self.queue)

    def submit(self, task: Task) -> None:
        self.queue.append(task)

    def next(self) -> Finished:
        task = self.queue.popleft()
        extra = self.extra_hooks
        hooks = (lambda r, e: extra(task, r, e)) if extra else None
        t0 = time.perf_counter()
        try:
            rows, seconds = run_task(task, str(self.out), hooks)
        except Exception as exc:
            return task, None, exc, time.perf_counter() - t0
        return task, rows, None, seconds

    def cancel(self) -> None:
        self.queue.clear()


class OnRay:
    """The tasks as Ray tasks on the cluster `ray` is connected to, each on `task.cpus`
    CPUs; as many run at once as the cluster has CPUs for.

    Args:
        ray: the initialised `ray` module (`cluster.ray_cluster`).
        out: the sweep's folder, the same path on every machine of the cluster.
    """

    def __init__(self, ray, out: Path) -> None:
        self.ray, self.out = ray, out
        # retries are the sweep's (MAX_TRIES, the same as in this process), not Ray's
        self.remote = ray.remote(max_retries=0)(run_task)
        self.refs: dict[object, Task] = {}
        self.workers = int(ray.cluster_resources().get("CPU", 0))

    @property
    def pending(self) -> int:
        return len(self.refs)

    def submit(self, task: Task) -> None:
        ref = self.remote.options(num_cpus=task.cpus).remote(task, str(self.out))
        self.refs[ref] = task

    def next(self) -> Finished:
        (ref,), _ = self.ray.wait(list(self.refs), num_returns=1)
        task = self.refs.pop(ref)
        try:
            rows, seconds = self.ray.get(ref)
        except self.ray.exceptions.RayTaskError as exc:
            return task, None, exc.cause or exc, 0.0
        except self.ray.exceptions.RayError as exc:  # a worker or node lost
            return task, None, exc, 0.0
        return task, rows, None, seconds

    def cancel(self) -> None:
        for ref in self.refs:
            self.ray.cancel(ref, force=True)
        self.refs.clear()


@contextmanager
def backend(
    out: Path,
    serial: bool = False,
    address: str | None = None,
    workers: int | None = None,
    extra_hooks: Callable | None = None,
    say: Callable[[str], None] = print,
) -> Iterator[Serial | OnRay]:
    """Where the tasks run: in this process (`serial`, or Ray not installed), else on Ray:
    a local Ray of `workers` CPUs on loopback (default), or the cluster at `address`.
    `extra_hooks` (sessions' loop hooks, e.g. a video) work in this process only. The
    sweep's folder `out` is held for this process as long as the backend lives
    (`hold_folder`): a second sweep on it would interleave its journal and its tasks' logs.

    Raises:
        SweepError: an address or hooks without Ray to honour them; another process holds
            `out`.
    """
    if not serial and address is None and not ray_installed():
        say("Ray is not installed (pip install -e '.[sweep]'): running the tasks one by one here")
        serial = True
    if serial and address is not None:
        raise SweepError("--address joins a Ray cluster; it cannot go with --serial")
    if not serial and extra_hooks is not None:
        raise SweepError("loop hooks (a video) run in this process only: run with --serial")
    with hold_folder(out, "sweep", SweepError):
        if serial:
            yield Serial(out, extra_hooks)
            return
        with ray_cluster(address, workers) as ray:
            yield OnRay(ray, out)


@dataclass
class SweepReport:
    """How a sweep went: its tasks, those skipped as done before, those run now, the
    failures (name, key, error), every row of the sweep in its order, and the wall time."""

    tasks: int
    skipped: int
    ran: int
    failed: list[dict] = field(default_factory=list)
    rows: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    workers: int = 1


def run_sweep(
    tasks: list[Task],
    out: Path,
    table: str,
    backend: Serial | OnRay,
    describe: Callable[[list[dict]], str] | None = None,
    console: Console | None = None,
    fatal: tuple[type[Exception], ...] = (),
    quiet: bool = False,
) -> SweepReport:
    """Run the tasks of the sweep not done yet in `out` on `backend`, journaling each as it
    finishes and rewriting the table `table`; `describe(rows)` says in a few words what a
    finished task measured (printed above the progress bar; `quiet`: no bar).

    Raises:
        KeyboardInterrupt: the sweep was interrupted (Ctrl-C, SIGTERM in a session); the
            tasks still running are cancelled, everything finished is kept.
        Exception: a task raised one of `fatal` (the caller's to handle, not the task's:
            e.g. no rendering for a video); the other tasks are cancelled.
    """
    t0 = time.perf_counter()
    console = console or Console(stderr=True)
    results = Results(out, table, tasks, lambda text: console.print(text, markup=False))
    results.write_tables()  # a journal that cannot be tabled is refused before any task runs
    todo = [t for t in tasks if not results.done(t)]
    tries: Counter[str] = Counter()
    bar = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[workers]} workers, {task.fields[failed]} failed"),
        console=console,
        disable=quiet,
    )
    kind = tasks[0].kind if tasks else "task"
    failed = 0
    with bar:
        line = bar.add_task(
            f"{kind}s",
            total=len(tasks),
            completed=len(tasks) - len(todo),
            workers=backend.workers,
            failed=0,
        )
        for task in todo:
            backend.submit(task)
            tries[task.key] += 1
        try:
            while backend.pending:
                task, rows, error, seconds = backend.next()
                if isinstance(error, TaskInterruptedError | KeyboardInterrupt):
                    raise KeyboardInterrupt
                if isinstance(error, fatal):
                    backend.cancel()
                    raise error
                message = None if error is None else clip(_message(error), ERROR_CHARS)
                if message is not None and tries[task.key] < MAX_TRIES:
                    bar.console.print(f"{task.name}: failed ({clip(message, 300)}); once more")
                    tries[task.key] += 1
                    backend.submit(task)
                    continue
                results.record(task, rows, message, tries[task.key], seconds)
                if message is None:
                    assert rows is not None  # a task that did not fail has its rows
                    said = f": {describe(rows)}" if describe else ""
                    bar.console.print(f"{task.name} ({seconds:.0f} s){said}")
                else:
                    failed += 1
                    bar.console.print(f"{task.name}: failed twice: {clip(message, 300)}")
                bar.update(line, advance=1, failed=failed)
        except KeyboardInterrupt:
            backend.cancel()
            raise
    return SweepReport(
        tasks=len(tasks),
        skipped=len(tasks) - len(todo),
        ran=len(todo),
        failed=results.failures(),
        rows=results.rows(),
        seconds=time.perf_counter() - t0,
        workers=backend.workers,
    )


def _message(error: BaseException) -> str:
    text = str(error).strip()
    return f"{type(error).__name__}: {text}" if text else type(error).__name__
