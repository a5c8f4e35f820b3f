"""The events of a guided transition: onsets of a rise above the cycle before the guidance,
and the guided cycles until the prediction reached the induced pattern."""

from __future__ import annotations

import numpy as np

from torobo.tools.interaction.events import follow_cycles, onset


def test_onset_is_the_first_sustained_rise_above_the_baseline():
    """A signal at 1 +- 0.01 that rises by 0.5 at step 37 (guidance from step 30): onset 7;
    a one-step blip before is ignored; a rise smaller than the floor is no onset."""
    rng = np.random.default_rng(0)
    signal = 1.0 + 0.01 * rng.standard_normal(100)
    signal[33] += 0.5  # a blip of one step
    signal[37:] += 0.5
    assert onset(signal, 30, 100, 20, floor=0.1) == 7
    assert onset(signal, 30, 100, 20, floor=0.6) is None


def test_follow_cycles_counts_cycles_until_the_prediction_is_closer_to_the_target():
    """Predictions that stay on the source pattern for two guided cycles and then play the
    target: the third cycle is the first closer to the target; never is None."""
    cycle = 20
    t = np.arange(cycle) / cycle
    source = np.stack([np.sin(2 * np.pi * t), np.zeros(cycle)], axis=1)
    target = np.stack([np.zeros(cycle), np.sin(2 * np.pi * t)], axis=1)
    start = 40
    prediction = np.tile(source, (8, 1))
    # prediction row k is for step k + 1: the target from the third guided cycle on
    third = start + 2 * cycle
    prediction[third - 1 :] = np.tile(target, (8, 1))[: len(prediction) - third + 1]
    assert follow_cycles(prediction, source, target, start, start + 5 * cycle) == 3
    stay = np.tile(source, (8, 1))
    assert follow_cycles(stay, source, target, start, start + 5 * cycle) is None
