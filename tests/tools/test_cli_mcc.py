"""The commands on the master-controller robot, with the virtual master controllers in
another process (`torobo device`) on loopback UDP: `torobo run` records what the direct
MuJoCo run records, with the compliance on the host and on the controllers; `torobo probe`
reads the controllers without moving them; `torobo check` lists what is unverified."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.mcc_tools import MCC_ROBOT
from tests.ports import free_ports
from torobo.configs import DEFAULT_ROBOT, ROBOTS_DIR
from torobo.controllers.recording.recorder import load_run
from torobo.tools.cli import main

pytestmark = pytest.mark.integration

POSITION_TOLERANCE = 2e-4  # rad
TORQUE_TOLERANCE = 0.05  # N m


def _on_free_ports(tmp_path, **section) -> Path:
    """The bundled master-controller robot on free loopback ports, `backend.
    master_controller` settings changed; its YAML's path."""
    raw = yaml.safe_load(MCC_ROBOT.read_text())
    raw["model"] = str(ROBOTS_DIR / "torobo.xml")
    mc = raw["backend"]["master_controller"]
    mc.update(section)
    for c, port in zip(mc["controllers"], free_ports(3), strict=True):
        c["port"] = port
    path = tmp_path / "mcc.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


@pytest.fixture
def controllers(tmp_path):
    """The bundled master-controller robot on free loopback ports, its virtual controllers
    in another process; yields the YAML's path."""
    path = _on_free_ports(tmp_path)
    device = subprocess.Popen(
        [sys.executable, "-m", "torobo.tools", "device", str(path), "--duration", "120"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    banner = device.stdout.readline()
    assert banner.startswith("virtual master controllers:"), banner
    yield path
    device.terminate()
    device.wait(10)


def _trajectory(tmp_path) -> Path:
    home = np.array([0.3, 1.2, 0.3, 1.2])
    steps = np.arange(20)[:, None]
    path = tmp_path / "trajectory.npy"
    np.save(path, home + 0.25 * np.sin(2 * np.pi * steps / 20 + np.arange(4)))
    return path


def _torobo_run(config, trajectory, out, *settings) -> object:
    sets = [a for s in settings for a in ("--set", s)]
    argv = ["run", str(config), "--planner", "replay", str(trajectory)]
    assert main([*argv[:2], "--duration", "2", "--out", str(out), "--quiet", *sets, *argv[2:]]) == 0
    return load_run(out)


@pytest.mark.parametrize("compliance", ["host", "device"])
def test_torobo_run_through_controllers_in_another_process(tmp_path, controllers, compliance):
    """`torobo run torobo_mcc.yaml --planner replay FILE` against `torobo device` tracks the
    direct MuJoCo run: angles within 2e-4 rad, excess torques within 0.05 N m."""
    trajectory = _trajectory(tmp_path)
    settings = (
        ["backend.master_controller.compliance=device", "controller.command=position"]
        if compliance == "device"
        else []
    )
    over = _torobo_run(controllers, trajectory, tmp_path / "mcc", *settings)
    direct = _torobo_run(DEFAULT_ROBOT, trajectory, tmp_path / "direct")
    q, q_direct = over.signal("q"), direct.signal("q")
    assert q.shape == q_direct.shape == (2000, 20)
    assert np.abs(q - q_direct).max() <= POSITION_TOLERANCE
    assert np.abs(over.signal("tau_ext") - direct.signal("tau_ext")).max() <= TORQUE_TOLERANCE


def test_torobo_probe_reads_the_controllers(controllers, capsys):
    """`torobo probe` reports every controller's packet sizes, the CRC and each joint,
    servo-off as it found them, and the unverified details; it moves nothing."""
    assert main(["probe", str(controllers), "--packets", "3"]) == 0
    out = capsys.readouterr().out
    assert "left_arm (udp 127.0.0.1:" in out
    assert "received 3 packets of 577 bytes (as expected)" in out
    assert "received 3 packets of 498 bytes (as expected)" in out
    assert out.count("CRC CRC-16/CCITT-FALSE: ok") == 3
    assert out.count(" servo_off position ") == 20
    assert "still unverified" in out
    assert "control mode codes:" in out


def test_torobo_probe_names_a_controller_that_does_not_answer(tmp_path, capsys):
    """Nothing on the ports: probe says so per controller (loopback answers UDP to a closed
    port with "connection refused") and exits 1, without hanging (the 30 s only bound a hang:
    a busy machine may take seconds)."""
    path = _on_free_ports(tmp_path)
    started = time.perf_counter()
    assert main(["probe", str(path), "--packets", "1", "--timeout", "0.1"]) == 1
    assert time.perf_counter() - started < 30
    out = capsys.readouterr().out
    assert out.count("  no answer: ") == 3
    assert out.count("receive failed: [Errno 111] Connection refused") == 3


def test_torobo_check_lists_what_is_unverified(capsys):
    """`torobo check torobo_mcc.yaml` lists the controllers and every unverified detail."""
    assert main(["check", str(MCC_ROBOT)]) == 0
    out = capsys.readouterr().out
    assert "backend  master_controller (udp, compliance host, lockstep, device external)" in out
    assert "controller left_arm (udp 127.0.0.1:50000): 7 joints" in out
    assert "unverified (check with `torobo probe`, docs/hardware.md):" in out
    for item in ("byte order", "CRC", "control mode codes", "timestamp unit", "error bits"):
        assert f"    {item}: " in out


def test_torobo_device_refuses_controllers_meant_for_the_host_process(tmp_path, capsys):
    """`device: virtual` starts the controllers inside the host: `torobo device` says to use
    `external` for a host in another process."""
    path = _on_free_ports(tmp_path, device="virtual")
    assert main(["device", str(path)]) == 2
    assert "for a host in another process set `external`" in capsys.readouterr().err


def test_torobo_device_refuses_a_serial_path_that_is_not_its_own(tmp_path, capsys):
    """`torobo device` on serial links, the second controller's `device:` a user's file: one
    line naming the path, exit 2; the file is kept and the first controller's link, already
    made, is removed again."""
    raw = yaml.safe_load(MCC_ROBOT.read_text())
    raw["model"] = str(ROBOTS_DIR / "torobo.xml")
    mc = raw["backend"]["master_controller"]
    mc["transport"] = "serial"
    for c in mc["controllers"]:
        c["device"] = str(tmp_path / f"tty-{c['name']}")
    theirs = tmp_path / "tty-right_arm"
    theirs.write_text("not a terminal")
    path = tmp_path / "mcc.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    assert main(["device", str(path), "--duration", "0.1"]) == 2
    out, err = capsys.readouterr()
    assert err == (
        f"error: cannot serve right_arm (serial {theirs} at 3000000 baud): {theirs} exists and "
        "is not a pseudo-terminal link a device made; the virtual controller does not replace "
        "it: give its `device:` a free path\n"
    )
    assert "Traceback" not in out
    assert theirs.read_text() == "not a terminal"
    assert not os.path.lexists(tmp_path / "tty-left_arm")
