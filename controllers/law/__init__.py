"""The control law of a tick: the excess torque's deadband and time filter (Eq.
ExcessTorque), the gain-fusion target law (Eq. target joint angle), the safety limiter and the
PID, one class each, composed as `ReferenceLaw` and, compiled, as `FastLaw`; both follow
`ControlLaw` and are built from one `LawParams`."""

from torobo.controllers.law.excess_filter import ExcessFilter, ExcessTorque
from torobo.controllers.law.fast import FastLaw
from torobo.controllers.law.fusion import GainFusion
from torobo.controllers.law.law import ControlLaw, LawOutput, LawParams
from torobo.controllers.law.limiter import LimiterStats, SafetyLimiter
from torobo.controllers.law.pid import Pid
from torobo.controllers.law.reference import ReferenceLaw

__all__ = [
    "ControlLaw",
    "ExcessFilter",
    "ExcessTorque",
    "FastLaw",
    "GainFusion",
    "LawOutput",
    "LawParams",
    "LimiterStats",
    "Pid",
    "ReferenceLaw",
    "SafetyLimiter",
]
