"""The simulated experimenter: a person holding both robot hands through spring-dampers.

Part of the simulated world, not of the robot's stack (the stack only feels its forces, as it
would feel a person's). Each hand of the experimenter is coupled to a robot hand site
(`left_arm/hand`, `right_arm/hand`) by a spring-damper evaluated every physics step
(`MujocoRobot.add_wrench_hook`); it applies a force only, no torque:

    F = clip_norm(K (x_a - x_h) + D (v_a - v_h), F_max)                 # Eq. HandCoupling

with x_h, v_h the robot hand site's world position [m] and linear velocity [m/s], x_a, v_a the
experimenter's own hand (the anchor), K [N/m], D [N s/m], F_max [N] per hand (`HandImpedance`).
F is the force on the robot's hand, world frame: the robot's hand is pulled toward the anchor.

Behaviours, switchable at any simulated time:

- follow: the experimenter's hands go along with the robot's: x_a = x_h, v_a = v_h, F = 0.
- guide: the anchor moves along a Cartesian path of both hands (`CartesianPath`: samples every
  planner period, cubic Hermite interpolation, v_a its time derivative). The switch is blended
  by a grip weight w(t) in [0, 1] that rises from 0 to 1 over `blend_time` when guidance
  begins and falls back to 0 when it is released (smoothstep, `Eq. GripBlend`):

      x_a = x_h + w (p - x_h),   v_a = v_h + w (v_p - v_h)
      so F = clip_norm(w [K (p - x_h) + D (v_p - v_h)], F_max)

  with p, v_p the path's position and velocity. Equivalently, the experimenter firms up its
  grip: its impedance ramps from (0, 0) to (K, D) around the path. The force is continuous
  whenever the hands move continuously, also when guidance starts mid-motion. During the ramps
  v_a is not the derivative of x_a (the dw/dt (p - x_h) term is left out: the ramp itself pulls
  nowhere); at w = 0 and w = 1 it is. After the path's last sample the anchor holds that
  point (the interpolation arrives there at zero velocity) until `follow()` releases, or, with
  `release_at_end`, the release starts by itself at the path's end.

Default impedance (per hand): K = 300 N/m, D = 15 N s/m, F_max = 40 N (see `HandImpedance`).

Ground truth: the forces of the last physics step (per hand, world frame, N), anchors, hand
positions, grip and mode (`forces`, `anchors`, ... and `values()` with the column layout of
`SIGNALS`, for a control loop's per-tick recording).

Hand paths of joint trajectories: `HandKinematics` (forward kinematics on its own MjData).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from torobo.compiling import announced, compile_for
from torobo.hal.config import HalConfig
from torobo.hal.errors import ConfigError, ExperimenterError, SimulationRequestError
from torobo.hal.mujoco import grip_kernel as kernel
from torobo.hal.mujoco.backend import MujocoRobot
from torobo.hal.mujoco.effort import Cocontraction, Effort
from torobo.hal.mujoco.guidance import Guidance, Mode
from torobo.hal.mujoco.hand_state import HandState
from torobo.hal.mujoco.perturbation import AppliedWrench, Perturbation
from torobo.hal.mujoco.reference_grip import HandSpring, ReferenceGrip
from torobo.hal.mujoco.rotations import rotation_matrix, rotation_vector

HANDS: tuple[str, str] = ("left_arm/hand", "right_arm/hand")
"""The robot hand sites the experimenter holds; axis 1 of every (…, 2, 3) array, in this order."""

PLANNER_PERIOD = 0.1
"""Default sample period of a hand path [s]: one planner step (10 Hz; a 20-step cycle is 2 s)."""

DEFAULT_BLEND_TIME = 0.2
"""Default duration of the grip ramps [s] at the start and the release of guidance."""

_HAND_AXES = tuple(f"{hand}.{axis}" for hand in HANDS for axis in "xyz")

SIGNALS: tuple[tuple[str, str, tuple[str, ...] | None], ...] = (
    ("experimenter.force", "N", _HAND_AXES),
    ("experimenter.torque", "N m", _HAND_AXES),
    ("experimenter.anchor", "m", _HAND_AXES),
    ("experimenter.hand", "m", _HAND_AXES),
    ("experimenter.saturated", "1", HANDS),
    ("experimenter.grip", "1", None),
    ("experimenter.mode", "code", None),
    ("experimenter.stiffness", "N/m", HANDS),
)
"""What `Experimenter.values()` returns, as (name, unit, column labels or None for one column):
per hand and axis (left x, y, z, right x, y, z) the force [N] and torque [N m] on the robot
hand, the anchor and the hand site position [m]; per hand whether the force limit clipped the
force (0/1); the grip weight w; the mode (`Mode` code); per hand the grip's stiffness K [N/m]
(the relaxed one, or as the effort raised it). All of the last physics step. A control loop's
recorder signal is `Signal(*entry)` of each entry."""


def _real(value: object, what: str, unit: str, bound: str = "") -> float:
    """`value` as a float if it is a finite real satisfying `bound` ("", ">= 0" or "> 0"),
    else an ExperimenterError saying what is wrong."""
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if ok:
        value = float(value)
        ok = math.isfinite(value) and {"": True, ">= 0": value >= 0, "> 0": value > 0}[bound]
    if not ok:
        wanted = " ".join(filter(None, ("a finite number", bound, unit)))
        raise ExperimenterError(f"experimenter: {what} must be {wanted}, got {value!r}")
    return value


@dataclass(frozen=True)
class HandImpedance:
    """The spring-damper of one experimenter hand.

    Args:
        stiffness: K [N/m]. Default 300 N/m: postural hand stiffness of relaxed human subjects
            is of the order of a few hundred N/m (Mussa-Ivaldi, Hogan & Bizzi 1985, J. Neurosci.
            5:2732, horizontal-plane stiffness ellipses measured by small hand displacements;
            the value is direction- and posture-dependent, and grows with co-contraction).
        damping: D [N s/m]. Default 15 N s/m: hand viscosity during maintained posture is of
            the order of 10 N s/m (Tsuji, Morasso, Goto & Ito 1995, Biol. Cybern. 72:475), and
            15 N s/m is what a damping proportional to stiffness, B = 0.05 s x K, gives at
            300 N/m (the ratio of the arm model of Selen, Franklin & Wolpert 2009, J. Neurosci.
            29:12606).
        force_limit: F_max [N], the largest force per hand. Default 40 N: our choice of a firm
            but comfortable guiding pull of one hand, well below what an arm can exert; no
            source measured it for this task.
        rotational_stiffness: K_R [N m/rad] of the grip's hold on the hand's orientation,
            used when a path gives orientations. Default 8 N m/rad: our choice; a hand that
            grips another transmits torque as well as force, and the order of magnitude is
            that of the human wrist's stiffness, a few N m/rad relaxed and rising with
            co-contraction. It is what lets two hands set both a shoulder and an elbow: on
            Torobo those two move the hand along similar directions (at home their hand
            Jacobian columns are 25 degrees apart), so a grip on position alone leaves their
            split to the robot.
        rotational_damping: D_R [N m s/rad]; default 0.4, B = 0.05 s x K_R as for D.
        torque_limit: T_max [N m], the largest torque per hand; default 4 N m (our choice).
    """

    stiffness: float = 300.0
    damping: float = 15.0
    force_limit: float = 40.0
    rotational_stiffness: float = 8.0
    rotational_damping: float = 0.4
    torque_limit: float = 4.0

    def __post_init__(self) -> None:
        for name, unit, bound in (
            ("stiffness", "N/m", ">= 0"),
            ("damping", "N s/m", ">= 0"),
            ("force_limit", "N", "> 0"),
            ("rotational_stiffness", "N m/rad", ">= 0"),
            ("rotational_damping", "N m s/rad", ">= 0"),
            ("torque_limit", "N m", "> 0"),
        ):
            object.__setattr__(self, name, _real(getattr(self, name), name, unit, bound))


class CartesianPath:
    """A path of both hands in time: positions sampled every `step_period`, interpolated.

    Sample k is the hands' position at sim time `start_time + k step_period`. Between samples
    the path is a cubic Hermite spline with Catmull-Rom tangents (central differences; one-sided
    at the first sample, zero at the last), so position and velocity are continuous and the
    velocity is the exact derivative. Before `start_time` it rests at the first sample; from the
    last sample on it holds the last one (arriving there at zero velocity).

    With `orientations` the path also turns the hands: between samples the orientation turns
    about the fixed axis from one sample's to the next at a constant rate (slerp).

    Args:
        samples: (n_steps >= 1, 2, 3) world positions [m] of the hands (`HANDS` order, x y z).
        start_time: sim time [s] of sample 0 (may lie in the past: the path is then under way).
        step_period: time between samples [s], the planner period by default.
        orientations: (n_steps, 2, 3, 3) world orientations of the hands (rotation matrices,
            the hand sites' frames), or None.
    """

    def __init__(
        self,
        samples: np.ndarray,
        start_time: float,
        step_period: float = PLANNER_PERIOD,
        orientations: np.ndarray | None = None,
    ) -> None:
        p = np.array(samples, dtype=float)  # a copy: later changes by the caller do not leak in
        if p.ndim != 3 or p.shape[0] < 1 or p.shape[1:] != (2, 3):
            raise ExperimenterError(
                f"experimenter: a hand path must have shape (n_steps, 2, 3) (time, hand "
                f"{HANDS}, x y z) in m, got shape {p.shape}"
            )
        bad = np.argwhere(~np.isfinite(p))
        if bad.size:
            raise ExperimenterError(
                f"experimenter: the hand path has {len(bad)} NaN or inf values (first at step "
                f"{bad[0][0]}); give finite positions in m"
            )
        self.start_time = _real(start_time, "start_time", "s")
        self.step_period = _real(step_period, "step_period", "s", "> 0")
        self.samples = p
        self.samples.flags.writeable = False
        m = np.zeros_like(p)  # tangents, in m per step: one-sided, central, zero at the end
        if len(p) > 1:
            m[0] = p[1] - p[0]
            m[1:-1] = 0.5 * (p[2:] - p[:-2])
        self.tangents = m / self.step_period  # dp/dt at the samples [m/s]
        self.tangents.flags.writeable = False
        # Cubic Hermite segment k in s in [0, 1]: p(s) = c0 + c1 s + c2 s^2 + c3 s^3 with
        # p(0) = P_k, p(1) = P_k+1, p'(0) = m_k, p'(1) = m_k+1 (one array per segment, hands
        # and axes flattened to 6 columns, so one product evaluates position and velocity).
        p0, p1, m0, m1 = p[:-1], p[1:], m[:-1], m[1:]
        coefficients = np.stack(
            [p0, m0, 3 * (p1 - p0) - 2 * m0 - m1, 2 * (p0 - p1) + m0 + m1], axis=1
        )
        self._coefficients = coefficients.reshape(len(p) - 1, 4, 6)
        self.orientations = None if orientations is None else _rotations(orientations, p.shape)
        if self.orientations is not None:
            # per segment and hand: the rotation vector from one sample's frame to the next's
            turns = np.einsum("kaij,kalj->kail", self.orientations[1:], self.orientations[:-1])
            self._turns = np.array([[rotation_vector(r) for r in hands] for hands in turns])

    @property
    def end_time(self) -> float:
        """Sim time [s] of the last sample."""
        return self.start_time + (len(self.samples) - 1) * self.step_period

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] and velocity [m/s] of both hands at sim time `t` [s], each (2, 3)."""
        u = (t - self.start_time) / self.step_period
        last = len(self.samples) - 1
        if u <= 0.0 or u >= last:
            return self.samples[0 if u <= 0.0 else last].copy(), np.zeros((2, 3))
        k = min(int(u), last - 1)
        s = u - k
        powers = np.array([[1.0, s, s * s, s * s * s], [0.0, 1.0, 2.0 * s, 3.0 * s * s]])
        position, per_step = powers @ self._coefficients[k]  # p(s) and dp/ds
        return position.reshape(2, 3), per_step.reshape(2, 3) / self.step_period

    def turn_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Orientation (2, 3, 3) and angular velocity [rad/s] (2, 3) of both hands at sim time
        `t` [s]; the path must have orientations."""
        u = (t - self.start_time) / self.step_period
        last = len(self.samples) - 1
        if u <= 0.0 or u >= last:
            return self.orientations[0 if u <= 0.0 else last].copy(), np.zeros((2, 3))
        k = min(int(u), last - 1)
        turn = self._turns[k]
        frames = np.stack(
            [rotation_matrix((u - k) * turn[h]) @ self.orientations[k, h] for h in range(2)]
        )
        return frames, turn / self.step_period


def _rotations(orientations: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    r = np.array(orientations, dtype=float)
    if r.shape != (shape[0], 2, 3, 3) or not np.isfinite(r).all():
        raise ExperimenterError(
            f"experimenter: hand orientations must be finite rotation matrices of shape "
            f"({shape[0]}, 2, 3, 3) (one per path sample and hand), got shape {r.shape}"
        )
    gram = np.einsum("kaij,kalj->kail", r, r)
    if np.abs(gram - np.eye(3)).max() > 1e-6:
        raise ExperimenterError("experimenter: hand orientations must be rotation matrices")
    r.flags.writeable = False
    return r


class Experimenter:
    """A simulated person holding both hands of a simulated robot (see the module docstring).

    Attaches one spring-damper per hand to `robot` at construction (the robot must be
    connected); starts in follow mode (no force). All times are the robot's sim time [s].

    Args:
        robot: the connected MuJoCo robot.
        impedance: one `HandImpedance` for both hands, or a pair (left, right).
        blend_time: duration [s] of the grip ramps when guidance starts and when it is released
            (0: switch at once, with a force jump when the anchor is off the hand).
        effort: how the grip firms up while the robot lags and loosens when it shakes
            (`Effort`, Eq. Effort); None: the constant impedance of `impedance`.
        fast: both hands' per-physics-step work in one compiled kernel (`grip_kernel`, equal
            bit for bit); False: one Python spring-damper per hand (`reference_grip`), the
            reference.
    """

    def __init__(
        self,
        robot: MujocoRobot,
        impedance: HandImpedance | Sequence[HandImpedance] = HandImpedance(),
        *,
        blend_time: float = DEFAULT_BLEND_TIME,
        effort: Effort | None = None,
        fast: bool = True,
    ) -> None:
        if isinstance(impedance, HandImpedance):
            pair = (impedance, impedance)
        else:
            pair = tuple(impedance) if isinstance(impedance, Sequence) else ()
        if len(pair) != 2 or not all(isinstance(h, HandImpedance) for h in pair):
            raise ExperimenterError(
                "experimenter: impedance must be one HandImpedance or a pair (left, right), "
                f"got {impedance!r}"
            )
        self.impedance: tuple[HandImpedance, HandImpedance] = pair
        self._guidance = Guidance(_real(blend_time, "blend_time", "s", ">= 0"))
        self._robot = robot
        sites = _hand_sites(robot.model)
        self._kinematics: HandKinematics | None = None
        self._state = HandState()  # ground truth of the last physics step
        relaxed = np.array([h.stiffness for h in pair])
        self._cocontraction = (
            None if effort is None else Cocontraction(effort, relaxed, robot.model.opt.timestep)
        )
        self._grip_kernel = _Grip(self, robot, sites) if fast else None
        if self._grip_kernel is not None:
            self._handles: list[Perturbation] = [robot.add_perturbation(self._grip_kernel)]
        else:
            grip = ReferenceGrip(self._state, self._guidance, pair, self._cocontraction)
            self._handles = [
                robot.add_wrench_hook(HandSpring(grip, i, sid), site=name)
                for i, (name, sid) in enumerate(zip(HANDS, sites, strict=True))
            ]

    @property
    def blend_time(self) -> float:
        """Duration [s] of the grip ramps when guidance starts and when it is released."""
        return self._guidance.blend_time

    # -- behaviour -------------------------------------------------------------------------
    def guide(
        self,
        path: np.ndarray,
        start_time: float | None = None,
        *,
        step_period: float = PLANNER_PERIOD,
        release_at_end: bool = False,
        orientations: np.ndarray | None = None,
    ) -> CartesianPath:
        """Guide both hands along `path` from now on.

        Args:
            path: (n_steps, 2, 3) hand positions [m], world frame, `HANDS` order, sample k at
                sim time `start_time + k step_period` (e.g. `HandKinematics.path` of a pattern).
            start_time: sim time [s] of sample 0; default now. A past time phase-aligns: the
                path is then already under way, e.g. sample 0 at the start of the robot's
                current cycle. The grip ramps up from max(now, start_time) over `blend_time`.
            step_period: time between samples [s] (the planner period by default).
            release_at_end: start the release by itself at the last sample's time; otherwise
                the anchor holds the last sample until `follow()`.
            orientations: (n_steps, 2, 3, 3) hand orientations of the samples (e.g.
                `HandKinematics.orientations` of the same trajectory): the grip then also
                turns the hands, with the rotational impedance; None: force only.

        Returns the `CartesianPath` followed (its `end_time` says when the samples end).
        Raises ExperimenterError when not following (guide only from follow mode; after
        `follow()` the release takes `blend_time`, see `mode`).
        """
        if not self._handles:
            raise ExperimenterError("experimenter: guide() after detach(); make a new Experimenter")
        now = self._robot.time
        mode = self._guidance.update(now)
        if mode is not Mode.FOLLOW:
            raise ExperimenterError(
                f"experimenter: guide() at t = {now:.4f} s while in mode {mode.name.lower()}; "
                "call follow() and let the release end (mode follow) before guiding again"
            )
        start = now if start_time is None else start_time
        timed = CartesianPath(path, start, step_period, orientations)
        self._guidance.guide(timed, now, release_at_end)
        self._state.step_time = math.nan
        return timed

    def follow(self) -> None:
        """Release now: the grip ramps down to 0 over `blend_time`, then the experimenter
        follows the robot's hands (no force). No effect when already following or releasing."""
        now = self._robot.time
        if self._guidance.update(now) is Mode.GUIDE:
            self._guidance.release(now)
            self._state.step_time = math.nan

    def instrument(self, wrap) -> None:
        """Time the experimenter's work per physics step and its per-tick values as the part
        `experimenter`: `wrap(fn, part)` returns `fn` timed (`torobo bench session`)."""
        for handle in self._handles:
            handle.apply = wrap(handle.apply, "experimenter")
        self.values = wrap(self.values, "experimenter")

    def detach(self) -> None:
        """Let go of the robot for good: remove both spring-dampers (no force from now on)."""
        for handle in self._handles:
            self._robot.remove_perturbation(handle)
        self._handles = []
        self._guidance.stop()
        self._state.let_go()
        if self._grip_kernel is not None:
            self._grip_kernel.let_go()

    @property
    def mode(self) -> Mode:
        """The behaviour at the current sim time (what the next physics step does)."""
        return self._guidance.update(self._robot.time)

    @property
    def path(self) -> CartesianPath | None:
        """The path being guided along or released from; None when following."""
        self._guidance.update(self._robot.time)
        return self._guidance.path

    @property
    def kinematics(self) -> HandKinematics:
        """Forward kinematics of hand paths on the robot's model (its own scratch data)."""
        if self._kinematics is None:
            self._kinematics = HandKinematics(self._robot.config, self._robot.model)
        return self._kinematics

    # -- ground truth of the last physics step -----------------------------------------------
    @property
    def forces(self) -> np.ndarray:
        """(2, 3) force [N] on each robot hand, world frame, during the last physics step."""
        return self._state.force.copy()

    @property
    def torques(self) -> np.ndarray:
        """(2, 3) torque [N m] on each robot hand, world frame, during the last physics step
        (zero unless the path has orientations)."""
        return self._state.torque.copy()

    @property
    def anchors(self) -> np.ndarray:
        """(2, 3) anchor positions x_a = x_h + w (p - x_h) [m] (the experimenter's hands) of
        the last physics step; the hands themselves when following."""
        return self._state.anchors()

    @property
    def anchor_velocities(self) -> np.ndarray:
        """(2, 3) anchor velocities v_a = v_h + w (v_p - v_h) [m/s] of the last physics step."""
        return self._state.anchor_velocities()

    @property
    def hands(self) -> np.ndarray:
        """(2, 3) robot hand site positions x_h [m] at the last physics step."""
        return self._state.hand.copy()

    @property
    def hand_velocities(self) -> np.ndarray:
        """(2, 3) robot hand site linear velocities v_h [m/s] at the last physics step."""
        return self._state.hand_velocity.copy()

    @property
    def saturated(self) -> np.ndarray:
        """(2,) whether F_max clipped each hand's force in the last physics step."""
        return self._state.saturated.copy()

    @property
    def grip(self) -> float:
        """Grip weight w in [0, 1] of the last physics step."""
        return self._state.grip

    @property
    def mean_force(self) -> float:
        """The mean over both hands of the force's norm [N] in the last physics step."""
        if self._grip_kernel is not None:
            return float(self._grip_kernel.scalars[kernel.MEAN_FORCE])
        return float(np.linalg.norm(self._state.force, axis=1).mean())

    def values(self) -> dict[str, np.ndarray]:
        """The last physics step's ground truth by `SIGNALS` name (flat arrays, float64; the
        column order of each is its labels in `SIGNALS`). Called after a control period, it
        describes the forces that acted during that period's last physics step."""
        if self._grip_kernel is not None:
            return {name: v.copy() for name, v in self._grip_kernel.values.items()}
        s = self._state
        return {
            "experimenter.force": s.force.reshape(6).copy(),
            "experimenter.torque": s.torque.reshape(6).copy(),
            "experimenter.anchor": s.anchors().reshape(6),
            "experimenter.hand": s.hand.reshape(6).copy(),
            "experimenter.saturated": s.saturated.astype(float),
            "experimenter.grip": np.array(s.grip),
            "experimenter.mode": np.array(float(s.mode)),
            "experimenter.stiffness": self.stiffness,
        }

    @property
    def stiffness(self) -> np.ndarray:
        """(2,) the grip's stiffness K of each hand [N/m] in the last physics step."""
        if self._grip_kernel is not None:
            return self._grip_kernel.record[kernel.STIFFNESS : kernel.RECORD].copy()
        if self._cocontraction is None:
            return np.array([h.stiffness for h in self.impedance])
        return self._cocontraction.stiffness.copy()


def _hand_sites(model: mujoco.MjModel) -> list[int]:
    """The site id of each of `HANDS`; a model without them is an ExperimenterError."""
    sites = []
    for name in HANDS:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid < 0:
            known = [model.site(i).name for i in range(model.nsite)]
            raise ExperimenterError(
                f"experimenter: the model has no hand site `{name}` to hold (sites: "
                f"{', '.join(known) or 'none'}); add it to the MJCF"
            )
        sites.append(sid)
    return sites


class _Grip(Perturbation):
    """Both hands' spring-dampers as one perturbation: `grip_kernel.grip_step` once per physics
    step on preallocated arrays (`Experimenter(fast=True)`; `reference_grip` is the reference).

    The shared `HandState`'s arrays (`force`, `hand`, ...) are views of this one's, so the
    experimenter's properties read the same way in both modes."""

    def __init__(self, experimenter: Experimenter, robot: MujocoRobot, sites: list[int]) -> None:
        super().__init__(", ".join(f"wrench at site:{h}" for h in HANDS), robot.time, math.inf)
        model, data = robot.model, robot.data
        ids = np.zeros((2, 4 + model.nv), dtype=np.int64)  # site, body, root, n, dof chain
        for i, site in enumerate(sites):
            body = int(model.site_bodyid[site])
            chain = _dof_chain(model, body)
            ids[i, :4] = site, body, model.body_rootid[body], len(chain)
            ids[i, 4 : 4 + len(chain)] = chain
        names = ("stiffness", "damping", "force_limit", "rotational_stiffness")
        names += ("rotational_damping", "torque_limit")
        gains = np.array([[getattr(h, n) for n in names] for h in experimenter.impedance])
        self.record = np.zeros(kernel.RECORD)  # `values()`, SIGNALS order
        self.record[kernel.STIFFNESS : kernel.RECORD] = gains[:, 0]
        self.saturated = np.zeros(2, dtype=bool)
        self.state = np.zeros((4, 2, 3))  # hand velocity, path point, its velocity, spin
        self.scalars = np.array([math.nan, 0.0, 0.0, 0.0, 0.0])  # see grip_kernel
        frames = np.zeros((2, 3, 3))
        r = self.record
        self._hands = s = experimenter._state
        self._guidance = experimenter._guidance
        s.force = r[kernel.FORCE : kernel.TORQUE].reshape(2, 3)
        s.torque = r[kernel.TORQUE : kernel.ANCHOR].reshape(2, 3)
        s.hand = r[kernel.HAND : kernel.SATURATED].reshape(2, 3)
        s.saturated = self.saturated
        s.hand_velocity, s.target, s.target_velocity, s.target_spin = self.state
        self.values = {
            name: r[slice(*span)].reshape(()) if span[1] - span[0] == 1 else r[slice(*span)]
            for (name, _, _), span in zip(SIGNALS, _spans(), strict=True)
        }
        c = experimenter._cocontraction
        relaxed = gains[:, 0].copy()
        if c is None:  # stiffness, relaxed, delay ring, filters, power, constants (none)
            effort = relaxed.copy(), relaxed, np.zeros((1, 2)), np.zeros((4, 2, 3))
            effort += np.zeros((2, 2)), np.zeros(0)
        else:
            effort = c.stiffness.copy(), c.relaxed.copy(), c._lags.copy(), np.zeros((4, 2, 3))
            effort += np.zeros((2, 2)), c.constants()
        self._fixed = (
            data.cvel, data.site_xpos, data.cdof, data.subtree_com, data.site_xmat,
            ids, gains, self.record, self.saturated, self.state, frames, self.scalars,
        )  # fmt: skip
        self._effort = effort
        self._path: CartesianPath | None = None
        self._load(None)
        with announced("the experimenter's kernel"):  # now, not in the loop's first tick
            compile_for(kernel.grip_step, 0.0, 0.0, 0.0, False, data.qfrc_applied, *self._arguments)

    def apply(self, model, data, qfrc):
        s = self._hands
        t = float(data.time)
        begin = t != s.step_time
        if begin:  # as `ReferenceGrip._begin_step`; the kernel does the rest
            s.begin(self._guidance, t)
            path = self._guidance.path
            if path is not self._path and path is not None:
                self._load(path)
        status = kernel.grip_step(t, s.grip, float(s.mode), begin, qfrc, *self._arguments)
        if status == 0:
            return None
        if status < 0:
            raise SimulationRequestError(
                f"{self.label}: the experimenter's wrench is not finite (forces "
                f"{s.force.tolist()}, torques {s.torque.tolist()})"
            )
        return self._wrenches

    def let_go(self) -> None:
        """The record of an experimenter that let go (as `Experimenter.detach`)."""
        r = self.record
        r[kernel.ANCHOR : kernel.HAND] = r[kernel.HAND : kernel.SATURATED]
        r[kernel.SATURATED : kernel.STIFFNESS] = 0.0
        self.scalars[kernel.MEAN_FORCE] = 0.0

    def _wrenches(self) -> tuple[AppliedWrench, ...]:
        s = self._hands
        return tuple(
            AppliedWrench(f"site:{h}", s.hand[i].copy(), s.force[i].copy(), s.torque[i].copy())
            for i, h in enumerate(HANDS)
        )

    def _load(self, path: CartesianPath | None) -> None:
        """The kernel's arguments for `path` (writeable float64 copies: one compiled variant)."""
        self._path = path
        if path is None:
            turning, start, period = False, 0.0, 1.0
            arrays = np.zeros((0, 4, 6)), np.zeros((1, 2, 3)), np.zeros((1, 2, 3, 3))
            turns = np.zeros((0, 2, 3))
        else:
            turning = path.orientations is not None
            start, period = path.start_time, path.step_period
            orientations = path.orientations if turning else np.zeros((1, 2, 3, 3))
            arrays = np.array(path._coefficients), np.array(path.samples), np.array(orientations)
            turns = np.array(path._turns).reshape(-1, 2, 3) if turning else np.zeros((0, 2, 3))
        self._arguments = (turning, start, period, *self._fixed, *arrays, turns, *self._effort)


def _spans() -> list[tuple[int, int]]:
    """Where each of `SIGNALS` lies in the kernel's record."""
    starts = [kernel.FORCE, kernel.TORQUE, kernel.ANCHOR, kernel.HAND, kernel.SATURATED]
    starts += [kernel.GRIP, kernel.MODE, kernel.STIFFNESS, kernel.RECORD]
    return list(itertools.pairwise(starts))


def _dof_chain(model: mujoco.MjModel, body: int) -> list[int]:
    """The dofs that move `body` (as mj_jac walks them: from its last dof to the root)."""
    while body and not model.body_dofnum[body]:
        body = int(model.body_parentid[body])
    if not body:
        return []
    chain, dof = [], int(model.body_dofadr[body] + model.body_dofnum[body] - 1)
    while dof >= 0:
        chain.append(dof)
        dof = int(model.dof_parentid[dof])
    return chain


class HandKinematics:
    """Hand paths of planner-joint trajectories by forward kinematics.

    Runs MuJoCo's kinematics on its own MjData, never on a simulation's data: every joint at
    the config's home posture except the planner joints, which take the trajectory's angles.

    Args:
        config: the robot config (joint names, `planner_joints`, home posture, limits).
        model: the MuJoCo model to use (e.g. `robot.model`); loaded from `config.model_path`
            when None.
    """

    def __init__(self, config: HalConfig, model: mujoco.MjModel | None = None) -> None:
        if model is None:
            try:
                model = mujoco.MjModel.from_xml_path(str(config.model_path))
            except ValueError as exc:
                raise ConfigError(f"{config.model_path}: the model does not load: {exc}") from None
        self.config = config
        self._model = model
        self._data = mujoco.MjData(model)
        qadr = {}
        for name in config.joint_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ExperimenterError(
                    f"experimenter: joint `{name}` of the robot config is not in the model"
                )
            qadr[name] = int(model.jnt_qposadr[jid])
        sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, h) for h in HANDS]
        if min(sites) < 0:
            raise ExperimenterError(
                f"experimenter: the model needs the hand sites {', '.join(HANDS)}"
            )
        self._sites = np.array(sites)
        self._home_qadr = np.array([qadr[n] for n in config.joint_names])
        self._home = config.joint_array("home")
        self._planner_qadr = np.array([qadr[n] for n in config.planner_joints])
        limits = np.array([config.joints[n].position_limits for n in config.planner_joints])
        self._lo, self._hi = limits[:, 0], limits[:, 1]

    def path(self, trajectory: np.ndarray) -> np.ndarray:
        """(n_steps, 2, 3) world positions [m] of the hand sites (`HANDS` order) for a
        trajectory (n_steps, n_planner) of the planner joints [rad], `planner_joints` order."""
        return self.frames(trajectory)[0]

    def frames(self, trajectory: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The hand sites' world positions [m] (n_steps, 2, 3) and orientations (n_steps, 2,
        3, 3) (rotation matrices) for a planner-joint trajectory, as `path`."""
        q = np.asarray(trajectory, dtype=float)
        names = self.config.planner_joints
        if q.ndim != 2 or q.shape[1] != len(names) or q.shape[0] < 1:
            raise ExperimenterError(
                f"experimenter: a planner trajectory must have shape (n_steps, {len(names)}) "
                f"(time, {', '.join(names)}) in rad, got shape {q.shape}"
            )
        if not np.isfinite(q).all():
            step = int(np.argwhere(~np.isfinite(q))[0][0])
            raise ExperimenterError(
                f"experimenter: the trajectory has NaN or inf angles (first at step {step})"
            )
        out = np.argwhere((q < self._lo) | (q > self._hi))
        if out.size:
            step, j = out[0]
            raise ExperimenterError(
                f"experimenter: trajectory step {step}: {names[j]} = {q[step, j]:.6g} rad is "
                f"outside its position limits [{self._lo[j]:.6g}, {self._hi[j]:.6g}]"
            )
        model, data = self._model, self._data
        data.qpos[self._home_qadr] = self._home
        hands = np.empty((len(q), 2, 3))
        frames = np.empty((len(q), 2, 3, 3))
        for k, row in enumerate(q):
            data.qpos[self._planner_qadr] = row
            mujoco.mj_kinematics(model, data)
            hands[k] = data.site_xpos[self._sites]
            frames[k] = data.site_xmat[self._sites].reshape(2, 3, 3)
        return hands, frames
