"""Simulated joint sensors: encoder, velocity estimate and joint torque sensor.

Each reading is the true value plus white Gaussian noise, then (for position and torque)
quantized to the sensor's resolution: `resolution * round((x + noise) / resolution)`. Noise is
drawn from one seeded generator, channel by channel (position, velocity, torque; a channel
with zero noise draws nothing), so a seed and a sequence of readings give identical values.

The fast path (`fast=True`) draws a reading's noise in one call of the generator (the same
numbers, in the same order, as the channel-by-channel draws) and adds and quantizes it in one
compiled kernel, operation for operation as the numpy code: the same float64 readings
(tests/hal/test_sensors.py).
"""

from __future__ import annotations

import numba
import numpy as np

from torobo.hal.config import SensorConfig


def quantize(x: np.ndarray, resolution: float) -> np.ndarray:
    """Round to the nearest multiple of `resolution`; a resolution of 0 leaves `x` as it is."""
    return resolution * np.round(x / resolution) if resolution > 0 else x


class JointSensors:
    """Noise and quantization of the joint readings.

    Args:
        config: noise standard deviations and resolutions (rad, rad/s, N m).
        seed: seed of the noise generator.
        n: number of joints (the size of `measure_at`'s noise buffer and of its indices).
        fast: one draw and one compiled kernel per reading (same numbers).
    """

    def __init__(self, config: SensorConfig, seed: int, n: int, *, fast: bool = True) -> None:
        self.config = config
        self.fast = fast
        self._rng = np.random.default_rng(seed)
        c = config
        self._std = np.array([c.position_noise_std, c.velocity_noise_std, c.torque_noise_std])
        self._resolution = np.array([c.position_resolution, 0.0, c.torque_resolution])
        self._noise = np.zeros((3, n))  # rows of the noisy channels, in drawing order
        self._draws = self._noise[: int(np.sum(self._std > 0))].reshape(-1)
        if fast:  # compile (or load from the cache) now, not at the first reading
            z, i = np.zeros(n), np.arange(n)
            _measure(z, z, z, i, i, self._noise, self._std, self._resolution, np.empty((3, n)))

    def _noisy(self, x: np.ndarray, std: float) -> np.ndarray:
        return x + std * self._rng.standard_normal(x.shape) if std > 0 else x.copy()

    def measure(
        self, position: np.ndarray, velocity: np.ndarray, torque: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Readings of true position [rad], velocity [rad/s] and joint torque [N m]."""
        c = self.config
        return (
            quantize(self._noisy(position, c.position_noise_std), c.position_resolution),
            self._noisy(velocity, c.velocity_noise_std),
            quantize(self._noisy(torque, c.torque_noise_std), c.torque_resolution),
        )

    def measure_at(
        self,
        position: np.ndarray,
        velocity: np.ndarray,
        torque: np.ndarray,
        position_index: np.ndarray,
        index: np.ndarray,
    ) -> np.ndarray:
        """Fast: `measure(position[position_index], velocity[index], torque[index])` as the
        rows of a new (3, n) array (the simulation's state arrays and the joints' addresses
        in them, gathered in the kernel)."""
        self._rng.standard_normal(out=self._draws)
        out = np.empty((3, index.shape[0]))
        _measure(
            position,
            velocity,
            torque,
            position_index,
            index,
            self._noise,
            self._std,
            self._resolution,
            out,
        )
        return out


@numba.njit(cache=True, nogil=True)
def _measure(position, velocity, torque, position_index, index, noise, std, resolution, out):
    """`measure` of the joints at the indices, with the noise drawn for the noisy channels,
    which take the rows of `noise` in order."""
    row = 0
    for c in range(3):
        s, r = std[c], resolution[c]
        source = position if c == 0 else velocity if c == 1 else torque
        at = position_index if c == 0 else index
        for i in range(out.shape[1]):
            x = source[at[i]]
            if s > 0:
                x = x + s * noise[row, i]
            if r > 0:
                x = r * np.round(x / r)
            out[c, i] = x
        if s > 0:
            row += 1
