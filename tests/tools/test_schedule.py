"""The experimenter's schedule and transition choice of the paper's experiments."""

from __future__ import annotations

import pytest

from torobo.pvrnn.spec import paper_spec
from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.schedule import Schedule, TransitionChooser, label, transitions


def test_paper_schedule_has_ten_attempts():
    """Attempts every 200 planner steps from step 200 over 2200 steps: ten of them."""
    assert Schedule().starts == list(range(200, 2001, 200))


def test_schedule_rejects_impossible_timing():
    """Attempts that overlap (or leave no step to let go), or that do not fit in the session,
    are refused with the reason."""
    with pytest.raises(InteractionError, match=r"every 100 steps cannot last 100"):
        Schedule(first=100, every=100, duration=100)
    with pytest.raises(InteractionError, match=r"no room for an attempt of 100 steps"):
        Schedule(first=200, every=200, duration=100, steps=250)


def test_transitions_follow_the_pfsm():
    """Trained transitions are the PFSM's (the paper's AB AC BD CD DA), untrained ones their
    reverses (AD DB DC BA CA)."""
    options = transitions(paper_spec())
    assert sorted(label(t) for t in options["trained"]) == ["AB", "AC", "BD", "CD", "DA"]
    assert sorted(label(t) for t in options["untrained"]) == ["AD", "BA", "CA", "DB", "DC"]


def test_transition_choice_takes_turns():
    """From A the trained transitions alternate between B and C; from D the untrained ones
    too; B leads to D (trained) and A (untrained); an unknown condition is refused."""
    options = transitions(paper_spec())
    trained, untrained = (
        TransitionChooser("trained", options),
        TransitionChooser("untrained", options),
    )
    assert [label(trained.next("A")) for _ in range(3)] == ["AB", "AC", "AB"]
    assert label(trained.next("B")) == "BD"
    assert [label(untrained.next("D")) for _ in range(2)] == ["DB", "DC"]
    assert label(untrained.next("B")) == "BA"
    with pytest.raises(InteractionError, match="condition `curious`"):
        TransitionChooser("curious", options)
