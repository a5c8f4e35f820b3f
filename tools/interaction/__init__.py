"""The paper's kinaesthetic interaction in simulation, as a library (no command line here):
the experimenter's schedule and conduct, sessions, kinaesthetic teaching, the sessions'
metrics, statistics and figures, and a session's video. The names below load their
module on first use (`torobo.lazy`): the command line's light commands import no torch."""

from typing import TYPE_CHECKING

from torobo.lazy import exports

if TYPE_CHECKING:
    from torobo.tools.interaction.errors import InteractionError
    from torobo.tools.interaction.induction import Attempt, ExperimenterSignals, Inducer
    from torobo.tools.interaction.metrics import AttemptMeasures, measure
    from torobo.tools.interaction.schedule import Schedule, TransitionChooser, transitions
    from torobo.tools.interaction.session import (
        SessionResult,
        SessionSettings,
        load_session_model,
        run_session,
    )
    from torobo.tools.interaction.statistics import summarize, summary_text
    from torobo.tools.interaction.teaching import Taught, teach

__getattr__ = exports(__name__, __file__)

__all__ = [
    "Attempt",
    "AttemptMeasures",
    "ExperimenterSignals",
    "Inducer",
    "InteractionError",
    "Schedule",
    "SessionResult",
    "SessionSettings",
    "Taught",
    "TransitionChooser",
    "load_session_model",
    "measure",
    "run_session",
    "summarize",
    "summary_text",
    "teach",
    "transitions",
]
