"""Simulated joint sensors: encoder, velocity estimate and joint torque sensor.

Each reading is the true value plus white Gaussian noise, then (for position and torque)
quantized to the sensor's resolution: `resolution * round((x + noise) / resolution)`. Noise is
drawn from one seeded generator, channel by channel (position, velocity, torque; a channel
with zero noise draws nothing), so a seed and a sequence of readings give identical values.
"""

from __future__ import annotations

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
    """

    def __init__(self, config: SensorConfig, seed: int) -> None:
        self.config = config
        self._rng = np.random.default_rng(seed)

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
