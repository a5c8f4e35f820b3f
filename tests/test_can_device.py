"""Host and virtual Torobo in separate processes over udp_loopback (127.0.0.1 only), paced to
the wall clock: when the host process dies, the device's watchdog holds the arm (latched), and
the next host is told why."""

from __future__ import annotations

import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.can_bench_tools import BusSniffer, can_robot_yaml
from torobo.config import load_robot_config
from torobo.configs import ROBOTS_DIR
from torobo.hal.can import CanRobot
from torobo.hal.can.messages import ErrorCode, Heartbeat, NodeState
from torobo.hal.robot import LifecycleState

ROOT = Path(__file__).resolve().parents[1]

# A host that holds the home posture with position commands until it is killed.
HOST = """
import sys, time
from torobo.hal import Command
from torobo.config import load_robot_config
from torobo.hal.can import CanRobot
config = load_robot_config(sys.argv[1])
robot = CanRobot(config)
robot.connect()
robot.activate()
home = config.joint_array("home")
start = time.perf_counter()
announced = False
while robot.fault is None:
    robot.read()
    robot.write(Command.position(home))
    if not announced and time.perf_counter() - start > 0.5:
        print("moving", flush=True)
        announced = True
    time.sleep(0.001)
print("fault", robot.fault, flush=True)
"""


def _loopback_config(tmp_path: Path) -> Path:
    """The CAN robot on private loopback buses, realtime, external device."""
    raw = can_robot_yaml()
    can = raw["backend"]["can"]
    tag = uuid.uuid4().hex[:8]
    for bus in can["buses"]:
        bus["channel"] = f"{bus['channel']}_{tag}"
    can.update(
        interface="udp_loopback",
        device="external",
        pacing="realtime",
        status_timeout=0.05,  # a shared, busy machine: this test is about the watchdog
        max_missed_status=20,
        watchdog_timeout=0.05,
        connect_timeout=10.0,
    )
    (tmp_path / "torobo.xml").write_text((ROBOTS_DIR / "torobo.xml").read_text())
    path = tmp_path / "loopback.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def _wait_for(proc: subprocess.Popen, word: str, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if word in line:
            return line
        if proc.poll() is not None:
            break
    raise AssertionError(f"no `{word}` from {proc.args}: {proc.stdout.read()} {proc.stderr.read()}")


def test_killed_host_leaves_the_arm_held_by_the_watchdog(tmp_path):
    """A host process holding position is killed: within the watchdog timeout every node
    holds (heartbeats say watchdog), the arm stays where it was, and a new host starts in
    FAULT with the watchdog as the reason."""
    path = _loopback_config(tmp_path)
    config = load_robot_config(path)
    run = {"cwd": ROOT, "stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    device = subprocess.Popen([sys.executable, "-m", "torobo.tools", "device", str(path)], **run)
    host = None
    try:
        _wait_for(device, "virtual Torobo:", 60)
        host = subprocess.Popen([sys.executable, "-c", HOST, str(path)], **run)
        _wait_for(host, "moving", 60)
        host.kill()
        host.wait(10)
        killed = time.monotonic()

        sniffer = BusSniffer(config)  # passive: only heartbeats flow now
        time.sleep(0.35)
        beats = {
            s.frame.node: (s.frame.state, s.frame.error)
            for s in sniffer.frames()
            if isinstance(s.frame, Heartbeat)
        }
        sniffer.close()
        assert time.monotonic() - killed < 2.0
        assert set(beats) == set(config.backend.can.node_ids.values())
        assert set(beats.values()) == {(NodeState.HOLD, ErrorCode.WATCHDOG)}

        observer = CanRobot(config)
        observer.connect()
        assert observer.state is LifecycleState.FAULT
        assert "holds from before (and 19 more joints): its watchdog fired" in observer.fault.reason
        first = observer.read()
        time.sleep(1.0)
        later = observer.read()
        assert later.time - first.time == pytest.approx(1.0, abs=0.3)  # the device kept time
        assert np.abs(later.position - first.position).max() < 0.01  # and held the arm
        np.testing.assert_allclose(later.position, config.joint_array("home"), atol=0.1)
        observer.close()
    finally:
        if host is not None and host.poll() is None:
            host.kill()
        device.terminate()
        out, _ = device.communicate(timeout=20)
    assert "virtual Torobo stopped" in out
