"""The paper's kinaesthetic interaction in simulation, as a library (no command line here):
the experimenter's schedule and conduct, sessions, kinaesthetic teaching, the experiments,
their metrics, statistics and figures, and a session's video. The names below load their
module on first use (`torobo.lazy`): the command line's light commands import no torch."""

from torobo.lazy import exports

__getattr__ = exports(
    __name__,
    {
        "errors": ("InteractionError",),
        "experiments": ("Condition", "grid", "model_names"),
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
    "Condition",
    "ExperimenterSignals",
    "Inducer",
    "InteractionError",
    "Schedule",
    "SessionResult",
    "SessionSettings",
    "Taught",
    "TransitionChooser",
    "grid",
    "load_session_model",
    "measure",
    "model_names",
    "run_session",
    "summarize",
    "summary_text",
    "teach",
    "transitions",
]
