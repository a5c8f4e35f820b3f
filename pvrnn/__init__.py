"""PV-RNN: model, training and its run format, online error regression and the planner of the
control loop, prior generation, teaching data and its analysis, the bundled teaching spec
(`specs/`) (numpy and torch only: no robot code).

The names below load their module on first use (PEP 562), so that importing a light module
of the package (the teaching spec, the analysis) does not load torch."""

from typing import TYPE_CHECKING

from torobo.import_root import require_name
from torobo.lazy import exports

require_name(__name__, "torobo.pvrnn")

if TYPE_CHECKING:
    from torobo.pvrnn.analysis import ClassifierSettings, analyze, analyze_sequences, classify
    from torobo.pvrnn.checkpoint import Checkpoint, PvrnnModel, load_checkpoint, load_model
    from torobo.pvrnn.config import LayerConfig, PvrnnConfig, paper_config
    from torobo.pvrnn.dataset import TeachingData
    from torobo.pvrnn.encoding import SoftmaxEncoding
    from torobo.pvrnn.errors import (
        AnalysisError,
        CheckpointError,
        DataError,
        ModelConfigError,
        PvrnnError,
        RegressionError,
        TrainingError,
    )
    from torobo.pvrnn.generation import Generated, generate
    from torobo.pvrnn.planner import PvrnnPlanner
    from torobo.pvrnn.regression import ErrorRegression, RegressionSettings, regress_sequence
    from torobo.pvrnn.run import TrainingRun
    from torobo.pvrnn.spec import TeachingSpec, paper_spec
    from torobo.pvrnn.training import EpochLog, Trainer, TrainSettings

__getattr__ = exports(__name__, __file__)

__all__ = [
    "AnalysisError",
    "Checkpoint",
    "CheckpointError",
    "ClassifierSettings",
    "DataError",
    "EpochLog",
    "ErrorRegression",
    "Generated",
    "LayerConfig",
    "ModelConfigError",
    "PvrnnConfig",
    "PvrnnError",
    "PvrnnModel",
    "PvrnnPlanner",
    "RegressionError",
    "RegressionSettings",
    "SoftmaxEncoding",
    "TeachingData",
    "TeachingSpec",
    "TrainSettings",
    "Trainer",
    "TrainingError",
    "TrainingRun",
    "analyze",
    "analyze_sequences",
    "classify",
    "generate",
    "load_checkpoint",
    "load_model",
    "paper_config",
    "paper_spec",
    "regress_sequence",
]
