"""torobo-hri: physical human-robot interaction with PV-RNN on a Torobo humanoid.

One import root over the project's folders: `torobo.hal` (torobo_hal/), `torobo.estimators`
(estimators/), `torobo.controllers` (controllers/), `torobo.pvrnn` (pvrnn/), `torobo.tools`
(tools/) and `torobo.configs` (configs/); beside them the error root (`errors.py`), the
sections' building blocks (`schema.py`), the robot YAML (`config.py`) and the wiring of the
loop (`build.py`). This module imports none of the packages, so that `torobo.pvrnn` loads
without robot code; its face is the error root.
"""

from torobo.errors import ToroboError

__all__ = ["ToroboError"]
