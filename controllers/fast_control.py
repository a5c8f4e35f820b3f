"""Fast path of the control half of a tick: the deadband and time filter (Eq. ExcessTorque),
the target law (Eq. target joint angle), the safety limiter and the PID in one compiled
kernel.

The reference implementation is the objects themselves (`ExcessFilter`, `GainFusion`,
`SafetyLimiter`, `Pid`), one small numpy class each. Run one after the other they cost about
forty numpy calls per tick (about 15 us for 20 joints); this kernel does the same arithmetic,
operation for operation, in one call of about 1 us. It is built from the reference objects'
parameters, keeps its own state, and tests hold the two paths equal tick by tick
(tests/test_fast_control.py). `ControlLoop(fast=False)` runs the reference.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from torobo.controllers.errors import NonFiniteTargetError
from torobo.controllers.fusion import GainFusion
from torobo.controllers.limiter import LimiterStats, SafetyLimiter
from torobo.controllers.pid import Pid
from torobo.estimators.excess_filter import ExcessFilter

# Rows of the parameter matrix `par` (one column per joint, config order).
_THRESHOLD, _E_MAX, _HOME, _K_R, _K_P, _PLANNER = 0, 1, 2, 3, 4, 5
_MAX_STEP, _MAX_ERROR, _LOWER, _UPPER = 6, 7, 8, 9
_KP, _KD, _KI_DT, _I_LIMIT, _TORQUE_LIMIT, _VELOCITY_A = 10, 11, 12, 13, 14, 15
# Rows of the state matrix `st`.
_FILTERED, _PREVIOUS, _VELOCITY, _INTEGRAL = 0, 1, 2, 3
# Rows of the output matrix `out`.
OUT_E, OUT_E_FILTERED, OUT_TARGET_RAW, OUT_TARGET, OUT_TORQUE = 0, 1, 2, 3, 4


@numba.njit(cache=True)
def _kernel(raw, q, dq, gravity, theta_bar, par, st, out, counts, flags, alpha):
    """One tick. flags: [started, integrates, feedforward, limit_only, hold]; with hold, the
    target law is replaced by the targets in `theta_bar` (full length). Returns the index of
    the first joint with a non-finite target, or -1. Mirrors the reference classes."""
    n = q.shape[0]
    started = flags[0] != 0
    for i in range(n):
        # ExcessFilter: deadband, then time filter and saturation
        x = raw[i]
        th = par[_THRESHOLD, i]
        inside = max(x, -th)
        inside = min(inside, th)
        e = x - inside
        f = alpha * st[_FILTERED, i] + e if started and alpha != 0.0 else e
        bound = par[_E_MAX, i]
        f = min(f, bound)
        f = max(f, -bound)
        st[_FILTERED, i] = f
        out[OUT_E, i] = e
        out[OUT_E_FILTERED, i] = f
        # GainFusion
        if flags[4] != 0:
            t = theta_bar[i]
        elif par[_PLANNER, i] != 0.0:
            theta = q[i]
            t = par[_K_R, i] * (theta_bar[i] - theta) + par[_K_P, i] * f + theta
        else:
            t = par[_HOME, i]
        out[OUT_TARGET_RAW, i] = t
    for i in range(n):
        if not math.isfinite(out[OUT_TARGET_RAW, i]):
            return i
    for i in range(n):
        # SafetyLimiter: speed, tracking, range
        t = out[OUT_TARGET_RAW, i]
        prev = st[_PREVIOUS, i]
        step = par[_MAX_STEP, i]
        safe = max(t, prev - step)
        safe = min(safe, prev + step)
        if safe != t:
            counts[1, i] += 1
        err = par[_MAX_ERROR, i]
        tracked = max(safe, q[i] - err)
        tracked = min(tracked, q[i] + err)
        if tracked != safe:
            counts[2, i] += 1
        ranged = max(tracked, par[_LOWER, i])
        ranged = min(ranged, par[_UPPER, i])
        if ranged != tracked:
            counts[0, i] += 1
        st[_PREVIOUS, i] = ranged
        out[OUT_TARGET, i] = ranged
    if flags[3] != 0:
        return -1
    for i in range(n):
        # Pid
        error = out[OUT_TARGET, i] - q[i]
        u = par[_KP, i] * error
        if started:
            y = st[_VELOCITY, i]
            y += par[_VELOCITY_A, i] * (dq[i] - y)
        else:
            y = dq[i]
        st[_VELOCITY, i] = y
        u -= par[_KD, i] * y
        if flags[2] != 0:
            u += gravity[i]
        if flags[1] != 0:
            lim = par[_I_LIMIT, i]
            integral = st[_INTEGRAL, i] + par[_KI_DT, i] * error
            integral = min(max(integral, -lim), lim)
            unclipped = u + integral
            if not (abs(unclipped) > par[_TORQUE_LIMIT, i] and error * unclipped > 0):
                st[_INTEGRAL, i] = integral
            u += st[_INTEGRAL, i]
        u = min(u, par[_TORQUE_LIMIT, i])
        u = max(u, -par[_TORQUE_LIMIT, i])
        out[OUT_TORQUE, i] = u
    return -1


class FastControl:
    """The kernel, with parameters taken from the reference objects.

    Args:
        excess_filter: deadband and time filter (its threshold array per joint).
        fusion: the target law.
        limiter: the safety limiter; its `stats` are updated by this path too.
        pid: the PID.
        feedforward: whether a gravity torque is added to the PID.
    """

    def __init__(
        self,
        excess_filter: ExcessFilter,
        fusion: GainFusion,
        limiter: SafetyLimiter,
        pid: Pid,
        feedforward: bool,
    ) -> None:
        n = len(fusion.home)
        par = np.zeros((16, n))
        par[_THRESHOLD] = excess_filter.threshold
        par[_E_MAX] = excess_filter.e_max
        par[_HOME] = fusion.home
        par[_K_R, fusion.indices] = fusion.k_r
        par[_K_P, fusion.indices] = fusion.k_p
        par[_PLANNER, fusion.indices] = 1.0
        par[_MAX_STEP] = limiter.max_step
        par[_MAX_ERROR] = limiter.max_tracking_error
        par[_LOWER] = limiter.lower
        par[_UPPER] = limiter.upper
        par[_KP], par[_KD], par[_KI_DT] = pid.kp, pid.kd, pid.ki * pid.dt
        par[_I_LIMIT], par[_TORQUE_LIMIT] = pid.i_limit, pid.torque_limit
        par[_VELOCITY_A] = pid.velocity_filter.a
        self._params = par
        self._state = np.zeros((4, n))
        self.out = np.zeros((5, n))
        self._theta_bar = np.zeros(n)
        self._indices = fusion.indices
        self._alpha = float(excess_filter.alpha)
        self._flags = np.array([0, int(np.any(pid.ki > 0)), int(feedforward), 0, 0], dtype=np.int64)
        self._counts = np.zeros((3, n), dtype=np.int64)  # the limiter's stats share it
        self._counts[:] = [limiter.stats.range, limiter.stats.speed, limiter.stats.tracking]
        limiter.stats = LimiterStats(*self._counts)
        self.stats = limiter.stats
        self._names = limiter.joint_names
        self._zero = np.zeros(n)
        self._compile()

    def _compile(self) -> None:
        """Compile (or load from the cache) before the loop starts, never in its first tick."""
        counts = self._counts.copy()
        z = np.zeros(self._params.shape[1])
        _kernel(
            z,
            z,
            z,
            z,
            z,
            self._params,
            self._state.copy(),
            self.out.copy(),
            counts,
            self._flags.copy(),
            self._alpha,
        )

    def reset(self, q: np.ndarray) -> None:
        """Start afresh, the limiter from the measured position `q` [rad]."""
        self._state[:] = 0.0
        self._state[_PREVIOUS] = q
        self._flags[0] = 0

    def step(
        self,
        raw: np.ndarray,
        q: np.ndarray,
        dq: np.ndarray,
        theta_bar: np.ndarray,
        gravity: np.ndarray | None,
        limit_only: bool = False,
        hold: np.ndarray | None = None,
    ) -> np.ndarray:
        """One tick from the raw excess torque [N m], position [rad], velocity [rad/s], the
        planner output [rad, planner order] and the gravity torque [N m] (or None). With
        `hold` (targets of all joints [rad]) the target law is bypassed, as in the loop's
        stop phase. Returns the output rows (`OUT_*`: e, e~, target_raw, target, torque);
        with `limit_only` the torque row is not computed. Raises NonFiniteTargetError like
        the limiter."""
        if hold is None:
            self._theta_bar[self._indices] = theta_bar
        else:
            self._theta_bar[:] = hold
        self._flags[3] = int(limit_only)
        self._flags[4] = int(hold is not None)
        j = _kernel(
            raw,
            q,
            dq,
            self._zero if gravity is None else gravity,
            self._theta_bar,
            self._params,
            self._state,
            self.out,
            self._counts,
            self._flags,
            self._alpha,
        )
        self._flags[0] = 1
        if j >= 0:
            value = self.out[OUT_TARGET_RAW, j]
            raise NonFiniteTargetError(f"the target of {self._names[j]} is {value}", joint=j)
        return self.out
