"""Helpers shared by the PV-RNN tests."""

from __future__ import annotations


def own_spec() -> dict:
    """A user's spec: two joints, three patterns (one given by samples), a 3-state PFSM."""
    return {
        "joint_names": ["j1", "j2"],
        "joint_ranges": [[-1.0, 1.0], [-1.0, 1.0]],
        "rest": [0.0, 0.0],
        "cycle_length": 10,
        "patterns": {
            "up": {"j1": [{"amplitude": 0.4, "from": 0.0, "to": 1.0}]},
            "down": {"j2": [{"amplitude": -0.4, "from": 0.0, "to": 1.0}]},
            "wave": {
                "samples": [
                    [0.0, 0.0],
                    [0.1, 0.1],
                    [0.2, 0.1],
                    [0.3, 0.0],
                    [0.2, -0.1],
                    [0.1, -0.2],
                    [0.0, -0.1],
                    [-0.1, 0.0],
                    [-0.1, 0.0],
                    [0.0, 0.0],
                ]
            },
        },
        "pfsm": {
            "initial": "X",
            "states": {
                "X": {"pattern": "up", "next": {"X": 0.5, "Y": 0.5}},
                "Y": {"pattern": "down", "next": {"Z": 1.0}},
                "Z": {"pattern": "wave", "next": {"Z": 0.2, "X": 0.8}},
            },
        },
    }


def tiny_training_config(spec, layers=((12, 2, 2.0), (6, 1, 6.0)), w=0.01):
    """A small PV-RNN for the spec's joints (fast enough for unit tests)."""
    from torobo.pvrnn.config import LayerConfig, PvrnnConfig

    return PvrnnConfig(
        layers=tuple(LayerConfig(d, z, tau, w) for d, z, tau in layers),
        joint_names=spec.joint_names,
        joint_ranges=tuple(map(tuple, spec.joint_ranges.tolist())),
    )
