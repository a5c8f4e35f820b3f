"""The paper's kinaesthetic interaction in simulation, as a library (no command line here):
the experimenter's schedule and conduct, sessions, kinaesthetic teaching, the sessions'
metrics, statistics and figures, and a session's video. The names below load their
module on first use (`torobo.lazy`): the command line's light commands import no torch."""

from torobo.lazy import exports

__getattr__ = exports(
    __name__,
    {
        "errors": ("InteractionError",),
        "induction": ("Attempt", "ExperimenterSignals", "Inducer"),
        "metrics": ("AttemptMeasures", "measure"),
        "schedule": ("Schedule", "TransitionChooser", "transitions"),
        "session": ("SessionResult", "SessionSettings", "load_session_model", "run_session"),
        "statistics": ("summarize", "summary_text"),
        "teaching": ("Taught", "teach"),
    },
)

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
