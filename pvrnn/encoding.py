"""Softmax encoding of joint angles and its exact inverse.

Each joint angle q [rad] is normalised by its range to x = (q - lo) / (hi - lo) in [0, 1] and
spread over N_soft references r_i = linspace(-0.1, 1.1, N_soft):

    p_i = exp(-(r_i - x)^2 / sigma) / sum_j exp(-(r_j - x)^2 / sigma)        # Eq. SoftmaxEncoding

Decoding the usual way, x = sum_i p_i r_i, is biased: the expectation E(x) = sum_i p_i(x) r_i
bends towards the middle near the ends of the range (about 0.02 of the range at x = 0 with the
defaults, 0.1 rad on a shoulder). E is strictly increasing (dE/dx = 2 Var_p(r) / sigma > 0), so
the decoder solves E(x) = m exactly for the expectation m of the given softmax: the inverse of
E tabulated on a fine grid is within ~1e-8 of the root, and one Newton step from there reaches
rounding error. A round trip is exact to about 1e-12 of the range.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from torobo.pvrnn.errors import DataError

REFERENCE_LO, REFERENCE_HI = -0.1, 1.1  # reference values in normalised units (LibPvrnn's)
_GRID = 4097  # samples of E(x) on [0, 1] for the first guess of its inverse
_NEWTON_STEPS = 1


class SoftmaxEncoding:
    """Encode and decode joint angles as one softmax of `n_soft` units per joint.

    ranges: (J, 2) [lo, hi] rad per joint, in the model's joint order.
    n_soft: softmax units per joint; sigma: encoding width in normalised units squared.
    """

    def __init__(self, ranges: ArrayLike, n_soft: int = 10, sigma: float = 0.05) -> None:
        self.ranges = np.asarray(ranges, dtype=float).reshape(-1, 2)
        self.n_soft = int(n_soft)
        self.sigma = float(sigma)
        self.references = np.linspace(REFERENCE_LO, REFERENCE_HI, self.n_soft)
        # E(x) on a fine grid: its interpolated inverse starts Newton within ~1e-8 of the root
        self._grid = np.linspace(0.0, 1.0, _GRID)
        self._grid_e = self.expectation(self._grid)

    @property
    def n_joints(self) -> int:
        return self.ranges.shape[0]

    def normalize(self, angles: np.ndarray) -> np.ndarray:
        """(..., J) rad -> (..., J) in [0, 1] over each joint's range."""
        lo, hi = self.ranges[:, 0], self.ranges[:, 1]
        return (np.asarray(angles, dtype=float) - lo) / (hi - lo)

    def denormalize(self, x: np.ndarray) -> np.ndarray:
        lo, hi = self.ranges[:, 0], self.ranges[:, 1]
        return lo + np.asarray(x, dtype=float) * (hi - lo)

    def _softmax_of_normalized(self, x: np.ndarray) -> np.ndarray:
        logits = -((self.references - x[..., None]) ** 2) / self.sigma  # Eq. SoftmaxEncoding
        logits -= logits.max(axis=-1, keepdims=True)
        p = np.exp(logits)
        return p / p.sum(axis=-1, keepdims=True)

    def encode(self, angles: np.ndarray) -> np.ndarray:
        """(..., J) rad -> (..., J, n_soft) probabilities. Angles must be finite; they are
        clipped to the joint range (the encoding's domain)."""
        angles = np.asarray(angles, dtype=float)
        if angles.shape[-1:] != (self.n_joints,):
            raise DataError(
                f"angles of shape {angles.shape}: the last axis must be the {self.n_joints} joints"
            )
        if not np.all(np.isfinite(angles)):
            raise DataError("angles contain NaN or inf; give finite joint angles [rad]")
        return self._softmax_of_normalized(np.clip(self.normalize(angles), 0.0, 1.0))

    def expectation(self, x: np.ndarray) -> np.ndarray:
        """E(x) = sum_i p_i(x) r_i for normalised x (..., J) -> (..., J)."""
        return self._softmax_of_normalized(np.asarray(x, dtype=float)) @ self.references

    def decode(self, probs: np.ndarray) -> np.ndarray:
        """(..., J, n_soft) probabilities -> (..., J) rad, the exact inverse of `encode` on the
        joint range. A softmax whose expectation lies beyond the range's ends decodes to the
        nearest end."""
        probs = np.asarray(probs, dtype=float)
        if probs.shape[-2:] != (self.n_joints, self.n_soft):
            raise DataError(
                f"softmax of shape {probs.shape}: the last axes must be ({self.n_joints}, "
                f"{self.n_soft})"
            )
        m = probs @ self.references / probs.sum(axis=-1)
        return self.denormalize(self._invert_expectation(m))

    def _invert_expectation(self, m: np.ndarray) -> np.ndarray:
        """Solve E(x) = m for x in [0, 1]. E is smooth and strictly increasing: the tabulated
        inverse is within ~1e-8 of the root, and one Newton step from there reaches rounding
        error (tested against a bisection to 1e-12)."""
        e_lo, e_hi = self._grid_e[0], self._grid_e[-1]
        x = np.interp(m, self._grid_e, self._grid)
        for _ in range(_NEWTON_STEPS):
            p = self._softmax_of_normalized(x)
            mean = p @ self.references
            var = p @ self.references**2 - mean**2
            x = np.clip(x - (mean - m) * self.sigma / (2.0 * np.maximum(var, 1e-300)), 0.0, 1.0)
        x = np.where(m <= e_lo, 0.0, x)
        return np.where(m >= e_hi, 1.0, x)
