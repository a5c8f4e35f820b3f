"""The experimenter's release rule (tools/interaction/induction.py), on the hand forces of
guided cycles alone: a fake experimenter, no physics."""

from __future__ import annotations

import pytest

from torobo.pvrnn.spec import paper_spec
from torobo.tools.interaction.induction import Attempt, Inducer
from torobo.tools.interaction.schedule import Schedule


class _Hands:
    """What the release rule touches of the experimenter: it lets go."""

    def __init__(self) -> None:
        self.let_go = 0

    def follow(self) -> None:
        self.let_go += 1


def _release(cycle_forces: list[float], release_cycles: int) -> tuple[Attempt, int]:
    """The attempt after its guided cycles, each of one mean hand force [N], step by step,
    and how often the hands let go."""
    spec = paper_spec()
    L = spec.cycle_length
    hands = _Hands()
    inducer = Inducer(
        hands,
        spec,
        "trained",
        Schedule(),
        planner_every=100,
        control_period=0.001,
        release_force=4.0,
        release_cycles=release_cycles,
    )
    attempt = Attempt(index=0, start=0, guide_start=0)
    inducer._current = attempt
    inducer._step_force.append(0.0)  # planner step 0, where the guidance begins
    for k, force in enumerate((f for f in cycle_forces for _ in range(L)), start=1):
        inducer._step_force.append(force)  # the mean hand force of planner step k
        inducer._maybe_release(k)
        if inducer._current is None:
            break
    return attempt, hands.let_go


@pytest.mark.parametrize(
    ("forces", "cycles", "release", "because"),
    [
        ([9.0, 3.0, 9.0, 9.0, 9.0], 1, 40, "followed"),  # the first light cycle
        ([9.0, 3.0, 9.0, 9.0, 9.0], 2, 99, "time"),  # one light cycle is not enough
        ([9.0, 3.0, 3.0, 9.0, 9.0], 2, 60, "followed"),
        ([3.0, 9.0, 3.0, 9.0, 3.0], 2, 99, "time"),  # never two in a row
    ],
)
def test_the_experimenter_lets_go_after_the_light_cycles_in_a_row(forces, cycles, release, because):
    """With release_cycles n the experimenter keeps guiding until n guided cycles in a row
    each took less than the release force (it lets go at the end of the last of them), or
    until the attempt's 100 steps are over."""
    attempt, let_go = _release(forces, cycles)
    assert (attempt.release, attempt.released_because) == (release, because)
    assert let_go == 1
