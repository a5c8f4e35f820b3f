"""torobo-hri: physical human-robot interaction with PV-RNN on a Torobo humanoid.

One import root over the project's folders: `torobo.hal` (torobo_hal/), `torobo.estimators`
(estimators/), `torobo.controllers` (controllers/), `torobo.pvrnn` (pvrnn/), `torobo.tools`
(tools/) and `torobo.configs` (configs/). This module imports none of them, so that
`torobo.pvrnn` loads without robot code.
"""
