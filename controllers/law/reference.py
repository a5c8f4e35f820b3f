"""The reference implementation of the control law: one small numpy class per equation, run
one after the other. It is the readable definition the fast path is held to."""

from __future__ import annotations

import numpy as np

from torobo.controllers.errors import NonFiniteTargetError
from torobo.controllers.law.assist import TorqueAssist
from torobo.controllers.law.excess_filter import ExcessFilter, ExcessTorque
from torobo.controllers.law.fusion import GainFusion
from torobo.controllers.law.law import LawOutput, LawParams
from torobo.controllers.law.limiter import LimiterStats, SafetyLimiter
from torobo.controllers.law.pid import Pid
from torobo.controllers.law.resonance import ResonanceDamper


class ReferenceLaw:
    """`ExcessFilter`, `GainFusion`, `SafetyLimiter` and `Pid`, with the `TorqueAssist` and
    the `ResonanceDamper` in the PID's feed-forward, built from `params` (see `ControlLaw` for
    `reset` and `step`).

    Args:
        params: the law's parameters.
    """

    def __init__(self, params: LawParams) -> None:
        p = self.params = params
        self.excess_filter = ExcessFilter(p.threshold, p.alpha, p.e_max)
        self.fusion = GainFusion(p.k_r, p.k_p, p.planner_indices, p.home)
        self.limiter = SafetyLimiter(
            p.lower, p.upper, p.margin, p.max_speed, p.max_tracking_error, p.dt, p.joint_names
        )
        self.pid = Pid(
            p.kp,
            p.ki,
            p.kd,
            p.i_limit,
            p.torque_limit,
            p.dt,
            p.derivative_cutoff_hz,
            p.derivative_scale(),
            p.planner_damping(),
        )
        n, i = p.n_joints, p.planner_indices
        # LawParams fills the optional per-planner-joint arrays with zeros
        assert p.assist is not None
        assert p.assist_limit is not None
        assert p.resonance_gain is not None
        self.assist = TorqueAssist(p.assist, p.assist_limit, i, n)
        self.resonance = ResonanceDamper(
            p.resonance_gain, p.resonance_hz, p.resonance_q, p.dt, i, n
        )
        self._reference_velocity = np.zeros(n)

    @property
    def stats(self) -> LimiterStats:
        return self.limiter.stats

    def reset(self, q: np.ndarray) -> None:
        self.excess_filter.reset()
        self.pid.reset()
        self.resonance.reset()
        self.limiter.reset(q)

    def step(
        self,
        raw: np.ndarray,
        q: np.ndarray,
        dq: np.ndarray,
        theta_bar: np.ndarray,
        feedforward: np.ndarray | None,
        *,
        theta_bar_velocity: np.ndarray | None = None,
        limit_only: bool = False,
        hold: np.ndarray | None = None,
    ) -> LawOutput:
        excess = ExcessTorque(raw, *self.excess_filter.update(raw))
        target_raw = self.fusion.target(q, theta_bar, excess.filtered) if hold is None else hold
        try:
            target = self.limiter.limit(target_raw, q)
        except NonFiniteTargetError as exc:
            raise NonFiniteTargetError(str(exc), exc.joint, excess, target_raw) from None
        damping = self.resonance.torque(dq)  # the band-pass runs every tick, also in a hold
        if limit_only:
            return LawOutput(excess, target_raw, target, None)
        model = damping if hold is not None else damping + self.assist.torque(excess.filtered)
        if feedforward is not None:
            model += feedforward
        velocity = None
        if theta_bar_velocity is not None and hold is None:
            velocity = self._reference_velocity
            velocity[self.params.planner_indices] = theta_bar_velocity
        torque = self.pid.update(target, q, dq, model, velocity, hold=hold is not None)
        return LawOutput(excess, target_raw, target, torque)
