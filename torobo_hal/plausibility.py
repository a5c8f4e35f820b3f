"""Whether a joint's reported state can be believed: one check for every wire backend (the
CAN host and the master-controller host take each status through it), so both hold the same
guarantees with the same bounds (`backend.<type>.plausibility` of the robot YAML).

A status of a joint, measured at device time t, is implausible when:

- its position is more than `position_margin` outside the joint's `position_limits`;
- its speed is above `velocity_factor` x `velocity_limit`, its torque (effort) above
  `torque_factor` x `torque_limit`;
- its device time is older than the joint's previous status (the clock went backwards);
- the device clock ran ahead of the host's own since the joint's first status: more than the
  host's clock moved (one control period per request in lockstep, the wall clock in real
  time; CLOCK_DRIFT allowed) plus one period and `clock_margin`. It may fall behind and
  catch up (a simulated device that stalled);
- its position jumped from the previous status by more than the speed bound explains over
  the device step plus one period, the step counted only as far as the host's clock allows
  (a frame claiming +3000 s does not widen the bound to 30,000 rad).

The host passes nothing implausible on: it faults naming the joint, with these words.
"""

from __future__ import annotations

import time

import numpy as np

from torobo.hal.config import HalConfig, Plausibility

CLOCK_DRIFT = 1e-3
"""How much faster than the host's clock a device clock may run (0.1%; crystals: 50 ppm)."""


class PlausibilityCheck:
    """Per joint (config order): the bounds and the history of the last status taken.

    Args:
        config: the robot config (joint limits, control rate).
        bounds: the backend's `plausibility` section.
    """

    def __init__(self, config: HalConfig, bounds: Plausibility) -> None:
        self.bounds = bounds
        self._period = 1.0 / config.control.rate_hz
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._lo, self._hi = limits[:, 0], limits[:, 1]
        self._speed = bounds.velocity_factor * config.joint_array("velocity_limit")
        self._torque = bounds.torque_factor * config.joint_array("torque_limit")
        self._n = len(config.joints)
        self.reset()

    def reset(self) -> None:
        """Forget every joint's history (a fault cleared, a device restarted): the next
        status of a joint is its first."""
        n = self._n
        self._position = np.zeros(n)  # of the last status taken [rad]
        self._time = np.full(n, np.nan)  # its device time [s]
        self._wall = np.zeros(n)  # the host's wall time when it came [s]
        self._requests = np.zeros(n, dtype=np.int64)  # requests sent by then
        self._origin_time = np.zeros(n)  # the same of the joint's first status
        self._origin_wall = np.zeros(n)
        self._origin_requests = np.zeros(n, dtype=np.int64)

    def check(
        self, j: int, position: float, velocity: float, torque: float, t: float, requests: int
    ) -> str | None:
        """What is unbelievable about joint `j`'s status measured at device time `t` [s], in
        words (completing "the status of JOINT ..."); None if it is plausible. `requests`:
        requests the host has sent so far (its clock in lockstep)."""
        margin = self.bounds.position_margin
        lo, hi = self._lo[j], self._hi[j]
        if not lo - margin <= position <= hi + margin:
            return (
                f"reports position {position:.4f} rad, more than {margin:g} rad outside its "
                f"limits [{lo:g}, {hi:g}] rad: a corrupted frame or an encoder fault"
            )
        if abs(velocity) > self._speed[j]:
            return (
                f"reports velocity {velocity:.3f} rad/s, beyond the plausible "
                f"{self._speed[j]:g} rad/s: a corrupted frame or a runaway joint"
            )
        if abs(torque) > self._torque[j]:
            return (
                f"reports torque {torque:.2f} N m, beyond the plausible "
                f"{self._torque[j]:g} N m: a corrupted frame or a torque sensor fault"
            )
        if not np.isfinite(self._time[j]):
            return None
        dt = t - self._time[j]
        if dt < 0:
            return (
                f"is {-dt:g} s older than its previous one (device time went backwards): "
                "a corrupted frame or a restarted device"
            )
        host = self._host_clock(self._origin_wall[j], self._origin_requests[j], requests)
        device = t - self._origin_time[j]
        slack = self._period + self.bounds.clock_margin
        most = host * (1.0 + CLOCK_DRIFT) + slack
        if device > most:
            return (
                f"claims {device:.6g} s of device time since its first status, while the "
                f"host's clock moved {host:.6g} s (at most {most:.6g} s is plausible): a "
                "corrupted frame or a device clock jump"
            )
        step = self._host_clock(self._wall[j], self._requests[j], requests)
        jump = abs(position - self._position[j])
        allowed = self._speed[j] * (min(dt, step + slack) + self._period)
        if jump > allowed:
            return (
                f"jumps by {jump:.4f} rad in {1e3 * dt:g} ms (more than {allowed:.4f} rad at "
                f"{self._speed[j]:g} rad/s): a corrupted frame or an encoder fault"
            )
        return None

    def take(self, j: int, position: float, t: float, requests: int) -> None:
        """Joint `j`'s status (checked) is its last; its first sets the clocks' origin."""
        now = time.perf_counter()
        if not np.isfinite(self._time[j]):
            self._origin_time[j], self._origin_wall[j], self._origin_requests[j] = t, now, requests
        self._position[j], self._time[j] = position, t
        self._wall[j], self._requests[j] = now, requests

    def _host_clock(self, wall: float, since: int, requests: int) -> float:
        """Time [s] on the host's clock since wall time `wall`, when `since` requests had been
        sent: the wall clock, or one period per request since (lockstep runs faster)."""
        return max(time.perf_counter() - wall, (requests - since) * self._period)
