"""A probabilistic finite state machine: each state plays one movement pattern per cycle, then
moves to a next state with given probabilities (the paper's Fig. PFSM)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from torobo.pvrnn.errors import DataError


@dataclass(frozen=True)
class Pfsm:
    """states: name -> pattern name it plays; transitions: name -> {next state: probability}
    (each row sums to 1); initial: the state of the first cycle of a sequence."""

    states: dict[str, str]
    transitions: dict[str, dict[str, float]]
    initial: str

    @staticmethod
    def from_dict(data: dict, patterns: tuple[str, ...], where: str = "pfsm") -> Pfsm:
        """From {"initial": S, "states": {S: {"pattern": P, "next": {S': prob, ...}}, ...}}."""
        if (
            not isinstance(data, dict)
            or not isinstance(data.get("states"), dict)
            or not data["states"]
        ):
            raise DataError(
                f"{where}: expected "
                f'{{"initial": ..., "states": {{name: {{"pattern": ..., "next": {{...}}}}}}}}'
            )
        states, transitions = {}, {}
        for name, entry in data["states"].items():
            key = f"{where}.states.{name}"
            if not isinstance(entry, dict) or set(entry) != {"pattern", "next"}:
                raise DataError(f'{key}: give exactly "pattern" and "next"')
            if not isinstance(entry["pattern"], str) or entry["pattern"] not in patterns:
                raise DataError(
                    f"{key}.pattern: unknown pattern {entry['pattern']!r}; known: {list(patterns)}"
                )
            nxt = entry["next"]
            if not isinstance(nxt, dict) or not nxt:
                raise DataError(f"{key}.next: give {{next state: probability}}")
            for target, prob in nxt.items():
                if target not in data["states"]:
                    raise DataError(
                        f"{key}.next: unknown state {target!r}; known: {list(data['states'])}"
                    )
                if not (
                    isinstance(prob, int | float)
                    and not isinstance(prob, bool)
                    and math.isfinite(prob)
                    and 0.0 <= prob <= 1.0
                ):
                    raise DataError(
                        f"{key}.next.{target}: probability must be in [0, 1], got {prob!r}"
                    )
            total = sum(nxt.values())
            if abs(total - 1.0) > 1e-9:
                raise DataError(f"{key}.next: probabilities sum to {total:.12g}, must sum to 1")
            states[name] = entry["pattern"]
            transitions[name] = {t: float(p) for t, p in nxt.items()}
        initial = data.get("initial", next(iter(states)))
        if not isinstance(initial, str) or initial not in states:
            raise DataError(f"{where}.initial: unknown state {initial!r}; known: {list(states)}")
        return Pfsm(states=states, transitions=transitions, initial=initial)

    def to_dict(self) -> dict:
        return {
            "initial": self.initial,
            "states": {
                s: {"pattern": p, "next": dict(self.transitions[s])} for s, p in self.states.items()
            },
        }

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(self.states)

    def edges(self) -> list[tuple[str, str, float]]:
        """The transitions between different states with probability > 0 (the paper's Table
        TrainEvaluation columns), in the order of the states."""
        return [
            (s, t, p)
            for s in self.states
            for t, p in self.transitions[s].items()
            if t != s and p > 0
        ]

    def sample(self, rng: np.random.Generator, cycles: int) -> list[str]:
        """The states of `cycles` consecutive cycles, starting at the initial state."""
        out, state = [], self.initial
        for _ in range(cycles):
            out.append(state)
            names = list(self.transitions[state])
            probs = np.array([self.transitions[state][n] for n in names])
            state = names[int(rng.choice(len(names), p=probs / probs.sum()))]
        return out
