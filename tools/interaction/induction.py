"""The simulated experimenter's conduct in an interaction session: a per-tick hook of the
control loop that watches the robot's planner joints, and at each scheduled attempt guides the
robot's hands along another pattern, the way the paper's experimenter did.

At an attempt's start the experimenter recognises the pattern the robot is playing (the
pattern classifier on the last cycles of the observed planner joints) and where its current
cycle began, picks the pattern to induce (`TransitionChooser`), and from the next cycle
boundary moves both hands along that pattern's hand path (forward kinematics of its joint
trajectory), cycle after cycle. It lets go once the robot goes along by itself (the mean hand
force of each of the last `release_cycles` guided cycles below `release_force`) or when the
attempt's time is up.

The hook lives on the simulation side: it uses the experimenter (forces on the robot's hands)
and the observed angles only, never the planner's internals.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from torobo.controllers.planners.planner import PlannerStep
from torobo.controllers.recording.recorder import Signal
from torobo.controllers.recording.ticks import Tick
from torobo.hal.mujoco import Experimenter, Mode
from torobo.hal.mujoco.experimenter import SIGNALS as EXPERIMENTER_SIGNALS
from torobo.pvrnn.analysis import ClassifierSettings, classify
from torobo.pvrnn.spec import TeachingSpec
from torobo.tools.interaction.schedule import Schedule, TransitionChooser, label, transitions


@dataclass
class Attempt:
    """One attempt to induce a transition, in planner steps of the session.

    Args:
        index: 0, 1, ... in the session.
        start: planner step the attempt was scheduled to begin.
        transition: its name (e.g. "AB", from the robot's pattern A to B); None when skipped.
        source, target: the robot's pattern and the pattern induced.
        trained: whether the teaching data has this transition.
        guide_start: planner step the guidance began (the next cycle boundary).
        release: planner step the experimenter let go.
        released_because: `followed` (the robot went along) or `time` (attempt over).
        note: why an attempt was skipped.
    """

    index: int
    start: int
    transition: str | None = None
    source: str | None = None
    target: str | None = None
    trained: bool | None = None
    guide_start: int | None = None
    release: int | None = None
    released_because: str | None = None
    note: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


class ExperimenterSignals:
    """A control-loop hook recording the experimenter's ground truth with every tick."""

    def __init__(self, experimenter: Experimenter) -> None:
        self.experimenter = experimenter
        self.signals = [Signal(*s) for s in EXPERIMENTER_SIGNALS]

    def __call__(self, tick: Tick) -> dict[str, float | np.ndarray]:
        # copies: the loop records the tick after the physics step its write starts; a dict
        # of its own type, which the inducer adds a float to
        values: dict[str, float | np.ndarray] = {**self.experimenter.values()}
        return values


class Inducer(ExperimenterSignals):
    """The experimenter's policy as a control-loop hook (`TickHook` of
    `torobo.controllers.recording`); it also records the experimenter's signals and the
    attempt in progress.

    Args:
        experimenter: the simulated experimenter holding the robot's hands.
        spec: the teaching spec (patterns, cycle length, PFSM) the robot was trained on.
        condition: `trained` or `untrained` transitions.
        schedule: when to attempt.
        planner_every: control ticks per planner step.
        control_period: duration of one control tick [s].
        release_force: mean force per hand [N] over a guided cycle below which the robot is
            taken to go along by itself.
        release_cycles: guided cycles in a row that must each be below `release_force`
            before the experimenter lets go.
        classifier: settings of the pattern classifier.
    """

    def __init__(
        self,
        experimenter: Experimenter,
        spec: TeachingSpec,
        condition: str,
        schedule: Schedule,
        *,
        planner_every: int,
        control_period: float,
        release_force: float,
        release_cycles: int,
        classifier: ClassifierSettings | None = None,
    ) -> None:
        super().__init__(experimenter)
        self.spec = spec
        self.options = transitions(spec)
        self.chooser = TransitionChooser(condition, self.options)
        self.schedule = schedule
        self.planner_every = planner_every
        self.planner_period = planner_every * control_period
        self.release_force = release_force
        self.release_cycles = release_cycles
        self.classifier = classifier or ClassifierSettings()
        self.signals.append(
            Signal("attempt", "index of the attempt in progress, -1 between attempts")
        )
        self.attempts: list[Attempt] = []
        self._theta: list[np.ndarray] = []  # observed planner joints, one row per planner step
        self._starts = list(schedule.starts)
        self._current: Attempt | None = None
        self._force_sum = 0.0  # sum over ticks of the mean hand force, this planner period
        self._step_force: list[float] = []  # mean hand force [N] of every planner period

    @property
    def step(self) -> int:
        """Planner steps observed so far (the index of the next one)."""
        return len(self._theta)

    def __call__(self, tick: Tick) -> dict[str, float | np.ndarray]:
        self._force_sum += self.experimenter.mean_force
        if tick.planner_step is not None:
            self._on_planner_step(tick, tick.planner_step)
        values = super().__call__(tick)  # a new dict: the attempt joins it
        values["attempt"] = float(self._current.index) if self._current is not None else -1.0
        return values

    # -- per planner step ------------------------------------------------------------------
    def _on_planner_step(self, tick: Tick, planner_step: PlannerStep) -> None:
        self._step_force.append(self._force_sum / self.planner_every)
        self._force_sum = 0.0
        self._theta.append(np.array(planner_step.theta, dtype=float))
        k = self.step - 1  # the planner step just observed
        if self._current is not None:
            self._maybe_release(k)
        # a new attempt waits until the last release has ended (the grip is let go over the
        # experimenter's blend time)
        elif self._starts and k >= self._starts[0] and self.experimenter.mode is Mode.FOLLOW:
            self._begin(self._starts.pop(0), k, tick.state.time)

    def _begin(self, start: int, k: int, now: float) -> None:
        attempt = Attempt(index=len(self.attempts), start=start)
        self.attempts.append(attempt)
        pattern, cycle_start = self._current_pattern()
        if pattern is None:
            attempt.note = "the robot's movement was not a recognisable pattern"
            return
        transition = self.chooser.next(pattern)
        if transition is None:
            attempt.note = f"no {self.chooser.condition} transition leaves pattern {pattern}"
            return
        attempt.source, attempt.target = transition
        attempt.transition = label(transition)
        attempt.trained = transition in self.options["trained"]
        L = self.spec.cycle_length
        guide_start = cycle_start + L * math.ceil((k + 1 - cycle_start) / L)  # next boundary
        cycles = max(1, math.ceil((start + self.schedule.duration - guide_start) / L))
        trajectory = np.vstack(
            [np.tile(self.spec.patterns[attempt.target], (cycles, 1)), self.spec.rest[None]]
        )
        positions, orientations = self.experimenter.kinematics.frames(trajectory)
        self.experimenter.guide(
            positions,
            start_time=now + (guide_start - k) * self.planner_period,
            step_period=self.planner_period,
            orientations=orientations,
        )
        attempt.guide_start = guide_start
        self._current = attempt

    def _maybe_release(self, k: int) -> None:
        """At step k: let go after `release_cycles` whole guided cycles in a row of low force,
        or at the attempt's end. The force of guided cycle n (steps g + nL .. g + (n+1)L) is
        complete when step g + (n+1)L is observed."""
        attempt = self._current
        # called with a current attempt, whose guidance start is set as it becomes current
        assert attempt is not None
        assert attempt.guide_start is not None
        L = self.spec.cycle_length
        guided = k - attempt.guide_start
        n = len(self._step_force)
        followed = (
            guided >= self.release_cycles * L
            and guided % L == 0
            and all(
                float(np.mean(self._step_force[n - (c + 1) * L : n - c * L])) < self.release_force
                for c in range(self.release_cycles)
            )
        )
        if followed or k + 1 >= attempt.start + self.schedule.duration:
            self.experimenter.follow()
            attempt.release = k
            attempt.released_because = "followed" if followed else "time"
            self._current = None

    def _current_pattern(self) -> tuple[str | None, int]:
        """The pattern of the robot's last complete cycle and the step its current cycle
        began; (None, -1) when the recent movement is not recognisable."""
        L = self.spec.cycle_length
        history = np.array(self._theta[-3 * L :])
        offset = self.step - len(history)
        segments = classify(history, self.spec, self.classifier)
        for segment in reversed(segments):
            if segment.pattern is not None:
                return segment.pattern, offset + segment.start + segment.length
        return None, -1
