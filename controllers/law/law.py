"""The control half of a tick as one law, its parameters and its output.

One step: the excess torque's deadband and time filter (Eq. ExcessTorque), the target law
(Eq. target joint angle), the safety limiter and the PID. Two implementations follow the
`ControlLaw` protocol, both built from the one frozen `LawParams`: `ReferenceLaw`
(`reference.py`, one small numpy class per equation) and `FastLaw` (`fast.py`, one compiled
kernel doing the same arithmetic); tests hold the two equal tick by tick.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from torobo.controllers.errors import ControlSettingError
from torobo.controllers.law.assist import check_assist
from torobo.controllers.law.excess_filter import ExcessTorque, check_filter_settings
from torobo.controllers.law.fusion import check_gains
from torobo.controllers.law.limiter import LimiterStats, check_margin

# The per-joint arrays, with what one value is (for messages).
_PER_JOINT = {
    "threshold": "thresholds",
    "home": "home angles",
    "lower": "lower limits",
    "upper": "upper limits",
    "max_speed": "speed limits",
    "kp": "kp gains",
    "ki": "ki gains",
    "kd": "kd gains",
    "i_limit": "integral bounds",
    "torque_limit": "torque limits",
}
# The per-planner-joint arrays of the interaction terms, with their defaults (off).
_PER_PLANNER_JOINT = ("assist", "assist_limit", "damping", "resonance_gain")


@dataclass(frozen=True)
class LawParams:
    """Every parameter of the law. Arrays are per joint in config order unless said; they are
    stored read-only.

    Args:
        joint_names: the joints, config order (for messages).
        dt: control period [s].
        threshold: deadband tau_th [N m].
        alpha: decay of the time filter per tick, in [0, 1).
        e_max: saturation of the filtered excess torque [N m].
        planner_indices: config-order index of each planner joint, planner order.
        k_r: gain on the planner's intended move [1], planner order.
        k_p: gain on the filtered excess torque [rad/(N m)], planner order.
        home: home posture, the target of every joint the planner does not drive [rad].
        lower, upper: position limits [rad].
        margin: distance the targets keep inside the limits [rad].
        max_speed: largest speed of a target [rad/s].
        max_tracking_error: largest distance of a target from the measured position [rad].
        kp, ki, kd: PID gains [N m/rad, N m/(rad s), N m s/rad].
        i_limit: bound of the integral torque [N m].
        torque_limit: bound of the commanded torque [N m].
        derivative_cutoff_hz: corner of the low-pass on the velocity of the derivative term
            [Hz].
        assist: the torque feed-forward of the filtered excess torque, c [1], planner order
            (`TorqueAssist`); assist_limit: its bound [N m], planner order.
        damping: velocity damping b of the planner joints that k_r does not scale
            [N m s/rad], planner order (`Pid`).
        resonance_gain, resonance_hz, resonance_q: the band-pass velocity damping of the
            planner joints [N m s/rad], its centre [Hz] and quality factor
            (`ResonanceDamper`).

    Raises:
        ControlSettingError: arrays of the wrong length, or settings the filter or the
            limiter cannot work with.
    """

    joint_names: tuple[str, ...]
    dt: float
    threshold: np.ndarray
    alpha: float
    e_max: float
    planner_indices: np.ndarray
    k_r: np.ndarray
    k_p: np.ndarray
    home: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    margin: float
    max_speed: np.ndarray
    max_tracking_error: float
    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    i_limit: np.ndarray
    torque_limit: np.ndarray
    derivative_cutoff_hz: float
    assist: np.ndarray | None = None
    assist_limit: np.ndarray | None = None
    damping: np.ndarray | None = None
    resonance_gain: np.ndarray | None = None
    resonance_hz: float = 10.0
    resonance_q: float = 1.0

    def __post_init__(self) -> None:
        for name in _PER_PLANNER_JOINT:
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(len(self.planner_indices)))
        for name in ("planner_indices", "k_r", "k_p", *_PER_JOINT, *_PER_PLANNER_JOINT):
            array = np.array(getattr(self, name), np.int64 if name == "planner_indices" else float)
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        n = len(self.joint_names)
        for name, what in _PER_JOINT.items():
            if getattr(self, name).shape != (n,):
                raise ControlSettingError(
                    f"the law has {getattr(self, name).size} {what} for {n} joints"
                )
        check_filter_settings(self.threshold, self.alpha, self.e_max)
        check_gains(self.k_r, self.k_p, self.planner_indices)
        for name in _PER_PLANNER_JOINT:
            if getattr(self, name).shape != self.planner_indices.shape:
                raise ControlSettingError(
                    f"the law has {getattr(self, name).size} {name} values for "
                    f"{self.planner_indices.size} planner joints"
                )
        assert self.assist is not None  # filled above, as the next
        assert self.assist_limit is not None
        check_assist(self.assist, self.assist_limit)
        check_margin(self.lower, self.upper, self.margin, self.joint_names)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def derivative_scale(self) -> np.ndarray:
        """s of the PID's derivative term per joint, config order: k_r on the planner joints,
        1 elsewhere (`Pid`)."""
        scale = np.ones(self.n_joints)
        scale[self.planner_indices] = self.k_r
        return scale

    def planner_damping(self) -> np.ndarray:
        """b per joint, config order: `damping` on the planner joints, 0 elsewhere."""
        out = np.zeros(self.n_joints)
        out[self.planner_indices] = self.damping
        return out


class LawOutput(NamedTuple):
    """One step of the law, arrays in config order.

    Args:
        excess: the excess torque at each stage [N m].
        target_raw: the target law's output (or the hold targets) [rad].
        target: the safe target [rad].
        torque: the PID's torque command [N m]; None when only the targets were computed.
    """

    excess: ExcessTorque
    target_raw: np.ndarray
    target: np.ndarray
    torque: np.ndarray | None


class ControlLaw(Protocol):
    """What the loop runs every tick: `ReferenceLaw` or `FastLaw`, equal in every output."""

    params: LawParams
    stats: LimiterStats  # ticks in which the limiter changed each joint's target, per rule

    def reset(self, q: np.ndarray) -> None:
        """Start afresh: filters and integral empty, the limiter from the measured position
        `q` [rad]."""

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
        """One tick from the raw excess torque [N m], the measured position [rad] and
        velocity [rad/s], the planner reference [rad, planner order] and its velocity
        [rad/s, planner order; None: at rest], and the model torque to feed forward [N m]
        (gravity, and the reference's inertia; or None). `hold` (targets of all joints [rad])
        replaces the target law, as in the loop's stop phase, and turns the torque assist off;
        with `limit_only` the PID is not run.

        Raises:
            NonFiniteTargetError: a non-finite target, carrying this step's excess torque and
                raw target.
        """
