"""`torobo interact` headless: a drag of a hand as MuJoCo's viewer applies it (its
perturbation turned into `xfrc_applied`) is felt by the stack only through the joint torque
sensors: the excess-torque estimate follows the simulation's ground truth, the hand moves
along the pull, and w^i keys take effect at the next planner step. Under Xvfb, the viewer's
own perturbation reaches the ground truth, and a screenshot is taken."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from torobo.configs import DEFAULT_MODEL
from torobo.controllers.recording.recorder import load_run
from torobo.tools.interaction.interact import W_KEYS, Drag, MetaPriorKeys, interact
from torobo.tools.interaction.metrics import excess_torque
from torobo.tools.interaction.session import SessionSettings
from torobo.tools.view.stream import kinematics_of

pytestmark = pytest.mark.integration

PULL = (0.0, 0.0, 0.5)  # the mouse 50 cm above the right hand
START, LENGTH, DURATION = 2.0, 3.0, 6.0  # drag from 2 s to 5 s of a 6 s run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same headless interaction without and with the drag."""
    base = tmp_path_factory.mktemp("interact")
    settings = SessionSettings(model=str(DEFAULT_MODEL), w=0.01, record="full")
    out = {}
    for name, hooks in (
        ("still", None),
        ("dragged", lambda robot: [Drag(robot, "right_arm/hand", PULL, START, LENGTH)]),
    ):
        out[name] = interact(
            settings, DURATION, base / name, realtime=False, viewer=False, extra_hooks=hooks
        )
    return out


def _window(run, lo, hi):
    t = run.signal("time")
    return (t >= lo) & (t < hi)


def test_the_drag_is_felt_through_the_torque_sensors(runs):
    """While dragged, the true external torque on the planner joints is large and zero
    before; the excess torque estimated from the joint torque sensors alone (as the measures
    take it: 5 Hz low-pass of the 2-norm) follows it."""
    assert runs["dragged"].run.status == "completed"
    run = load_run(runs["dragged"].folder)
    planner = run.meta["planner_joints"]
    truth = np.linalg.norm(run.signal("tau_ext_true", labels=planner), axis=1)
    estimate = excess_torque(run)
    before, during = _window(run, 0.5, START - 0.5), _window(run, START + 0.5, START + LENGTH)
    assert truth[before].max() == 0.0
    assert truth[during].mean() > 1.0  # N m
    assert estimate[before].mean() < 0.2 * truth[during].mean()
    ratio = estimate[during].mean() / truth[during].mean()
    assert 0.7 < ratio < 1.3, ratio


def _hand_height(run, lo, hi):
    kin, t, q = kinematics_of(run), run.signal("time"), run.signal("q")
    rows = np.flatnonzero((t >= lo) & (t < hi))[::50]
    return np.mean([kin.place(q[i])[1][1][-1][2] for i in rows])


def test_the_hand_moves_along_the_pull(runs):
    """During the drag the right hand is higher than without it, and before it is not."""
    still, dragged = load_run(runs["still"].folder), load_run(runs["dragged"].folder)
    before = [_hand_height(r, 0.5, START) for r in (still, dragged)]
    during = [_hand_height(r, START + 0.5, START + LENGTH) for r in (still, dragged)]
    assert abs(before[1] - before[0]) < 0.005  # m
    assert during[1] - during[0] > 0.1  # m, upwards as pulled


def test_the_strip_shows_the_drag(runs):
    """The viewer's strip of excess torque (one value per planner step) rises during the
    drag."""
    steps = np.array(runs["dragged"].strip.rows["excess_torque"])
    assert len(steps) == int(DURATION * 10)
    during = steps[int(START * 10) + 5 : int((START + LENGTH) * 10)].mean()
    assert during > 3 * steps[5 : int(START * 10)].mean()


def test_keys_set_w_at_the_next_planner_step(runs):
    """A key press changes w^i of every layer from the next step; [ and ] halve and double."""
    keys = MetaPriorKeys(runs["still"].strip.keys.planner, 0.01)
    keys.key(ord("3"))
    assert keys.w == 0.01  # not yet: taken by the planner's thread at its next step
    keys.key(ord("]"))
    keys.step(np.zeros(4) + keys.planner.regression.model.cfg.n_joints * 0.0)
    assert keys.w == 2 * W_KEYS[ord("3")]
    assert list(keys.planner.regression.w) == [0.2] * len(keys.planner.regression.w)


VIEWER_SCRIPT = """
import sys, time, numpy as np, mujoco
from PIL import ImageGrab
from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal.mujoco import MujocoRobot
from torobo.tools.interaction.interact import Drag
robot = MujocoRobot(load_robot_config(DEFAULT_ROBOT))
robot.connect()
viewer = robot.open_viewer()
assert viewer is not None, "no viewer"
drag = Drag(robot, "right_arm/hand", (0.0, 0.0, 0.12), 0.0, 1.0)
drag.grab()
with viewer.lock():
    p = viewer.perturb
    p.select, p.localmass = drag.perturb.select, drag.perturb.localmass
    p.localpos[:], p.refselpos[:] = drag.perturb.localpos, drag.perturb.refselpos
    p.active = int(mujoco.mjtPertBit.mjPERT_TRANSLATE)
robot.advance(0.05)
for _ in range(40):  # let the viewer draw a few frames (it is LOADING at first)
    time.sleep(0.05)
    robot.advance(0.02)
right = [i for i, j in enumerate(robot.joint_names) if j.startswith("right_arm")]
print("xfrc", *robot.data.xfrc_applied[drag.body, :3])
print("truth", float(np.linalg.norm(robot.external_torque[right])))
ImageGrab.grab(xdisplay=__import__("os").environ["DISPLAY"]).save(sys.argv[1])
sys.stdout.flush()
__import__("os")._exit(0)  # the viewer's threads do not survive interpreter teardown
"""


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="no xvfb-run: no display to make")
def test_the_viewers_own_perturbation_is_felt_under_xvfb(tmp_path):
    """The passive viewer turns its perturbation into `xfrc_applied` at its sync, and the
    backend's ground truth includes it; a screenshot of the viewer is taken."""
    shot = tmp_path / "viewer.png"
    out = subprocess.run(
        [
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1024x768x24",
            sys.executable,
            "-c",
            VIEWER_SCRIPT,
            str(shot),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MUJOCO_GL": "glfw"},
    )
    assert out.returncode == 0, out.stderr[-2000:]
    lines = dict(line.split(" ", 1) for line in out.stdout.splitlines() if " " in line)
    force = np.array(lines["xfrc"].split(), dtype=float)
    assert force[2] > 1.0  # N, upwards
    assert float(lines["truth"]) > 0.1  # N m on the right arm
    image = np.asarray(__import__("PIL.Image", fromlist=["Image"]).open(shot))
    assert image.std() > 5  # a drawn scene, not a blank screen
    assert Path(shot).stat().st_size > 10_000


def test_interact_refuses_to_start_without_a_display(monkeypatch, capsys):
    from torobo.tools.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["interact"]) == 2
    assert "torobo interact needs a display for MuJoCo's viewer" in capsys.readouterr().err
