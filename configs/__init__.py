"""Bundled data: robot descriptions (`configs/robots/<name>.yaml` and the MJCF they name), the
settings of the interaction applied over them (`configs/robots/interaction.yaml`), and the
trained PV-RNN models of the paper's experiments (`configs/models/paper/model<k>/`)."""

from pathlib import Path

from torobo.import_root import require_name

require_name(__name__, "torobo.configs")

ROBOTS_DIR = Path(__file__).parent / "robots"
DEFAULT_ROBOT = ROBOTS_DIR / "torobo.yaml"
INTERACTION = ROBOTS_DIR / "interaction.yaml"
MODELS_DIR = Path(__file__).parent / "models"
PAPER_MODELS = {f"model{k}": MODELS_DIR / "paper" / f"model{k}" for k in (1, 2, 3)}
DEFAULT_MODEL = PAPER_MODELS["model1"]

__all__ = [
    "DEFAULT_MODEL",
    "DEFAULT_ROBOT",
    "INTERACTION",
    "MODELS_DIR",
    "PAPER_MODELS",
    "ROBOTS_DIR",
]
