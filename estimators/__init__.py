"""Excess-torque estimation: the torque a person applies, from the robot model and its sensors.

Usable without any backend: estimators take plain arrays in joint order and a model file. The
deadband and time filter that follow the estimate belong to the control law
(`torobo.controllers.law`).
"""

from torobo.estimators.dynamics import RigidBodyDynamics
from torobo.estimators.errors import EstimatorError, EstimatorSettingError, ModelError
from torobo.estimators.estimator import ExcessTorqueEstimator
from torobo.estimators.filters import FirstOrderLowpass, SecondOrderLowpass
from torobo.estimators.momentum_observer import MomentumObserver
from torobo.estimators.registry import ESTIMATORS, make_estimator
from torobo.estimators.rnea_residual import RneaResidual
from torobo.import_root import require_name

require_name(__name__, "torobo.estimators")

__all__ = [
    "ESTIMATORS",
    "EstimatorError",
    "EstimatorSettingError",
    "ExcessTorqueEstimator",
    "FirstOrderLowpass",
    "ModelError",
    "MomentumObserver",
    "RigidBodyDynamics",
    "RneaResidual",
    "SecondOrderLowpass",
    "make_estimator",
]
