"""The resonance damping: its band-pass (unit gain at the centre, falling on either side) and
the damping torque it gives the planner joints; bad settings refused with the reason."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import freqz

from torobo.controllers.errors import ControlSettingError
from torobo.controllers.law.resonance import ResonanceDamper, band_pass

DT = 1e-3


def test_band_pass_has_unit_gain_at_its_centre_and_falls_off():
    """|H| = 1 at the centre frequency, about Q f / f0 an octave-decade below (-20 dB per
    decade), and 0 at DC: a constant velocity is not damped at all."""
    b, a = band_pass(12.0, 1.0, DT)
    _, response = freqz(b, a, worN=[0.0, 0.5, 1.2, 12.0, 120.0], fs=1 / DT)
    gain = np.abs(response)
    assert gain[0] == pytest.approx(0.0, abs=1e-12)
    assert gain[3] == pytest.approx(1.0, abs=1e-9)
    assert gain[1] == pytest.approx(0.5 / 12.0, rel=0.05)
    assert gain[2] == pytest.approx(0.1, rel=0.05)
    assert gain[4] < 0.12


def test_resonance_damper_damps_the_band_on_the_planner_joints_only():
    """A velocity oscillating at the centre frequency meets -g v once the filter settled; the
    other joints get no torque; a slow 0.5 Hz motion is damped 24 times less."""
    damper = ResonanceDamper(np.array([10.0, 4.0]), 12.0, 1.0, DT, np.array([1, 3]), 4)
    t = np.arange(2000) * DT
    torques = []
    for tk in t:
        dq = np.array([0.0, np.sin(2 * np.pi * 12 * tk), 0.0, np.sin(2 * np.pi * 0.5 * tk)])
        torques.append(damper.torque(dq))
    torques = np.array(torques)[1000:]
    assert np.abs(torques[:, [0, 2]]).max() == 0.0
    assert np.abs(torques[:, 1]).max() == pytest.approx(10.0, rel=0.02)
    assert np.abs(torques[:, 3]).max() == pytest.approx(4.0 * 0.5 / 12.0, rel=0.1)


@pytest.mark.parametrize(
    ("frequency", "q", "message"),
    [
        (500.0, 1.0, r"resonance frequency 500 Hz must lie between 0 and half the control rate"),
        (12.0, 0.0, r"resonance quality factor must be > 0, got 0"),
    ],
)
def test_band_pass_refuses_impossible_settings(frequency, q, message):
    with pytest.raises(ControlSettingError, match=message):
        band_pass(frequency, q, DT)


def test_resonance_damper_refuses_negative_gains():
    with pytest.raises(ControlSettingError, match=r"resonance damping must be finite and >= 0"):
        ResonanceDamper(np.array([-1.0]), 12.0, 1.0, DT, np.array([0]), 1)
