"""Online error regression: infer the posterior A over a past window from the observations,
then predict the next step (the paper's interaction phase, Eq. LossFunction_interaction).

Per observation (LibPvrnn's procedure):
 1. append the observation to the window (the window grows from 1 step at the start up to
    `window` steps, then keeps its length);
 2. `iterations` times: run the window forward from the saved state at its start, compute
    F^int = sum over the window of e_t + sum_l N_x / N_z(l) w_l r^l_t (beta_l instead of w_l on
    the first window step while the window still starts at t = 1), back-propagate inside the
    window and update only the window's A^mu, A^sigma with Adam (eps 1e-4; its moments are
    reset at every observation);
 3. predict: run the window on the posterior, then one step on the prior; that step's softmax
    decoded is the prediction of the next observation;
 4. slide: when the window is full, drop its oldest A and advance the saved state by that
    step (as computed in 3.); append a copy of the newest A as the initial guess for the next
    step.
LibPvrnn starts saving the state only after the window has slid once, so the window after
its first slide still starts from the zero state (the first dropped step is lost); here the
saved state always follows the dropped steps.

Noise: per observation one draw rng.standard_normal((iterations + 1, W + 1, sum z)) (W the
window length at this observation); iteration k uses [k, :W], the prediction pass [iterations].

Two engines run steps 2 and 3 on the same numpy window state: `reference` (torch autograd,
`torobo.pvrnn.model` through `torobo.pvrnn.reference`, imported only when chosen) and `fast`
(the compiled kernels, `torobo.pvrnn.fast`, the default); tests hold their trajectories
equal.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from torobo.pvrnn.checkpoint import PvrnnModel
from torobo.pvrnn.errors import RegressionError
from torobo.pvrnn.fast import DTYPES, ENGINES, FastWindow, WindowTrace, kl_weights, xlogx_sum

if TYPE_CHECKING:  # the reference engine loads torch: imported where it is chosen
    from torobo.pvrnn.reference import ReferenceWindow


@dataclass(frozen=True)
class RegressionSettings:
    """window: longest past window t_w [steps]; iterations: Adam updates per observation;
    lr: Adam learning rate; adam_eps: Adam's epsilon; seed: of the noise; w, beta: meta-priors
    per layer (bottom first; None: the trained ones); engine: "fast" or "reference";
    dtype: "float32" or "float64" (the model is converted); proposal: None, or a factor
    r in (0, 1): a second regression at the meta-priors r w (a posterior freer to follow the
    observations) runs beside, and its window is taken over whenever its free energy F^int at
    w is lower (`ErrorRegression`)."""

    window: int = 30
    iterations: int = 30
    lr: float = 0.1
    adam_eps: float = 1e-4
    seed: int = 0
    w: tuple[float, ...] | None = None
    beta: tuple[float, ...] | None = None
    engine: str = "fast"
    dtype: str = "float32"
    proposal: float | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.window, int) and self.window >= 1):
            raise RegressionError(f"window must be an integer >= 1 step, got {self.window!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise RegressionError(f"iterations must be an integer >= 1, got {self.iterations!r}")
        if not (np.isfinite(self.lr) and self.lr > 0):
            raise RegressionError(f"lr must be > 0, got {self.lr}")
        if not (np.isfinite(self.adam_eps) and self.adam_eps > 0):
            raise RegressionError(f"adam_eps must be > 0, got {self.adam_eps}")
        if self.engine not in ENGINES:
            raise RegressionError(f"engine {self.engine!r}: use one of {list(ENGINES)}")
        if self.dtype not in DTYPES:
            raise RegressionError(f"dtype {self.dtype!r}: use one of {list(DTYPES)}")
        if self.proposal is not None and not (
            isinstance(self.proposal, int | float) and 0 < self.proposal < 1
        ):
            raise RegressionError(
                f"proposal must be None or a factor of w in (0, 1), got {self.proposal!r}"
            )


@dataclass
class RegressionStep:
    """What one observation produced.

    prediction: (J,) rad, the predicted next angles; prediction_softmax (J, n_soft).
    window: steps in the window; error: mean e_t over the window after regression;
    step_error: e_t of this observation against the previous step's prediction (nan at the
    first step); kl: per layer mean r_t over the window (unweighted);
    mu_q, sigma_q, mu_p, sigma_p: per layer (z,) posterior and prior of the current step;
    next_mu_p, next_sigma_p: per layer (z,) the prior of the predicted step;
    d: per layer (d_l,) the current step's deterministic state.
    """

    prediction: np.ndarray
    prediction_softmax: np.ndarray
    window: int
    error: float
    step_error: float
    kl: list[float]
    mu_q: list[np.ndarray]
    sigma_q: list[np.ndarray]
    mu_p: list[np.ndarray]
    sigma_p: list[np.ndarray]
    next_mu_p: list[np.ndarray]
    next_sigma_p: list[np.ndarray]
    d: list[np.ndarray]
    free_energy: float = float("nan")
    proposal_taken: bool = False


class ErrorRegression:
    """Online error regression of a trained model, one observation at a time.

    The window state is numpy: `targets` (the window's target softmaxes), `A_mu`, `A_sigma`
    (per layer (1, W, z)), `start_state` (h, d per layer (1, d_l) before the window) and
    `at_start` (the window still begins at t = 1).

    With `settings.proposal` = r, a second regression (the proposal) runs beside it on the same
    observations at the meta-priors r w, with its own window state and noise. After every
    observation the two windows' free energies F^int are evaluated at w, this regression's
    meta-priors; when the proposal's is lower, this regression takes its window over (and
    the proposal goes on from its own). Why: Adam from this window cannot leave the basin of
    the pattern the network is playing once w makes the KL barrier to another pattern high
    (measured: a model that follows a switch at w = 0.01 and is then set to 0.1 keeps
    following; at 0.1 from the start it never switches). The proposal, at r w, crosses the
    barrier with the observations; the objective at w decides whether the switch pays, so w
    still weighs the intention against the observations and only the optimizer's trap is
    removed. It doubles the cost of a step.
    """

    def __init__(self, model: PvrnnModel, settings: RegressionSettings | None = None) -> None:
        self.settings = settings or RegressionSettings()
        self.dtype = DTYPES[self.settings.dtype]
        self.model = model.to(self.dtype)
        self.w = self._per_layer("w", self.settings.w, [la.w for la in model.cfg.layers])
        self.beta = self._per_layer(
            "beta", self.settings.beta, [la.beta for la in model.cfg.layers]
        )
        self.engine: FastWindow | ReferenceWindow
        if self.settings.engine == "fast":
            self.engine = FastWindow(self.model, self.dtype)
        else:  # imported only here: the fast path never loads torch
            from torobo.pvrnn.reference import ReferenceWindow

            self.engine = ReferenceWindow(self.model, self.dtype)
        self._encoding = self.model.encoding
        self._proposal: ErrorRegression | None = None
        if self.settings.proposal is not None:
            r = self.settings.proposal
            settings = replace(self.settings, w=tuple(r * x for x in self.w), proposal=None)
            self._proposal = ErrorRegression(model, settings)
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next observation is t = 1 of a new sequence."""
        cfg = self.model.cfg
        self.rng = np.random.default_rng(self.settings.seed)
        self.targets = np.zeros((0, cfg.n_joints, cfg.n_soft))  # the window's target softmaxes
        self._qlogq = np.zeros(0)  # their sums of Q ln Q
        self.A_mu = [np.zeros((1, 0, z), self.dtype) for z in cfg.z_sizes]
        self.A_sigma = [np.zeros((1, 0, z), self.dtype) for z in cfg.z_sizes]
        self.start_state = (
            [np.zeros((1, la.d), self.dtype) for la in cfg.layers],
            [np.zeros((1, la.d), self.dtype) for la in cfg.layers],
        )
        self.at_start = True
        self.last_prediction: np.ndarray | None = None
        if self._proposal is not None:
            self._proposal.reset()
            self._proposal.rng = np.random.default_rng([self.settings.seed, 1])  # its own noise

    def set_meta_priors(
        self, w: list[float] | None = None, beta: list[float] | None = None
    ) -> None:
        """Change w (and/or beta) per layer, bottom first, for the following steps."""
        if w is not None:
            self.w = self._per_layer("w", w, self.w)
        if beta is not None:
            self.beta = self._per_layer("beta", beta, self.beta)
        if self._proposal is not None:
            r = self.settings.proposal
            assert r is not None  # the proposal is made with its factor
            self._proposal.set_meta_priors([r * x for x in self.w], self.beta)

    def step(self, angles: np.ndarray) -> RegressionStep:
        """Take the observed angles (J,) rad of the current step; return the prediction of the
        next step and the diagnostics. Angles are clipped to the joint ranges."""
        if self._proposal is None:
            return self._step(angles, self.w, self.beta)
        mine = self._step(angles, self.w, self.beta)
        proposal = self._proposal
        theirs = proposal._step(angles, self.w, self.beta)
        if theirs.free_energy < mine.free_energy:
            self._restore(proposal._window())
            theirs.proposal_taken = True
            return theirs
        return mine

    def _window(self) -> tuple:
        """A copy of the window state (what `_restore` puts back)."""
        copy = lambda xs: [x.copy() for x in xs]  # noqa: E731
        h, d = self.start_state
        last = None if self.last_prediction is None else self.last_prediction.copy()
        return (
            self.targets.copy(),
            self._qlogq.copy(),
            copy(self.A_mu),
            copy(self.A_sigma),
            (copy(h), copy(d)),
            self.at_start,
            last,
        )

    def _restore(self, window: tuple) -> None:
        (
            self.targets,
            self._qlogq,
            self.A_mu,
            self.A_sigma,
            self.start_state,
            self.at_start,
            self.last_prediction,
        ) = window

    def _step(self, angles: np.ndarray, w: list[float], beta: list[float]) -> RegressionStep:
        """One observation with this regression's own meta-priors; the result's
        `free_energy` is the window's F^int after regression at `w`, `beta`."""
        cfg = self.model.cfg
        angles = np.asarray(angles, dtype=float)
        if angles.shape != (cfg.n_joints,):
            raise RegressionError(
                f"observation of shape {angles.shape}, expected ({cfg.n_joints},) "
                "in the model's joint order"
            )
        if not np.all(np.isfinite(angles)):
            raise RegressionError(f"observation {angles.tolist()} is not finite")
        enc = self._encoding
        target = enc.encode(np.clip(angles, enc.ranges[:, 0], enc.ranges[:, 1]))
        qlogq = float(xlogx_sum(target.reshape(-1)))
        step_error = float("nan")
        if self.last_prediction is not None:  # Eq. negativeLog against the last prediction
            log_p = np.log(np.maximum(self.last_prediction, 1e-300))
            step_error = qlogq - float(np.sum(target * log_p))
        if not len(self.targets):  # the first step: A starts at zero (mu_q = 0, sigma_q = 1)
            self.A_mu = [np.zeros((1, 1, z), self.dtype) for z in cfg.z_sizes]
            self.A_sigma = [np.zeros((1, 1, z), self.dtype) for z in cfg.z_sizes]
        self.targets = np.concatenate([self.targets, target[None]])
        self._qlogq = np.append(self._qlogq, qlogq)
        n = len(self.targets)
        s = self.settings
        eps = self.rng.standard_normal((s.iterations + 1, n + 1, sum(cfg.z_sizes)))
        win = self.engine.run(
            self.A_mu,
            self.A_sigma,
            self.targets[None],
            self._qlogq[None],
            eps[:, None],
            self.start_state,
            self.at_start,
            self.w,
            self.beta,
            s.lr,
            s.adam_eps,
        )
        probs = win.prob[n].copy()  # the engine reuses its buffers
        weights = kl_weights(cfg, n, w, beta, self.at_start, np.float64)
        f_int = float(np.sum(win.e) + sum(weights[:, i] @ k for i, k in enumerate(win.kl)))
        result = RegressionStep(
            prediction=enc.decode(probs),
            prediction_softmax=probs,
            window=n,
            error=float(win.e.mean()),
            step_error=step_error,
            kl=[float(k.mean()) for k in win.kl],
            mu_q=[x[n - 1].copy() for x in win.mu_q],
            sigma_q=[x[n - 1].copy() for x in win.sigma_q],
            mu_p=[x[n - 1].copy() for x in win.mu_p],
            sigma_p=[x[n - 1].copy() for x in win.sigma_p],
            next_mu_p=[x[n].copy() for x in win.mu_p],
            next_sigma_p=[x[n].copy() for x in win.sigma_p],
            d=[x[n - 1].copy() for x in win.d],
            free_energy=f_int,
        )
        self._slide(win)
        self.last_prediction = probs
        return result

    def _slide(self, win: WindowTrace) -> None:
        drop = int(len(self.targets) == self.settings.window)  # a full window drops its oldest
        if drop:
            self.start_state = ([h[:1].copy() for h in win.h], [d[:1].copy() for d in win.d])
            self.at_start = False
            self.targets, self._qlogq = self.targets[1:], self._qlogq[1:]
        # append a copy of the newest A (taken before the drop: a window of 1 keeps it too)
        self.A_mu = [np.concatenate([a[:, drop:], a[:, -1:]], axis=1) for a in self.A_mu]
        self.A_sigma = [np.concatenate([a[:, drop:], a[:, -1:]], axis=1) for a in self.A_sigma]

    def _per_layer(
        self, name: str, values: Sequence[float] | None, default: list[float]
    ) -> list[float]:
        if values is None:
            return list(default)
        values = [float(v) for v in values]
        if len(values) != len(self.model.cfg.layers) or not all(
            np.isfinite(v) and v >= 0 for v in values
        ):
            raise RegressionError(
                f"{name}: give one finite value >= 0 per layer "
                f"({len(self.model.cfg.layers)}), got {values}"
            )
        return values


def regress_sequence(
    model: PvrnnModel, angles: np.ndarray, settings: RegressionSettings | None = None
) -> dict[str, np.ndarray]:
    """Run error regression along a recorded sequence (T, J) rad. Returns arrays over steps:
    prediction (T, J) (row t predicts step t + 1), step_error (T,), error (T,), kl (T, L)."""
    settings = settings or RegressionSettings()
    angles = np.asarray(angles, dtype=float)
    if angles.ndim != 2 or angles.shape[1] != model.cfg.n_joints:
        raise RegressionError(
            f"sequence of shape {angles.shape}, expected (steps, {model.cfg.n_joints})"
        )
    if settings.window > angles.shape[0]:
        raise RegressionError(
            f"window of {settings.window} steps is larger than the {angles.shape[0]} steps of "
            "the sequence; "
            "use a shorter window or a longer sequence"
        )
    er = ErrorRegression(model, settings)
    steps = [er.step(x) for x in angles]
    return {
        "prediction": np.stack([s.prediction for s in steps]),
        "step_error": np.array([s.step_error for s in steps]),
        "error": np.array([s.error for s in steps]),
        "kl": np.array([s.kl for s in steps]),
    }
