"""`torobo sweep` on a local Ray of two workers: 4 sessions give the table of the same sweep
run one by one in this process, and (slow) 4 or 12 sessions interrupted with Ctrl-C and
resumed give it too; trainings give the serial run's losses (slow). Every socket of the command's
processes (the driver, Ray's GCS server, raylet, agents and workers, C++ and Python alike) is
watched while it runs: each must be bound and connected on loopback only, never on this
machine's network address."""

from __future__ import annotations

import csv
import ipaddress
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
import pytest
import yaml

from tests.ports import free_ports
from torobo.configs import DEFAULT_MODEL
from torobo.tools.cli import main
from torobo.tools.sweep.cluster import LOOPBACK_ENV, ray_installed
from torobo.tools.sweep.results import JOURNAL

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(not ray_installed(), reason="Ray is the `sweep` extra"),
]

TINY = {"first": 20, "every": 31, "duration": 30, "steps": 50}
GRID = {
    "models": [str(DEFAULT_MODEL)],
    "w": [0.01, 0.1],
    "condition": ["trained", "untrained"],
    **TINY,
}  # 4 sessions of one attempt each per seed


def own_addresses() -> set[str]:
    """This machine's addresses other than loopback (those of its network interfaces)."""
    out = set()
    for addrs in psutil.net_if_addrs().values():
        for a in addrs:
            if a.family in (2, 10):  # AF_INET, AF_INET6
                ip = ipaddress.ip_address(a.address.split("%")[0])
                if not ip.is_loopback:
                    out.add(str(ip))
    return out


def loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address.split("%")[0])
    mapped = getattr(ip, "ipv4_mapped", None)
    return (mapped or ip).is_loopback


class Watched:
    """`torobo sweep ARGS` in a child process, its sockets and those of every process it
    starts sampled over and over until it ends."""

    def __init__(self, args: list[str]) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "torobo.tools", "sweep", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.sockets: set[tuple[str, str, str]] = set()  # process name, status, address
        self.pids: set[int] = set()
        self.niceness: dict[str, set[int]] = {}  # process name: its nice values seen

    def sample(self) -> None:
        try:
            root = psutil.Process(self.proc.pid)
            procs = [root, *root.children(recursive=True)]
        except psutil.NoSuchProcess:
            return
        for p in procs:
            try:
                name = p.name()
                for c in p.net_connections(kind="inet"):
                    for addr in (c.laddr, c.raddr):
                        if addr:
                            self.sockets.add((name, c.status, addr.ip))
                self.pids.add(p.pid)
                self.niceness.setdefault(name, set()).add(p.nice())
            except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
                continue

    def run(self, until=lambda: False, timeout: float = 1200.0) -> tuple[int, str]:
        """Sample (in a thread) until the process ends; Ctrl-C it as soon as `until()`. Its
        exit code and output. `timeout` only bounds a hang: beside five CPU-bound processes
        on two cores, starting Ray and its four sessions took more than 400 s."""
        sampler = threading.Thread(target=self._sample_until_done, daemon=True)
        sampler.start()
        t0 = time.monotonic()
        interrupted = False
        while self.proc.poll() is None:
            assert time.monotonic() - t0 < timeout, "the sweep did not end in time"
            if not interrupted and until():
                self.proc.send_signal(signal.SIGINT)
                interrupted = True
            time.sleep(0.05)
        sampler.join()
        return self.proc.returncode, self.proc.stdout.read()

    def _sample_until_done(self) -> None:
        while self.proc.poll() is None:
            self.sample()
            time.sleep(0.1)

    def check_loopback(self, servers: bool = True) -> None:
        """Every address of every socket seen is loopback, none this machine's own; and
        (`servers`) Ray's servers were seen listening (so that the check saw them)."""
        mine = own_addresses()
        outside = {s for s in self.sockets if not loopback(s[2]) or s[2] in mine}
        assert not outside, f"sockets past loopback: {sorted(outside)}"
        assert self.sockets, "no socket seen"
        if servers:
            listening = {name for name, status, _ in self.sockets if status == "LISTEN"}
            assert {"gcs_server", "raylet"} <= listening, listening

    def check_gone(self) -> None:
        """No process the sweep started outlives it (Ray is shut down)."""
        deadline = time.monotonic() + 60  # Ray's shutdown is slow on a loaded machine
        while any(psutil.pid_exists(p) for p in self.pids) and time.monotonic() < deadline:
            time.sleep(0.2)
        alive = []
        for p in self.pids:
            try:
                if psutil.Process(p).status() != psutil.STATUS_ZOMBIE:
                    alive.append(p)
            except psutil.NoSuchProcess:
                continue
        assert not alive, f"left running: {alive}"


def journal_lines(out: Path) -> int:
    path = out / JOURNAL
    return len(path.read_text().splitlines()) if path.is_file() else 0


@pytest.mark.timeout(1800)  # the serial sweep and the Ray one, on a loaded machine
def test_sessions_on_two_ray_workers_give_the_serial_table(tmp_path):
    """4 sessions on a local Ray of 2 workers: the attempts table of the same sweep run one
    by one here; every socket on loopback; nothing left running. (Interrupting and resuming
    on Ray is in the slow set: when the Ctrl-C lands depends on the machine's load; the
    resume itself is tested in process, tests/tools/test_sweep.py.)"""
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"sessions": GRID}))
    serial, parallel = tmp_path / "serial", tmp_path / "ray"
    assert main(["sweep", str(sweep), "--serial", "--out", str(serial)]) == 0
    run = Watched([str(sweep), "--workers", "2", "--out", str(parallel)])
    code, text = run.run()
    assert code == 0, text
    assert "4 run now, 0 done before, 0 failed" in text
    assert "on 2 workers" in text
    run.check_loopback()
    run.check_gone()
    # the sweep's own priority (that of this test's process), not Ray's default of 15 more
    assert run.niceness.get("ray::run_task") == {os.nice(0)}, run.niceness
    assert (parallel / "attempts.csv").read_bytes() == (serial / "attempts.csv").read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize("seeds", [1, 3])
def test_sessions_on_two_ray_workers_interrupted_and_resumed_give_the_serial_table(tmp_path, seeds):
    """4 sessions (12 in the slow run: 3 seeds) on a local Ray of 2 workers, Ctrl-C after a
    third of them finished, resumed: the same attempts table (CSV and Parquet) as the sweep
    run one by one here; every socket on loopback; nothing left running after either run."""
    n = 4 * seeds
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"sessions": {**GRID, "seed": list(range(seeds))}}))
    serial, parallel = tmp_path / "serial", tmp_path / "ray"
    assert main(["sweep", str(sweep), "--serial", "--out", str(serial)]) == 0

    args = [str(sweep), "--workers", "2", "--out", str(parallel)]
    first = Watched(args)
    code, text = first.run(until=lambda: journal_lines(parallel) >= n // 3)
    assert code == 130, text
    done = journal_lines(parallel)
    assert n // 3 <= done < n, text
    first.check_loopback()
    first.check_gone()

    second = Watched(args)
    code, text = second.run()
    assert code == 0, text
    assert f"{n - done} run now, {done} done before, 0 failed" in text
    assert "on 2 workers" in text
    second.check_loopback()
    second.check_gone()

    assert (parallel / "attempts.csv").read_bytes() == (serial / "attempts.csv").read_bytes()
    with (serial / "attempts.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == n
    pq = pytest.importorskip("pyarrow.parquet")
    assert pq.read_table(parallel / "attempts.parquet").equals(
        pq.read_table(serial / "attempts.parquet")
    )


@pytest.mark.slow
def test_trainings_on_ray_give_the_serial_losses(tmp_path):
    """Two tiny training runs as Ray tasks end at the losses of the same runs trained one by
    one here (their wall times differ, nothing else)."""
    data = tmp_path / "d.npz"
    assert main(["dataset", "--sequences", "2", "--cycles", "4", "--out", str(data)]) == 0
    sweep = tmp_path / "train.yaml"
    grid = {"data": str(data), "layers": "8:2:2,4:1:4", "lr": 0.01, "seed": [1, 2], "epochs": 3}
    sweep.write_text(yaml.safe_dump({"trainings": grid}))
    assert main(["sweep", str(sweep), "--serial", "--out", str(tmp_path / "serial")]) == 0
    run = Watched([str(sweep), "--workers", "2", "--out", str(tmp_path / "ray")])
    code, text = run.run()
    assert code == 0, text
    run.check_loopback()

    def table(out: str) -> list[dict]:
        with (tmp_path / out / "trainings.csv").open() as fh:
            timed = ("wall_seconds", "epoch_seconds_median")
            return [{k: v for k, v in r.items() if k not in timed} for r in csv.DictReader(fh)]

    assert table("ray") == table("serial")
    assert [r["epoch"] for r in table("ray")] == ["3", "3"]


@pytest.mark.slow
def test_sessions_on_a_cluster_joined_at_its_address_give_the_serial_table(tmp_path):
    """A cluster started as docs/sweep.md says (`ray start --head`, here on 127.0.0.1 with
    two CPUs) and joined with `--address`: the attempts table of the serial run; every socket
    on loopback. Ray's daemons inherit the starter's output, so it goes to a file (a pipe
    would stay open after `ray start` returns); `ray start` runs in a session of its own, so
    the cluster's processes are found by their session and stopped (`ray stop` would stop
    every Ray of this machine; Ray's daemons rename themselves and overwrite their
    environment, so neither tells them apart)."""
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"sessions": GRID}))
    serial = tmp_path / "serial"
    assert main(["sweep", str(sweep), "--serial", "--out", str(serial)]) == 0
    (port,) = free_ports(1, socket.SOCK_STREAM)
    temp = tempfile.mkdtemp(prefix="ray-")  # short: Ray's socket paths must fit 107 bytes
    env = {**os.environ, **LOOPBACK_ENV}
    ray_bin = Path(sys.executable).parent / "ray"
    log = (tmp_path / "ray-start.log").open("w")
    start = [str(ray_bin), "start", "--head", "--node-ip-address", "127.0.0.1"]
    start += ["--port", str(port), "--num-cpus", "2", "--include-dashboard", "false"]
    start += ["--disable-usage-stats", "--temp-dir", temp]
    starter = subprocess.Popen(start, env=env, stdout=log, stderr=log, start_new_session=True)
    try:
        assert starter.wait(timeout=120) == 0, (tmp_path / "ray-start.log").read_text()
        run = Watched([str(sweep), "--address", f"127.0.0.1:{port}", "--out", str(tmp_path / "c")])
        code, text = run.run(timeout=200)
        assert code == 0, text
        assert "4 run now, 0 done before, 0 failed" in text
        assert "on 2 workers" in text  # the cluster's CPUs
        run.check_loopback(servers=False)  # the cluster's servers are not the command's
    finally:
        _stop_session(starter.pid)
        shutil.rmtree(temp, ignore_errors=True)
    attempts = (tmp_path / "c" / "attempts.csv").read_bytes()
    assert attempts == (serial / "attempts.csv").read_bytes()


def _stop_session(sid: int) -> None:
    """Kill every process of session `sid`."""
    procs = []
    for p in psutil.process_iter():
        try:
            if os.getsid(p.pid) == sid:
                p.kill()
                procs.append(p)
        except (psutil.NoSuchProcess, ProcessLookupError, PermissionError):
            continue
    psutil.wait_procs(procs, timeout=30)


def test_no_address_of_this_machine_is_loopback():
    """The check's own premise: this machine's network addresses are not taken for
    loopback (else the Ray tests above could not see a socket on them)."""
    assert all(not loopback(a) for a in own_addresses())
    assert loopback("::ffff:127.0.0.1")
    assert loopback("::1")
    assert not loopback("0.0.0.0")
    assert os.environ.get("TOROBO_LOOPBACK_ONLY") == "1"  # Ray's Python workers inherit it


@pytest.mark.slow
def test_bench_sweep_writes_its_json(tmp_path, capsys):
    """`torobo bench sweep` on 4 short sessions, one run each way: both wall times, the same
    table."""
    out = tmp_path / "bench.json"
    args = ["bench", "sweep", "--seeds", "1", "--steps", "50", "--repeats", "1", "--workers", "2"]
    assert main([*args, "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["sessions"] == 4
    assert result["ray_workers"] == 2
    assert result["same_table"]
    assert result["serial_over_ray"] > 0
