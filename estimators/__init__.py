"""Excess-torque estimation: the torque a person applies, from the robot model and its sensors.

Usable without any backend: estimators take plain arrays in joint order and a model file.
"""

from torobo.estimators.dynamics import RigidBodyDynamics
from torobo.estimators.errors import EstimatorError, ModelError
from torobo.estimators.estimator import ExcessTorqueEstimator
from torobo.estimators.excess_filter import ExcessFilter
from torobo.estimators.momentum_observer import MomentumObserver
from torobo.estimators.pipeline import ExcessTorque, ExcessTorquePipeline
from torobo.estimators.rnea_residual import RneaResidual

__all__ = [
    "EstimatorError",
    "ExcessFilter",
    "ExcessTorque",
    "ExcessTorqueEstimator",
    "ExcessTorquePipeline",
    "ModelError",
    "MomentumObserver",
    "RigidBodyDynamics",
    "RneaResidual",
]
