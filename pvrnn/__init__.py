"""PV-RNN: model, training and its run format, online error regression and the planner of the
control loop, prior generation, teaching data and its analysis (numpy and torch only: no
robot code).

The names below load their module on first use (PEP 562), so that importing a light module
of the package (the teaching spec, the analysis) does not load torch."""

from torobo.import_root import require_name
from torobo.lazy import exports

require_name(__name__, "torobo.pvrnn")

_MODULES = {
    "analysis": ("ClassifierSettings", "analyze", "analyze_sequences", "classify"),
    "checkpoint": ("Checkpoint", "PvrnnModel", "load_checkpoint", "load_model"),
    "config": ("LayerConfig", "PvrnnConfig", "paper_config"),
    "dataset": ("TeachingData",),
    "encoding": ("SoftmaxEncoding",),
    "errors": (
        "AnalysisError",
        "CheckpointError",
        "DataError",
        "ModelConfigError",
        "PvrnnError",
        "RegressionError",
        "TrainingError",
    ),
    "generation": ("Generated", "generate"),
    "planner": ("PvrnnPlanner",),
    "regression": ("ErrorRegression", "RegressionSettings", "regress_sequence"),
    "run": ("TrainingRun",),
    "spec": ("TeachingSpec", "paper_spec"),
    "training": ("EpochLog", "Trainer", "TrainSettings"),
}
__getattr__ = exports(__name__, _MODULES)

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
