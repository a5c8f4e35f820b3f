"""A person's effort while guiding: the grip firms up while the robot lags behind the intended
movement and loosens when the interaction shakes.

A person guiding a robot does not keep one impedance. Muscles co-contract to raise the hand's
stiffness several-fold (Gomi & Osu 1998, J. Neurosci. 18:8965), and the nervous system does
so in proportion to the error it meets, relaxing again when the error is gone (Franklin et al.
2008, J. Neurosci. 28:11165, whose learning rule is this one per trial: more co-activation
with error, a steady decay without). Voluntary corrections of a hand perturbation start about
100-150 ms after it (the long-latency responses before them, 50-100 ms, are reflexive;
Pruszynski & Scott 2012, Exp. Brain Res. 218:341). So, per hand and physics step:

    lag_d(t) = |p - x_h| at t - delay      (0 while not gripping)
    dK/dt    = rate lag_d - relax (K - K0),  K in [K0, ratio K0]                   (Eq. Effort)
    D        = D0 K / K0                   (damping in proportion, as in HandImpedance)

with relax raised to `oscillation_relax` while more than `oscillation_share` of the hand's
velocity power lies above 2 Hz, at more than 2 cm/s RMS (the person loosens the grip of a
shaking partner; our choice, no source measured it). `rate`, `relax` and `ratio` are our
choices within those findings; `Effort` says which.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from torobo.hal.errors import ExperimenterError

OSCILLATION_HZ = 2.0  # the hands' velocity above this counts as shaking (the patterns' own
# motion puts a few percent of its power there)
POWER_TIME_S = 0.2  # the time constant over which the velocity power is averaged
SHAKE_FLOOR = 0.02  # m/s: a hand still to within this RMS velocity above 2 Hz does not shake


@dataclass(frozen=True)
class Effort:
    """How the experimenter's grip changes while it guides (Eq. Effort).

    Args:
        delay: reaction delay [s]; default 0.15 s, voluntary corrections of a hand
            perturbation start 100-150 ms after it (Pruszynski & Scott 2012).
        rate: co-contraction per metre of lag [N/m per s per m]; default 6000: a hand 5 cm
            behind its path doubles a 300 N/m grip in about 1 s (our choice).
        relax: decay of the co-contraction without lag [1/s]; default 1 (our choice).
        ratio: the largest stiffness as a multiple of the relaxed one; default 4,
            co-contraction raises the hand's stiffness several-fold (Gomi & Osu 1998).
        oscillation_share: the share of the hand's velocity power above 2 Hz from which the
            person loosens the grip; default 0.3 (guided motion: a few percent; our choice).
        oscillation_relax: the decay while shaking [1/s]; default 10 (our choice).
    """

    delay: float = 0.15
    rate: float = 6000.0
    relax: float = 1.0
    ratio: float = 4.0
    oscillation_share: float = 0.3
    oscillation_relax: float = 10.0

    def __post_init__(self) -> None:
        for name, value, low, strict in (
            ("delay", self.delay, 0.0, False),
            ("rate", self.rate, 0.0, False),
            ("relax", self.relax, 0.0, True),
            ("ratio", self.ratio, 1.0, False),
            ("oscillation_share", self.oscillation_share, 0.0, True),
            ("oscillation_relax", self.oscillation_relax, 0.0, True),
        ):
            ok = isinstance(value, int | float) and math.isfinite(value)
            ok = ok and (value > low if strict else value >= low)
            if not ok:
                bound = f"> {low:g}" if strict else f">= {low:g}"
                raise ExperimenterError(
                    f"experimenter effort: {name} must be a finite number {bound}, got {value!r}"
                )
        if self.oscillation_share >= 1:
            raise ExperimenterError(
                f"experimenter effort: oscillation_share must be below 1, got "
                f"{self.oscillation_share}"
            )


class Cocontraction:
    """The state of `Effort` for both hands, advanced once per physics step of `dt` [s].

    Args:
        effort: the settings.
        relaxed: the relaxed stiffness K0 of each hand [N/m], (2,).
        dt: the physics step [s].
    """

    def __init__(self, effort: Effort, relaxed: np.ndarray, dt: float) -> None:
        self.effort = effort
        self.relaxed = np.asarray(relaxed, dtype=float)
        self.dt = dt
        self.stiffness = self.relaxed.copy()
        self._lags = np.zeros((max(1, round(effort.delay / dt)), 2))
        self._k = 0
        # the hands' velocity through a two-pole high-pass at OSCILLATION_HZ (bilinear)
        w = math.tan(math.pi * OSCILLATION_HZ * dt)
        n = 1.0 + math.sqrt(2.0) * w + w * w
        self._b = np.array([1.0, -2.0, 1.0]) / n
        self._a = np.array([2.0 * (w * w - 1.0) / n, (1.0 - math.sqrt(2.0) * w + w * w) / n])
        self._x = np.zeros((2, 2, 3))  # last two inputs and outputs per hand
        self._y = np.zeros((2, 2, 3))
        self._power = np.zeros((2, 2))  # per hand: power above OSCILLATION_HZ, and in all
        self._smooth = dt / POWER_TIME_S

    def constants(self) -> np.ndarray:
        """The constants of `advance` in one array, for the compiled step (`grip_kernel`): the
        high-pass b0 b1 b2 a0 a1, the power smoothing, rate, relax, oscillation_relax,
        oscillation_share, SHAKE_FLOOR squared, ratio, dt."""
        e = self.effort
        settings = (e.rate, e.relax, e.oscillation_relax, e.oscillation_share)
        return np.array(
            [*self._b, *self._a, self._smooth, *settings, SHAKE_FLOOR**2, e.ratio, self.dt]
        )

    def scale(self) -> np.ndarray:
        """K / K0 of each hand (the damping scales with it)."""
        return np.divide(self.stiffness, self.relaxed, out=np.ones(2), where=self.relaxed > 0)

    def shaking(self) -> np.ndarray:
        """Whether each hand's velocity power above 2 Hz exceeds the effort's share of its
        whole velocity power, and `SHAKE_FLOOR` squared (a hand held still does not shake)."""
        high, total = self._power[:, 0], self._power[:, 1]
        return (high > self.effort.oscillation_share * total) & (high > SHAKE_FLOOR**2)

    def advance(self, lags: np.ndarray, velocities: np.ndarray) -> None:
        """One physics step with each hand's distance behind its path [m] (0 when not
        gripping), (2,), and velocity [m/s], (2, 3)."""
        e = self.effort
        k = self._k = (self._k + 1) % len(self._lags)
        delayed = self._lags[k].copy()  # written one reaction delay ago
        self._lags[k] = lags
        v = np.asarray(velocities, dtype=float)
        b, a, x, y = self._b, self._a, self._x, self._y
        high = b[0] * v + b[1] * x[:, 0] + b[2] * x[:, 1] - a[0] * y[:, 0] - a[1] * y[:, 1]
        x[:, 1], x[:, 0] = x[:, 0].copy(), v
        y[:, 1], y[:, 0] = y[:, 0].copy(), high
        now = np.stack([np.sum(high * high, axis=1), np.sum(v * v, axis=1)], axis=1)
        self._power += self._smooth * (now - self._power)
        relax = np.where(self.shaking(), e.oscillation_relax, e.relax)
        grow = e.rate * delayed - relax * (self.stiffness - self.relaxed)
        self.stiffness = np.clip(
            self.stiffness + self.dt * grow, self.relaxed, e.ratio * self.relaxed
        )
