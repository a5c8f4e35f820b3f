"""The PV-RNN planner: online error regression behind the loop's planner interface
(`reset(theta)`, `step(theta) -> targets`, `diagnostics()`), matched structurally; this module
imports no robot code."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from torobo.pvrnn.checkpoint import PvrnnModel, load_model
from torobo.pvrnn.errors import RegressionError
from torobo.pvrnn.regression import ErrorRegression, RegressionSettings, RegressionStep


class PvrnnPlanner:
    """Plans the model's joints (its `cfg.joint_names`, in that order, rad).

    model: a trained network (`torobo.pvrnn.checkpoint.load_model`); settings: error regression
    (window, iterations, lr, w, beta, seed); joint_names: the loop's planner joints, checked
    against the model's so that a model of other joints or another order is refused.
    """

    def __init__(
        self,
        model: PvrnnModel,
        settings: RegressionSettings | None = None,
        joint_names: Sequence[str] | None = None,
    ) -> None:
        if joint_names is not None and tuple(joint_names) != model.cfg.joint_names:
            raise RegressionError(
                f"the model plans {list(model.cfg.joint_names)}, the loop's planner joints are "
                f"{list(joint_names)}; use a model trained on these joints in this order"
            )
        self.regression = ErrorRegression(model, settings)
        self._last: RegressionStep | None = None

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        settings: RegressionSettings | None = None,
        joint_names: Sequence[str] | None = None,
    ) -> PvrnnPlanner:
        """A planner of the model in a checkpoint file or run directory (computed in the
        settings' dtype, float32 by default)."""
        return cls(load_model(path), settings, joint_names)

    def reset(self, theta: np.ndarray) -> None:
        """Start a new run; `theta` (J,) rad is the current posture (checked, then observed by
        the first `step`)."""
        self._check(theta)
        self.regression.reset()
        self._last = None

    def step(self, theta: np.ndarray) -> np.ndarray:
        """Observe `theta` (J,) rad, regress, return the predicted next angles (J,) rad."""
        self._last = self.regression.step(self._check(theta))
        return self._last.prediction.copy()

    def set_meta_priors(
        self, w: list[float] | None = None, beta: list[float] | None = None
    ) -> None:
        """Change w and/or beta per layer (bottom first) from the next step on."""
        self.regression.set_meta_priors(w, beta)

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        """The last step's prediction error (window mean and this step's), the window's free
        energy F^int and whether the proposal's window was taken (1/0), KL per layer, prior
        and posterior means and sigmas of the current step, the prior of the predicted step;
        layer l (1 = bottom) under keys ending in `_layer<l>`. Empty before the first step."""
        s = self._last
        if s is None:
            return {}
        out: dict[str, float | np.ndarray] = {
            "window": float(s.window),
            "prediction_error": s.error,
            "step_error": s.step_error,
            "free_energy": s.free_energy,
            "proposal_taken": float(s.proposal_taken),
            "prediction": s.prediction.copy(),
        }
        for i in range(len(s.kl)):
            k = f"_layer{i + 1}"
            out["kl" + k] = s.kl[i]
            out["w" + k] = self.regression.w[i]
            for name in ("mu_q", "sigma_q", "mu_p", "sigma_p", "next_mu_p", "next_sigma_p", "d"):
                out[name + k] = getattr(s, name)[i].copy()
        return out

    def diagnostic_signals(self) -> dict[str, tuple[str, tuple[str, ...] | None]]:
        """The unit and column labels of every diagnostic (`diagnostics()`'s keys): errors,
        KL and free energy in nats, the prediction in rad by joint, latent values (d, z's
        means and sigmas) dimensionless, numbered by unit."""
        cfg = self.regression.model.cfg
        out: dict[str, tuple[str, tuple[str, ...] | None]] = {
            "window": ("planner steps", None),
            "prediction_error": ("nats", None),
            "step_error": ("nats", None),
            "free_energy": ("nats", None),
            "proposal_taken": ("1 if the proposal's window was taken", None),
            "prediction": ("rad", tuple(cfg.joint_names)),
        }
        for i in range(1, len(cfg.layers) + 1):
            out[f"kl_layer{i}"] = ("nats", None)
            out[f"w_layer{i}"] = ("1", None)
            for name in ("mu_q", "sigma_q", "mu_p", "sigma_p", "next_mu_p", "next_sigma_p", "d"):
                out[f"{name}_layer{i}"] = ("1", None)  # columns numbered by unit
        return out

    def _check(self, theta: np.ndarray) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        n = self.regression.model.cfg.n_joints
        if theta.shape != (n,):
            raise RegressionError(f"planner input of shape {theta.shape}, expected ({n},) rad")
        if not np.all(np.isfinite(theta)):
            raise RegressionError(f"planner input {theta.tolist()} is not finite")
        return theta
