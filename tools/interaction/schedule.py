"""The experimenter's schedule of the paper's experiments: which transitions count as trained
or untrained, when attempts start, and which pattern to induce from the robot's current one."""

from __future__ import annotations

from dataclasses import dataclass, field

from torobo.pvrnn.spec import TeachingSpec
from torobo.tools.interaction.errors import InteractionError

CONDITIONS = ("trained", "untrained")


Transition = tuple[str, str]  # (from pattern, to pattern)


def transitions(spec: TeachingSpec) -> dict[str, tuple[Transition, ...]]:
    """The transitions of each condition, as (from, to) pattern pairs.

    Trained: the PFSM's transitions between states (for the paper's: AB, AC, BD, CD, DA).
    Untrained: their reverses, which the teaching data never shows (the paper's AD, DB, DC,
    BA, CA)."""
    states = spec.pfsm.states
    trained = tuple((states[a], states[b]) for a, b, _ in spec.pfsm.edges())
    untrained = tuple((b, a) for a, b in trained if (b, a) not in trained)
    return {"trained": trained, "untrained": untrained}


def label(transition: Transition) -> str:
    """The paper's name of a transition: "AB" for single-letter patterns, else "from->to"."""
    a, b = transition
    return a + b if len(a) == len(b) == 1 else f"{a}->{b}"


@dataclass(frozen=True)
class Schedule:
    """When the experimenter attempts transitions, in planner steps (0.1 s each on Torobo).

    Args:
        first: step of the first attempt (paper: 200).
        every: steps between attempt starts (paper: 200).
        duration: longest attempt, and the transition period averaged over (paper: 100).
        steps: length of the session (paper: 2200, so ten attempts).
    """

    first: int = 200
    every: int = 200
    duration: int = 100
    steps: int = 2200

    def __post_init__(self) -> None:
        if self.duration < 1 or self.first < 0:
            raise InteractionError(
                f"schedule: duration ({self.duration}) must be >= 1 step and first "
                f"({self.first}) >= 0"
            )
        if self.every <= self.duration:
            raise InteractionError(
                f"schedule: attempts every {self.every} steps cannot last {self.duration}: "
                "the experimenter needs at least one step between letting go and the next "
                "attempt (every > duration)"
            )
        if self.first + self.duration > self.steps:
            raise InteractionError(
                f"schedule: a session of {self.steps} steps has no room for an attempt of "
                f"{self.duration} steps from step {self.first}"
            )

    @property
    def starts(self) -> list[int]:
        """Start step of every attempt that fits with its whole duration in the session."""
        return list(range(self.first, self.steps - self.duration + 1, self.every))


@dataclass
class TransitionChooser:
    """Picks the pattern to induce from the robot's current pattern: a transition of the
    condition that starts there, taking turns when several do (A offers B and C as trained
    transitions, D offers B and C as untrained ones).

    Args:
        condition: `trained` or `untrained`.
        options: the transitions of every condition (`transitions(spec)`).
    """

    condition: str
    options: dict[str, tuple[Transition, ...]]
    _turn: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.condition not in CONDITIONS:
            raise InteractionError(
                f"condition `{self.condition}`: use one of {', '.join(CONDITIONS)}"
            )

    def next(self, current: str) -> Transition | None:
        """The transition to attempt from pattern `current` (e.g. ("A", "B")); None if the
        condition has none that starts there."""
        options = [t for t in self.options[self.condition] if t[0] == current]
        if not options:
            return None
        k = self._turn.get(current, 0)
        self._turn[current] = k + 1
        return options[k % len(options)]
