"""Typed errors of the PV-RNN layer. Messages say what is wrong and what to do."""

from torobo.errors import ToroboError


class PvrnnError(ToroboError):
    """Base of every error raised by torobo.pvrnn (bad data, bad settings, unusable checkpoints)."""


class ModelConfigError(PvrnnError):
    """An architecture or training setting that cannot be used (sizes, w, beta, encoding)."""


class DataError(PvrnnError):
    """Teaching data or a teaching spec that cannot be used (NaN, shape, range, speed, PFSM)."""


class CheckpointError(PvrnnError):
    """A checkpoint that cannot be loaded here: other format version, other architecture,
    missing or misshapen tensors."""


class RegressionError(PvrnnError):
    """Error-regression settings or observations that cannot be used (window, shapes, NaN)."""


class AnalysisError(PvrnnError):
    """A classification or transition analysis that cannot be done with the given spec."""


class TrainingError(PvrnnError):
    """Training that cannot go on, e.g. a loss that became NaN or infinite."""
