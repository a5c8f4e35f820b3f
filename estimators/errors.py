"""Typed errors of the estimator layer. Messages say what is wrong and what to do."""

from torobo.errors import ToroboError


class EstimatorError(ToroboError):
    """Base of every error raised by `torobo.estimators`."""


class ModelError(EstimatorError):
    """The robot model cannot serve the estimator (file missing, joints not matching)."""


class EstimatorSettingError(EstimatorError, ValueError):
    """A filter or observer setting that cannot work (cutoff, sample period, gain)."""
