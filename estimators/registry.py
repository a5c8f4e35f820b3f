"""The excess-torque estimators by name: the one registry. A robot YAML's `estimator.method`
names an entry of `ESTIMATORS`: how that estimator is built from the estimator section's
settings. A new estimator is its module in this package, its name in
`EstimatorConfig.method`, and one entry here (a test holds the names equal)."""

from __future__ import annotations

from collections.abc import Callable

from torobo.estimators.config import EstimatorConfig
from torobo.estimators.dynamics import RigidBodyDynamics
from torobo.estimators.errors import EstimatorSettingError
from torobo.estimators.estimator import ExcessTorqueEstimator
from torobo.estimators.momentum_observer import MomentumObserver
from torobo.estimators.rnea_residual import RneaResidual

Build = Callable[[EstimatorConfig, RigidBodyDynamics, float, bool], ExcessTorqueEstimator]
"""`(settings, dynamics, dt, fast)`: the estimator on the robot's model, sampled every `dt`
[s]; `fast`: its fast path (the same numbers)."""


def _rnea(
    settings: EstimatorConfig, dynamics: RigidBodyDynamics, dt: float, fast: bool
) -> ExcessTorqueEstimator:
    return RneaResidual(dynamics, dt, settings.acceleration_cutoff_hz, fast=fast)


def _momentum(
    settings: EstimatorConfig, dynamics: RigidBodyDynamics, dt: float, fast: bool
) -> ExcessTorqueEstimator:
    cutoff = settings.observer_cutoff_hz or None
    return MomentumObserver(dynamics, dt, settings.observer_gain, cutoff, fast=fast)


ESTIMATORS: dict[str, Build] = {"rnea": _rnea, "momentum": _momentum}


def make_estimator(
    settings: EstimatorConfig, dynamics: RigidBodyDynamics, dt: float, *, fast: bool = True
) -> ExcessTorqueEstimator:
    """The estimator `settings.method` names, on the robot's model, sampled every `dt` [s];
    `fast`: its fast path (the same numbers).

    Raises:
        EstimatorSettingError: a method no estimator is registered for, listing the known ones.
    """
    build = ESTIMATORS.get(settings.method)
    if build is None:
        raise EstimatorSettingError(
            f"estimator.method: unknown estimator `{settings.method}`; the known ones are "
            f"{', '.join(ESTIMATORS)}"
        )
    return build(settings, dynamics, dt, fast)
