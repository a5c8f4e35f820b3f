"""The fast implementation of the control law: the deadband and time filter (Eq.
ExcessTorque), the target law (Eq. target joint angle), the safety limiter and the PID with its
feed-forward (the torque assist, the resonance damping, the model torque) in one compiled
kernel.

Run one after the other, the reference classes (`reference.py`) cost about forty numpy calls
per tick (about 15 us for 20 joints); this kernel does the same arithmetic, operation for
operation, in one call of about 1 us. It is built from the same `LawParams` and keeps its own
state; tests hold the two equal tick by tick (tests/controllers/test_law.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from torobo.compiling import announced
from torobo.controllers.errors import NonFiniteTargetError
from torobo.controllers.law.excess_filter import ExcessTorque
from torobo.controllers.law.law import LawOutput, LawParams
from torobo.controllers.law.limiter import LimiterStats
from torobo.controllers.law.resonance import band_pass
from torobo.estimators.filters import FirstOrderLowpass

# Rows of the parameter matrix `par` (one column per joint, config order).
_THRESHOLD, _E_MAX, _HOME, _K_R, _K_P, _PLANNER = 0, 1, 2, 3, 4, 5
_MAX_STEP, _MAX_ERROR, _LOWER, _UPPER = 6, 7, 8, 9
_KP, _KD_SCALED, _KI_DT, _I_LIMIT, _TORQUE_LIMIT, _VELOCITY_A = 10, 11, 12, 13, 14, 15
_DAMPING_LAW, _DAMPING_HOLD, _ASSIST, _ASSIST_LIMIT, _RESONANCE = 16, 17, 18, 19, 20
# Rows of the state matrix `st`.
_FILTERED, _PREVIOUS, _VELOCITY, _INTEGRAL = 0, 1, 2, 3
_BP_X0, _BP_X1, _BP_Y0, _BP_Y1 = 4, 5, 6, 7  # the band-pass's last inputs and outputs
# Rows of the output matrix `out`.
_E, _E_FILTERED, _TARGET_RAW, _TARGET, _TORQUE, _MODEL = 0, 1, 2, 3, 4, 5


@numba.njit(cache=True)
def _kernel(raw, q, dq, feedforward, theta_bar, velocity, par, bp, st, out, counts, flags, alpha):
    """One tick. flags: [started, integrates, feedforward, limit_only, hold, velocity]; with
    hold, the target law is replaced by the targets in `theta_bar` (full length). `velocity`
    is the planner reference's velocity (full length, zero off the planner joints), `bp` the
    band-pass (b0, b1, b2, a1, a2). Returns the index of the first joint with a non-finite
    target, or -1. Mirrors the reference classes."""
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
        out[_E, i] = e
        out[_E_FILTERED, i] = f
        # GainFusion
        if flags[4] != 0:
            t = theta_bar[i]
        elif par[_PLANNER, i] != 0.0:
            theta = q[i]
            t = par[_K_R, i] * (theta_bar[i] - theta) + par[_K_P, i] * f + theta
        else:
            t = par[_HOME, i]
        out[_TARGET_RAW, i] = t
    for i in range(n):
        if not math.isfinite(out[_TARGET_RAW, i]):
            return i
    for i in range(n):
        # SafetyLimiter: speed, tracking, range
        t = out[_TARGET_RAW, i]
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
        out[_TARGET, i] = ranged
    hold = flags[4] != 0
    for i in range(n):
        # ResonanceDamper (every tick), TorqueAssist (not in a hold): the PID's feed-forward
        r = 0.0
        if par[_PLANNER, i] != 0.0:
            v = dq[i]
            y = bp[0] * v + bp[1] * st[_BP_X0, i] + bp[2] * st[_BP_X1, i]
            y = y - bp[3] * st[_BP_Y0, i] - bp[4] * st[_BP_Y1, i]
            st[_BP_X1, i] = st[_BP_X0, i]
            st[_BP_X0, i] = v
            st[_BP_Y1, i] = st[_BP_Y0, i]
            st[_BP_Y0, i] = y
            r = -par[_RESONANCE, i] * y
        if not hold:
            lim = par[_ASSIST_LIMIT, i]
            a = par[_ASSIST, i] * out[_E_FILTERED, i]
            r = r + min(max(a, -lim), lim)
        out[_MODEL, i] = r
    if flags[3] != 0:
        return -1
    for i in range(n):
        # Pid
        error = out[_TARGET, i] - q[i]
        u = par[_KP, i] * error
        if started:
            y = st[_VELOCITY, i]
            y += par[_VELOCITY_A, i] * (dq[i] - y)
        else:
            y = dq[i]
        st[_VELOCITY, i] = y
        u -= (par[_DAMPING_HOLD, i] if hold else par[_DAMPING_LAW, i]) * y
        if flags[5] != 0 and not hold:
            u += par[_KD_SCALED, i] * velocity[i]
        m = out[_MODEL, i]
        if flags[2] != 0:
            m += feedforward[i]
        u += m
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
        out[_TORQUE, i] = u
    return -1


class FastLaw:
    """The kernel with its parameters and state (see `ControlLaw` for `reset` and `step`).

    Args:
        params: the law's parameters.
    """

    def __init__(self, params: LawParams) -> None:
        p = self.params = params
        n = p.n_joints
        par = np.zeros((21, n))
        par[_THRESHOLD] = p.threshold
        par[_E_MAX] = p.e_max
        par[_HOME] = p.home
        par[_K_R, p.planner_indices] = p.k_r
        par[_K_P, p.planner_indices] = p.k_p
        par[_PLANNER, p.planner_indices] = 1.0
        par[_MAX_STEP] = p.max_speed * p.dt
        par[_MAX_ERROR] = p.max_tracking_error
        par[_LOWER] = p.lower + p.margin
        par[_UPPER] = p.upper - p.margin
        kd_scaled = p.kd * p.derivative_scale()
        par[_KP], par[_KD_SCALED], par[_KI_DT] = p.kp, kd_scaled, p.ki * p.dt
        par[_I_LIMIT], par[_TORQUE_LIMIT] = p.i_limit, p.torque_limit
        par[_VELOCITY_A] = FirstOrderLowpass.gain(p.derivative_cutoff_hz, p.dt)
        par[_DAMPING_LAW] = kd_scaled + p.planner_damping()
        par[_DAMPING_HOLD] = p.kd + p.planner_damping()
        par[_ASSIST, p.planner_indices] = p.assist
        par[_ASSIST_LIMIT, p.planner_indices] = p.assist_limit
        par[_RESONANCE, p.planner_indices] = p.resonance_gain
        b, a = band_pass(p.resonance_hz, p.resonance_q, p.dt)
        self._band_pass = np.array([b[0], b[1], b[2], a[1], a[2]])
        self._params = par
        self._state = np.zeros((8, n))
        self._out = np.zeros((6, n))
        self._theta_bar = np.zeros(n)
        self._velocity = np.zeros(n)
        self._alpha = float(p.alpha)
        self._flags = np.array([0, int(np.any(p.ki > 0)), 0, 0, 0, 0], dtype=np.int64)
        self._counts = np.zeros((3, n), dtype=np.int64)  # rows: range, speed, tracking
        self.stats = LimiterStats(*self._counts)
        self._zero = np.zeros(n)
        self._compile()

    def _compile(self) -> None:
        """Compile (or load from the cache) before the loop starts, never in its first tick:
        for the readings q, dq as robots hand them over, writable or read-only (MuJoCo's)."""
        z = np.zeros(self._params.shape[1])
        frozen = z.copy()
        frozen.flags.writeable = False
        with announced("the control law's kernel"):
            for q in (z, frozen):
                _kernel(
                    z,
                    q,
                    q,
                    z,
                    z,
                    z,
                    self._params,
                    self._band_pass,
                    self._state.copy(),
                    self._out.copy(),
                    self._counts.copy(),
                    self._flags.copy(),
                    self._alpha,
                )

    def reset(self, q: np.ndarray) -> None:
        self._state[:] = 0.0
        self._state[_PREVIOUS] = q
        self._flags[0] = 0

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
        if hold is None:
            self._theta_bar[self.params.planner_indices] = theta_bar
        else:
            self._theta_bar[:] = hold
        if theta_bar_velocity is not None:
            self._velocity[self.params.planner_indices] = theta_bar_velocity
        self._flags[2] = int(feedforward is not None)
        self._flags[3] = int(limit_only)
        self._flags[4] = int(hold is not None)
        self._flags[5] = int(theta_bar_velocity is not None)
        j = _kernel(
            raw,
            q,
            dq,
            self._zero if feedforward is None else feedforward,
            self._theta_bar,
            self._velocity,
            self._params,
            self._band_pass,
            self._state,
            self._out,
            self._counts,
            self._flags,
            self._alpha,
        )
        self._flags[0] = 1
        out = self._out.copy()
        excess = ExcessTorque(raw, out[_E], out[_E_FILTERED])
        if j >= 0:
            name, value = self.params.joint_names[j], out[_TARGET_RAW, j]
            raise NonFiniteTargetError(
                f"the target of {name} is {value}", j, excess, out[_TARGET_RAW]
            )
        return LawOutput(
            excess, out[_TARGET_RAW], out[_TARGET], None if limit_only else out[_TORQUE]
        )
