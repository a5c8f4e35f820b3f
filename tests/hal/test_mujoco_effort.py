"""The person-like experimenter's effort (Eq. Effort): the grip stiffens while the robot lags,
after the reaction delay and up to its bound; it relaxes without lag, faster when the hands
shake; a resisting robot meets a growing force where a constant grip would stay; bad settings
are refused with the reason."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal import Command
from torobo.hal.config import SensorConfig
from torobo.hal.errors import ExperimenterError
from torobo.hal.mujoco import Cocontraction, Effort, Experimenter, HandImpedance, MujocoRobot

DT = 1e-3
K0 = np.array([300.0, 300.0])
STILL = np.zeros((2, 3))


def _run(state: Cocontraction, lag, seconds: float, velocity=STILL) -> None:
    for _ in range(round(seconds / DT)):
        state.advance(np.asarray(lag, dtype=float), velocity)


def test_the_grip_stiffens_after_the_reaction_delay_and_up_to_its_bound():
    """A lag of 5 cm: nothing for the reaction delay (0.15 s), then K grows at first by
    rate x lag = 300 N/m per s, and never beyond ratio x K0 however long it lasts."""
    state = Cocontraction(Effort(), K0, DT)
    _run(state, [0.05, 0.05], 0.149)
    np.testing.assert_array_equal(state.stiffness, K0)
    _run(state, [0.05, 0.05], 0.2)
    assert state.stiffness[0] == pytest.approx(300.0 + 300.0 * 0.2, rel=0.05)
    _run(state, [1.0, 1.0], 10.0)
    np.testing.assert_allclose(state.stiffness, 4.0 * K0)


def test_the_grip_relaxes_without_lag_and_faster_when_the_hands_shake():
    """From the bound, a second without lag (of which the first reaction delay still sees the
    lag) loses all but e^-(1 - 0.15) of the extra stiffness; a hand shaking at 7 Hz loses
    nearly all of it in the same time, the other hand not."""
    state = Cocontraction(Effort(), K0, DT)
    _run(state, [1.0, 1.0], 10.0)
    extra = state.stiffness - K0
    shaking = []
    for k in range(round(1.0 / DT)):
        v = np.zeros((2, 3))
        v[0, 2] = 0.1 * np.sin(2 * np.pi * 7.0 * k * DT)  # the left hand shakes
        state.advance(np.zeros(2), v)
        shaking.append(state.shaking()[0])
    assert np.mean(shaking[300:]) > 0.99
    left, right = state.stiffness - K0
    assert right == pytest.approx(extra[1] * np.exp(-0.85), rel=0.02)
    assert left < extra[0] * np.exp(-5.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"delay": -0.1}, r"delay must be a finite number >= 0, got -0.1"),
        ({"relax": 0.0}, r"relax must be a finite number > 0, got 0.0"),
        ({"ratio": 0.5}, r"ratio must be a finite number >= 1, got 0.5"),
        ({"rate": float("nan")}, r"rate must be a finite number >= 0, got nan"),
        ({"oscillation_share": 1.5}, r"oscillation_share must be below 1, got 1.5"),
    ],
)
def test_bad_effort_settings_are_refused(kwargs, message):
    with pytest.raises(ExperimenterError, match=message):
        Effort(**kwargs)


def test_a_person_pushes_harder_when_the_robot_lags():
    """Guiding a robot that holds its posture stiffly (the config's PD) 8 cm away: the
    constant grip's force stays where the spring puts it; the person's grows by more than a
    third within 3 s, its stiffness by more than half."""
    config = load_robot_config(DEFAULT_ROBOT).model_copy(update={"sensors": SensorConfig()})
    home = config.joint_array("home")
    kp = np.array([j.pid.kp for j in config.joints.values()])
    kd = np.array([j.pid.kd for j in config.joints.values()])
    forces = {}
    for name, effort in (("constant", None), ("person", Effort())):
        robot = MujocoRobot(config)
        robot.connect()
        robot.activate()
        experimenter = Experimenter(robot, HandImpedance(force_limit=200.0), effort=effort)
        hands = experimenter.kinematics.path(home[config.planner_indices][None])
        experimenter.guide(hands + np.array([0.0, 0.0, 0.08]))
        history = []
        for _ in range(3500):
            state = robot.read()
            robot.write(Command.torque(kp * (home - state.position) - kd * state.velocity))
            history.append(np.linalg.norm(experimenter.forces, axis=1).mean())
        forces[name] = (history[500], history[-1], experimenter.stiffness)
        robot.close()
    constant, person = forces["constant"], forces["person"]
    assert constant[1] == pytest.approx(constant[0], rel=0.05)
    assert person[1] > 1.33 * person[0]
    assert person[1] > 1.33 * constant[1]
    assert np.all(person[2] > 1.5 * 300.0)
