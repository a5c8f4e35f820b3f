"""The experimenter's grip in Python, one spring-damper per hand: the reference the compiled
grip (`grip_kernel`) is held equal to, bit for bit (`Experimenter(fast=False)`).

Eq. HandCoupling per hand and physics step, with the grip weight and path point of the
guidance schedule, the effort's stiffness scale, and the step recorded in the shared
`HandState`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from torobo.hal.mujoco.effort import Cocontraction
from torobo.hal.mujoco.guidance import Guidance
from torobo.hal.mujoco.hand_state import HandState
from torobo.hal.mujoco.perturbation import Wrench
from torobo.hal.mujoco.rotations import rotation_vector


class ReferenceGrip:
    """Both hands' wrenches, hand by hand (see the module docstring).

    Args:
        state: where each step is recorded.
        guidance: the schedule (mode, grip weight, path).
        impedance: (left, right) `HandImpedance`.
        cocontraction: the effort's stiffness, or None for the constant impedance.
    """

    def __init__(
        self,
        state: HandState,
        guidance: Guidance,
        impedance: Sequence,
        cocontraction: Cocontraction | None,
    ) -> None:
        self._state = state
        self._guidance = guidance
        self._impedance = impedance
        self._cocontraction = cocontraction
        self._lag = np.zeros(2)  # how far each hand was behind the path in the step [m]
        self._effort_time = math.nan  # sim time of the step `_lag` belongs to

    def hand_wrench(
        self,
        i: int,
        t: float,
        x: np.ndarray,
        v: np.ndarray,
        frame: np.ndarray,
        spin: np.ndarray,
    ) -> Wrench | None:
        """Hand i's wrench at sim time t for hand position x [m], velocity v [m/s],
        orientation `frame` (3, 3) and angular velocity `spin` [rad/s] (None: no force),
        recorded with the hand's state."""
        s = self._state
        if t != s.step_time:  # the first hand of this physics step
            self._begin_step(t)
        s.hand[i] = x
        s.hand_velocity[i] = v
        w = s.grip
        if w == 0.0:
            s.force[i] = 0.0
            s.torque[i] = 0.0
            s.saturated[i] = False
            return None
        gains = self._impedance[i]
        p, v_p = s.target[i], s.target_velocity[i]
        scale = 1.0
        if self._cocontraction is not None:
            scale = self._cocontraction.scale()[i]
            self._lag[i] = w * math.dist(p, x)
        force = w * scale * (gains.stiffness * (p - x) + gains.damping * (v_p - v))
        force = clip_norm(force, gains.force_limit)  # Eq. HandCoupling
        force, s.saturated[i] = force
        torque = np.zeros(3)
        if s.target_frame is not None:  # Eq. HandCoupling, rotational
            turn = rotation_vector(s.target_frame[i] @ frame.T)
            torque = (
                w
                * scale
                * (
                    gains.rotational_stiffness * turn
                    + gains.rotational_damping * (s.target_spin[i] - spin)
                )
            )
            torque = clip_norm(torque, gains.torque_limit)[0]
        s.force[i] = force
        s.torque[i] = torque
        return Wrench(force, torque)

    def _begin_step(self, t: float) -> None:
        """Mode, grip and path point of the physics step at sim time `t`, for both hands; the
        effort advanced by the step before."""
        s, c = self._state, self._cocontraction
        if c is not None and t != self._effort_time:
            if not math.isnan(self._effort_time):
                c.advance(self._lag, s.hand_velocity)
            self._effort_time = t
            self._lag = np.zeros(2)
        s.begin(self._guidance, t)
        s.target_frame = None
        if s.grip != 0.0:
            path = self._guidance.path
            s.target, s.target_velocity = path.at(t)
            if path.orientations is not None:
                s.target_frame, s.target_spin = path.turn_at(t)


def clip_norm(vector: np.ndarray, limit: float) -> tuple[np.ndarray, bool]:
    """`vector` scaled down to the norm `limit` if it is longer, and whether it was."""
    norm = math.sqrt(float(vector.dot(vector)))
    if norm > limit:
        return vector * (limit / norm), True
    return vector, False


class HandSpring:
    """The wrench hook of one hand (index `i` in `HANDS`, MuJoCo site id `site`)."""

    def __init__(self, grip: ReferenceGrip, i: int, site: int) -> None:
        self._grip = grip
        self._i = i
        self._site = site
        self._velocity = np.zeros(6)

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> Wrench | None:
        # rot:lin velocity of the site, world orientation, about the site's own position
        mujoco.mj_objectVelocity(
            model, data, mujoco.mjtObj.mjOBJ_SITE, self._site, self._velocity, 0
        )
        frame = data.site_xmat[self._site].reshape(3, 3)
        return self._grip.hand_wrench(
            self._i,
            float(data.time),
            data.site_xpos[self._site],
            self._velocity[3:],
            frame,
            self._velocity[:3],
        )
