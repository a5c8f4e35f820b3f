"""The estimator registry (`torobo.estimators.registry`): the same methods as the robot
YAML's schema, each building its estimator, and an unknown method an error that names the
known ones (no silent fallback to another estimator)."""

from __future__ import annotations

import typing

import pytest

from torobo.build import build_dynamics
from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.estimators import (
    ESTIMATORS,
    EstimatorSettingError,
    MomentumObserver,
    RneaResidual,
    make_estimator,
)
from torobo.estimators.config import EstimatorConfig


def test_registry_and_schema_name_the_same_estimators():
    """Every `estimator.method` the schema accepts has an entry, and no more."""
    assert list(ESTIMATORS) == list(
        typing.get_args(EstimatorConfig.model_fields["method"].annotation)
    )


@pytest.fixture(scope="module")
def dynamics():
    return build_dynamics(load_robot_config(DEFAULT_ROBOT))


@pytest.mark.parametrize(
    ("method", "kind"), [("rnea", RneaResidual), ("momentum", MomentumObserver)]
)
def test_each_method_builds_its_estimator(dynamics, method, kind):
    """`rnea` builds the inverse-dynamics residual, `momentum` the momentum observer."""
    estimator = make_estimator(EstimatorConfig(method=method), dynamics, 1e-3)
    assert type(estimator) is kind
    assert estimator.dt == 1e-3


def test_unknown_method_is_an_error_naming_the_known_ones(dynamics):
    """A method that bypassed the schema builds nothing: the error lists the known ones."""
    odd = EstimatorConfig().model_copy(update={"method": "kalman"})
    with pytest.raises(EstimatorSettingError) as info:
        make_estimator(odd, dynamics, 1e-3)
    assert str(info.value) == (
        "estimator.method: unknown estimator `kalman`; the known ones are rnea, momentum"
    )
