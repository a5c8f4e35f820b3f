"""Architecture of a PV-RNN: layers (bottom first), joints and their softmax encoding.

Layer 1 is the bottom layer (next to the output), layer L the top. The paper's network
(`paper_config`) has layer 1: 60 d, 6 z, tau 3 and layer 2: 30 d, 3 z, tau 9, w = 0.01.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from torobo.pvrnn.errors import ModelConfigError

if TYPE_CHECKING:
    from torobo.pvrnn.dataset import TeachingData  # numpy: a light module here stays light

# The paper's planner joints (shoulder pitch and elbow of both arms) with their ranges [rad].
PAPER_JOINTS = ("left_arm/joint_1", "left_arm/joint_4", "right_arm/joint_1", "right_arm/joint_4")
PAPER_RANGES = (
    (-1.22173, 4.18879),
    (-0.0872665, 2.35619),
    (-1.22173, 4.18879),
    (-0.0872665, 2.35619),
)


@dataclass(frozen=True)
class LayerConfig:
    """One PV-RNN layer.

    d: number of deterministic units; z: number of stochastic units; tau: time constant
    [planner steps] (> 1 slows the layer down); w: meta-prior weighting the KL term at t > 1;
    beta: meta-prior weighting the KL term at t = 1.
    """

    d: int
    z: int
    tau: float
    w: float = 0.01
    beta: float = 1.0


@dataclass(frozen=True)
class PvrnnConfig:
    """A PV-RNN and the joints it models.

    layers: bottom (layer 1, next to the output) first. joint_names and joint_ranges
    ([lo, hi] rad per joint) fix the order of the output and the softmax normalisation.
    n_soft: softmax units per joint; soft_sigma: width of the encoding (p_i proportional to
    exp(-(r_i - x)^2 / soft_sigma), x the angle normalised to [0, 1]).
    """

    layers: tuple[LayerConfig, ...]
    joint_names: tuple[str, ...]
    joint_ranges: tuple[tuple[float, float], ...]
    n_soft: int = 10
    soft_sigma: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "layers", tuple(self.layers))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        object.__setattr__(
            self, "joint_ranges", tuple((float(lo), float(hi)) for lo, hi in self.joint_ranges)
        )
        self.validate()

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_out(self) -> int:
        """Size of the output layer: n_joints * n_soft."""
        return self.n_joints * self.n_soft

    @property
    def z_sizes(self) -> tuple[int, ...]:
        return tuple(layer.z for layer in self.layers)

    def validate(self) -> None:
        if not self.layers:
            raise ModelConfigError("a PV-RNN needs at least one layer")
        for i, layer in enumerate(self.layers, start=1):
            if layer.d < 1 or layer.z < 1:
                raise ModelConfigError(
                    f"layer {i}: d and z must be >= 1, got d={layer.d}, z={layer.z}"
                )
            if not (math.isfinite(layer.tau) and layer.tau >= 1.0):
                raise ModelConfigError(
                    f"layer {i}: tau must be a finite number >= 1, got {layer.tau}"
                )
            for name in ("w", "beta"):
                v = getattr(layer, name)
                if not (math.isfinite(v) and v >= 0.0):
                    raise ModelConfigError(f"layer {i}: {name} must be finite and >= 0, got {v}")
        if len(self.joint_names) == 0 or len(self.joint_names) != len(self.joint_ranges):
            raise ModelConfigError(
                f"{len(self.joint_names)} joint names but {len(self.joint_ranges)} ranges; "
                "give one "
                "[lo, hi] range per joint"
            )
        if len(set(self.joint_names)) != len(self.joint_names):
            raise ModelConfigError(f"joint names repeat: {list(self.joint_names)}")
        for name, (lo, hi) in zip(self.joint_names, self.joint_ranges, strict=True):
            if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
                raise ModelConfigError(
                    f"joint {name}: range must be finite with lo < hi, got [{lo}, {hi}]"
                )
        if self.n_soft < 2:
            raise ModelConfigError(f"n_soft must be >= 2, got {self.n_soft}")
        if not (math.isfinite(self.soft_sigma) and self.soft_sigma > 0):
            raise ModelConfigError(f"soft_sigma must be > 0, got {self.soft_sigma}")

    def architecture(self) -> dict:
        """What the tensors' shapes depend on: two configs with equal architecture load each
        other's weights."""
        return {
            "layers": [{"d": la.d, "z": la.z} for la in self.layers],
            "n_joints": self.n_joints,
            "n_soft": self.n_soft,
        }

    def to_dict(self) -> dict:
        return {
            "layers": [
                {"d": la.d, "z": la.z, "tau": la.tau, "w": la.w, "beta": la.beta}
                for la in self.layers
            ],
            "joint_names": list(self.joint_names),
            "joint_ranges": [list(r) for r in self.joint_ranges],
            "n_soft": self.n_soft,
            "soft_sigma": self.soft_sigma,
        }

    @staticmethod
    def from_dict(data: dict) -> PvrnnConfig:
        try:
            layers = tuple(
                LayerConfig(
                    d=int(la["d"]),
                    z=int(la["z"]),
                    tau=float(la["tau"]),
                    w=float(la.get("w", 0.01)),
                    beta=float(la.get("beta", 1.0)),
                )
                for la in data["layers"]
            )
            return PvrnnConfig(
                layers=layers,
                joint_names=tuple(data["joint_names"]),
                joint_ranges=tuple(tuple(r) for r in data["joint_ranges"]),
                n_soft=int(data.get("n_soft", 10)),
                soft_sigma=float(data.get("soft_sigma", 0.05)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelConfigError(f"bad PV-RNN config {data!r}: {exc}") from exc


def paper_config(
    joint_names: tuple[str, ...] = PAPER_JOINTS,
    joint_ranges: tuple[tuple[float, float], ...] = PAPER_RANGES,
    w: float = 0.01,
    beta: float = 1.0,
) -> PvrnnConfig:
    """The paper's network: layer 1 (bottom) 60 d / 6 z / tau 3, layer 2 (top) 30 d / 3 z /
    tau 9."""
    return PvrnnConfig(
        layers=(LayerConfig(60, 6, 3.0, w, beta), LayerConfig(30, 3, 9.0, w, beta)),
        joint_names=joint_names,
        joint_ranges=joint_ranges,
    )


def parse_layers(text: str, w: list[float], beta: list[float]) -> tuple[LayerConfig, ...]:
    """Layers from `d:z:tau,d:z:tau,...` (bottom first); w and beta: one value or one per layer."""
    try:
        specs = [tuple(part.split(":")) for part in text.split(",") if part.strip()]
        sizes = [(int(d), int(z), float(tau)) for d, z, tau in specs]
    except ValueError as exc:
        raise ModelConfigError(
            f"layers {text!r}: expected d:z:tau per layer, comma separated (e.g. 60:6:3,30:3:9)"
        ) from exc
    n = len(sizes)
    ws, betas = _per_layer("w", w, n), _per_layer("beta", beta, n)
    return tuple(
        LayerConfig(d, z, tau, wi, bi) for (d, z, tau), wi, bi in zip(sizes, ws, betas, strict=True)
    )


def floats(text: str, option: str) -> list[float]:
    """One number, or one per layer separated by commas (`--w`, `--beta`).

    Raises:
        ModelConfigError: not numbers.
    """
    try:
        return [float(x) for x in str(text).split(",")]
    except ValueError:
        raise ModelConfigError(
            f"{option} {text}: give one number, or one per layer separated by commas"
        ) from None


def model_config(
    data: TeachingData,
    layers: str,
    w: str,
    beta: str,
    n_soft: int,
    soft_sigma: float,
    prefix: str = "",
) -> PvrnnConfig:
    """The network to train on `data`: layers as `d:z:tau,...` (bottom first), w and beta as
    one value or one per layer; errors name them with `prefix` (`--` for the options)."""
    return PvrnnConfig(
        layers=parse_layers(layers, floats(w, f"{prefix}w"), floats(beta, f"{prefix}beta")),
        joint_names=data.joint_names,
        joint_ranges=tuple(map(tuple, data.joint_ranges.tolist())),
        n_soft=n_soft,
        soft_sigma=soft_sigma,
    )


def _per_layer(name: str, values: list[float], n: int) -> list[float]:
    if len(values) == 1:
        return list(values) * n
    if len(values) != n:
        raise ModelConfigError(f"{name}: give one value or one per layer ({n}), got {values}")
    return list(values)
