"""External perturbations of the simulated robot, and their ground truth.

The simulated world pushes on the robot through these: a torque on a named joint, or a wrench
(force, optional torque) at a named site or body, constant for a time window or computed by a
hook every physics step (the simulated experimenter holds the hands through spring-dampers
whose force depends on the state). They are applied through `MjData.qfrc_applied`, mapped to
joint space by MuJoCo itself (`mj_applyFT`: J^T [F; T] at the point), so the ground truth is
exactly what the physics received.

Frames and signs: forces [N] and torques [N m] in the world frame; joint torques [N m] positive
along the joint axis (a push in +q is positive), as the excess torque of ARCHITECTURE.md.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from torobo.hal.errors import SimulationRequestError


@dataclass(frozen=True)
class Wrench:
    """A force [N] and a torque [N m], both in the world frame."""

    force: np.ndarray
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class AppliedWrench:
    """A wrench that acted on the robot during the last physics step.

    Args:
        target: what it acted on, `site:<name>` or `body:<name>` (`body:<name>` also for
            MuJoCo's own `xfrc_applied`, e.g. a mouse drag in the viewer).
        point: world position [m] where the force acted.
        force: world-frame force [N].
        torque: world-frame torque [N m].
    """

    target: str
    point: np.ndarray
    force: np.ndarray
    torque: np.ndarray


LazyWrenches = Callable[[], Sequence[AppliedWrench]]
"""The wrenches of a perturbation's physics step, made only when the ground truth is read
(before the next step)."""

WrenchHook = Callable[[mujoco.MjModel, mujoco.MjData], Wrench | None]
"""Called every physics step with the model and the data after MuJoCo's position and velocity
stages (`mj_step1`: `site_xpos`, `xpos`, `qvel`, `time` are current); returns the wrench to
apply this step, or None for none. It must not modify the data."""


class Perturbation(ABC):
    """A handle on one active perturbation, acting while `start <= t < stop` (sim time, s)."""

    def __init__(self, label: str, start: float, duration: float) -> None:
        if not duration >= 0:
            raise SimulationRequestError(
                f"perturbation {label}: duration must be >= 0 s, got {duration}"
            )
        self.label = label
        self.start = float(start)
        self.stop = self.start + float(duration)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.label} [{self.start:.4f}, {self.stop:.4f}) s>"

    @abstractmethod
    def apply(
        self, model: mujoco.MjModel, data: mujoco.MjData, qfrc: np.ndarray
    ) -> AppliedWrench | LazyWrenches | None:
        """Add this perturbation's joint-space torque to `qfrc` (length nv, MuJoCo dof order);
        return the wrench behind it (or a `LazyWrenches` of the wrenches), if any."""


class JointTorque(Perturbation):
    """A torque [N m] on one joint's degree of freedom (index `dof` in MuJoCo's dof order)."""

    def __init__(self, joint: str, dof: int, torque: float, start: float, duration: float) -> None:
        if not math.isfinite(torque):
            raise SimulationRequestError(f"joint torque on {joint} must be finite, got {torque}")
        super().__init__(f"torque {torque:g} N m on {joint}", start, duration)
        self.dof = dof
        self.torque = float(torque)

    def apply(self, model, data, qfrc):
        qfrc[self.dof] += self.torque
        return None


class WrenchAt(Perturbation):
    """A wrench from `hook` applied at a site's position or a body's centre of mass."""

    def __init__(
        self,
        target: str,
        body: int,
        site: int | None,
        hook: WrenchHook,
        start: float,
        duration: float,
    ) -> None:
        super().__init__(f"wrench at {target}", start, duration)
        self.target = target
        self.body = body
        self.site = site
        self.hook = hook

    def apply(self, model, data, qfrc):
        wrench = self.hook(model, data)
        if wrench is None:
            return None
        force = np.asarray(wrench.force, dtype=float).reshape(3)
        torque = np.asarray(wrench.torque, dtype=float).reshape(3)
        if not (np.isfinite(force).all() and np.isfinite(torque).all()):
            raise SimulationRequestError(
                f"{self.label}: the hook returned a non-finite wrench {wrench}"
            )
        point = (
            data.site_xpos[self.site] if self.site is not None else data.xipos[self.body]
        ).copy()
        mujoco.mj_applyFT(model, data, force, torque, point, self.body, qfrc)
        return AppliedWrench(self.target, point, force, torque)


def constant(force: np.ndarray, torque: np.ndarray | None = None) -> WrenchHook:
    """A hook returning the same world-frame wrench every step."""
    wrench = Wrench(
        np.asarray(force, dtype=float).reshape(3).copy(),
        np.zeros(3) if torque is None else np.asarray(torque, dtype=float).reshape(3).copy(),
    )
    if not (np.isfinite(wrench.force).all() and np.isfinite(wrench.torque).all()):
        raise SimulationRequestError(
            f"wrench must be finite, got force {wrench.force}, torque {wrench.torque}"
        )
    return lambda model, data: wrench


def named_wrench(
    model: mujoco.MjModel,
    hook: WrenchHook,
    *,
    site: str | None,
    body: str | None,
    start: float,
    duration: float,
) -> WrenchAt:
    """`hook`'s wrench at the site's position or the body's centre of mass of that name (give
    exactly one); a name the model does not have is a SimulationRequestError listing those it
    has."""
    if (site is None) == (body is None):
        raise SimulationRequestError(
            "give exactly one of site= or body= for the point of application"
        )
    kind, name = ("site", site) if site is not None else ("body", body)
    obj = mujoco.mjtObj.mjOBJ_SITE if kind == "site" else mujoco.mjtObj.mjOBJ_BODY
    oid = mujoco.mj_name2id(model, obj, name)
    if oid < 0:
        count = model.nsite if kind == "site" else model.nbody
        known = [mujoco.mj_id2name(model, obj, i) for i in range(count)]
        raise SimulationRequestError(
            f"no {kind} `{name}` in the model ({kind}s: {', '.join(map(str, known))})"
        )
    body_id = int(model.site_bodyid[oid]) if kind == "site" else oid
    site_id = oid if kind == "site" else None
    return WrenchAt(f"{kind}:{name}", body_id, site_id, hook, start, duration)


class Perturbations:
    """The set of perturbations acting on one simulation, applied once per physics step.

    After `apply()`, `qfrc` holds the joint-space external torque of this step in MuJoCo's dof
    order (ours through `qfrc_applied`, plus any `xfrc_applied` set by others such as the
    viewer), and `wrenches` the wrenches behind it. Contacts are not part of it.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._model = model
        self._data = data
        self._items: list[Perturbation] = []
        self._half_step = 0.5 * model.opt.timestep
        self.qfrc = np.zeros(model.nv)
        self._applied: list[AppliedWrench | LazyWrenches] = []  # the last step's, as returned
        self._wrenches: tuple[AppliedWrench, ...] | None = ()  # and made (None: not yet)
        self._idle = True  # nothing was applied last step: qfrc_applied is zero
        self._qfrc_applied = data.qfrc_applied  # views, fixed for the data's life
        self._xfrc_applied = data.xfrc_applied

    def add(self, perturbation: Perturbation) -> Perturbation:
        self._items.append(perturbation)
        return perturbation

    def remove(self, perturbation: Perturbation) -> None:
        """Stop a perturbation now (no error if it already ended)."""
        if perturbation in self._items:
            self._make_wrenches()  # now: the last step's wrenches outlive the perturbation
            self._items.remove(perturbation)

    def clear(self) -> None:
        self._make_wrenches()
        self._items.clear()

    @property
    def wrenches(self) -> tuple[AppliedWrench, ...]:
        """The wrenches behind the last step's `qfrc`."""
        self._make_wrenches()
        assert self._wrenches is not None  # made just now
        return self._wrenches

    def _make_wrenches(self) -> None:
        if self._wrenches is None:
            self._wrenches = tuple(
                w for a in self._applied for w in ((a,) if isinstance(a, AppliedWrench) else a())
            )

    @property
    def active(self) -> tuple[Perturbation, ...]:
        """Perturbations not yet ended (including those that start later)."""
        return tuple(self._items)

    def apply(self) -> None:
        """Write this physics step's external forces into `qfrc_applied` (after mj_step1).

        Runs every physics step: whether an array holds a non-zero (NaN included) is
        `np.count_nonzero`, a fraction of `ndarray.any()`'s reduction."""
        model, data = self._model, self._data
        xfrc = np.count_nonzero(self._xfrc_applied) != 0
        if not self._items and self._idle and not xfrc:
            return
        t = data.time + self._half_step  # robust window test at step boundaries
        qfrc = self._qfrc_applied
        qfrc.fill(0.0)
        wrenches = []
        for p in list(self._items):
            if t >= p.stop:
                self._items.remove(p)
            elif t >= p.start:
                applied = p.apply(model, data, qfrc)
                if applied is not None:
                    wrenches.append(applied)
        self.qfrc[...] = qfrc
        if xfrc:
            self._add_xfrc(wrenches)
        self._applied, self._wrenches = wrenches, None
        self._idle = not wrenches and np.count_nonzero(qfrc) == 0

    def _add_xfrc(self, wrenches: list[AppliedWrench | LazyWrenches]) -> None:
        """Account for MuJoCo's own Cartesian perturbations (applied at each body's CoM)."""
        model, data = self._model, self._data
        for b in np.flatnonzero(self._xfrc_applied.any(axis=1)):
            force, torque = data.xfrc_applied[b, :3].copy(), data.xfrc_applied[b, 3:].copy()
            point = data.xipos[b].copy()
            mujoco.mj_applyFT(model, data, force, torque, point, int(b), self.qfrc)
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(b))
            wrenches.append(AppliedWrench(f"body:{name}", point, force, torque))
