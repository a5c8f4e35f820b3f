"""Timing the tick's parts for a benchmark (`torobo bench session`): each part's call is
replaced by a timed one, so that the loop itself carries no timing code."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from torobo.controllers.recording.ticks import TickHook

Wrap = Callable[[Callable, str], Callable]  # (fn, part) -> fn timed as part


def instrument(wrap: Wrap, parts: dict[str, list], hooks: Sequence[TickHook]) -> tuple:
    """Replace each part's call with `wrap`'s timed one, in place: `parts` maps a part's name
    (`estimator`, `law_and_reference`, `recording`, `planner_step`) to its (object, method
    name) pairs. Returns the hooks timed as `hooks`."""
    for part, calls in parts.items():
        for obj, name in calls:
            setattr(obj, name, wrap(getattr(obj, name), part))
    return tuple(wrap(hook, "hooks") for hook in hooks)
