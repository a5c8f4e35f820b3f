"""Host and virtual Torobo in separate processes over udp_loopback (127.0.0.1 only), paced to
the wall clock: when the host process dies, the device's watchdog holds the arm (latched), and
the next host is told why.

Load-proof: what the test waits for (the host moving, the nodes holding, device time passing)
it waits for as events, with bounds that only catch a hang; a host starved past the watchdog
while it still ran (a loaded machine) meets the same hold before it is killed, and the test
then asks only what holds either way."""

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

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]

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
for tick in range(10**9):
    robot.read()
    if robot.fault is not None:
        print("fault", robot.fault.reason, flush=True)
        break
    robot.write(Command.position(home))
    if tick == 200:
        print("moving", flush=True)
    time.sleep(0.001)
sys.stdin.read()  # until killed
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
        status_timeout=0.05,  # the schema's bound; a busy machine: 50 late in a row pass
        max_missed_status=50,
        watchdog_timeout=0.05,
        connect_timeout=10.0,
    )
    (tmp_path / "torobo.xml").write_text((ROBOTS_DIR / "torobo.xml").read_text())
    path = tmp_path / "loopback.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def _wait_for(proc: subprocess.Popen, words: tuple[str, ...], timeout: float) -> str:
    """The first line of `proc` that starts with one of `words`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith(words):
            return line
        if proc.poll() is not None:
            break
    raise AssertionError(f"no {words} from {proc.args}: {proc.stdout.read()} {proc.stderr.read()}")


def _heartbeats(sniffer: BusSniffer) -> dict[int, tuple[NodeState, ErrorCode]]:
    """Every node's last heartbeat so far: (state, error) by node id."""
    return {
        s.frame.node: (s.frame.state, s.frame.error)
        for s in sniffer.frames()
        if isinstance(s.frame, Heartbeat)
    }


def test_killed_host_leaves_the_arm_held_by_the_watchdog(tmp_path):
    """A host process holding position is killed: every node holds (heartbeats say
    watchdog), the arm stays where it was while device time goes on, and a new host starts in
    FAULT with the watchdog as the reason."""
    path = _loopback_config(tmp_path)
    config = load_robot_config(path)
    run = {"cwd": ROOT, "stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    device = subprocess.Popen([sys.executable, "-m", "torobo.tools", "device", str(path)], **run)
    host = None
    try:
        _wait_for(device, ("virtual Torobo:",), 60)
        host = subprocess.Popen(
            [sys.executable, "-c", HOST, str(path)], stdin=subprocess.PIPE, **run
        )
        line = _wait_for(host, ("moving", "fault"), 60)
        starved = line.startswith("fault")  # the watchdog fired while the host still ran
        if starved:
            assert "its watchdog fired" in line
        host.kill()
        host.wait(10)

        sniffer = BusSniffer(config)  # passive: only heartbeats flow now
        nodes = set(config.backend.can.node_ids.values())
        held = {(NodeState.HOLD, ErrorCode.WATCHDOG)}
        if starved:  # the starved host asked the nodes the watchdog had not reached to hold
            held.add((NodeState.HOLD, ErrorCode.HOST_HOLD))
        waited = time.monotonic()
        while set(beats := _heartbeats(sniffer)) != nodes or not set(beats.values()) <= held:
            assert time.monotonic() - waited < 30, f"the nodes do not hold: {beats}"
        sniffer.close()
        assert ErrorCode.WATCHDOG in {error for _, error in beats.values()}

        observer = CanRobot(config)
        observer.connect()
        assert observer.state is LifecycleState.FAULT
        assert "holds from before (and 19 more joints)" in observer.fault.reason
        if not starved:
            assert "its watchdog fired" in observer.fault.reason
        first = observer.read()
        waited = time.monotonic()
        while (later := observer.read()).time - first.time < 1.0:  # the device keeps time
            assert time.monotonic() - waited < 30, "the device's time stopped"
            time.sleep(0.05)
        assert np.abs(later.position - first.position).max() < 0.01  # and holds the arm
        np.testing.assert_allclose(later.position, config.joint_array("home"), atol=0.1)
        observer.close()
    finally:
        if host is not None and host.poll() is None:
            host.kill()
        device.terminate()
        out, _ = device.communicate(timeout=20)
    assert "virtual Torobo stopped" in out
