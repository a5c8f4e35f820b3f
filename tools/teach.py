"""`torobo teach`: kinaesthetic teaching. The robot is made compliant (planner off, k_r = 0:
the target law only yields to the excess torque) and records its planner joints at the
planner rate while the arms are moved through movement patterns: in simulation by the
simulated experimenter (scripted along the teaching spec's patterns), on the real robot by a
person. The recording is saved as teaching data that `torobo train` accepts.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from torobo.build import build_loop
from torobo.config import load_robot_config, override
from torobo.configs import DEFAULT_MODEL, DEFAULT_ROBOT
from torobo.controllers.planners.hold import HoldPlanner
from torobo.controllers.recording.recorder import load_run
from torobo.hal.mujoco import Experimenter, HandImpedance, MujocoRobot
from torobo.pvrnn.checkpoint import load_model
from torobo.pvrnn.dataset import TeachingData
from torobo.pvrnn.errors import DataError
from torobo.pvrnn.spec import TeachingSpec
from torobo.tools.interaction.experiments import stamped
from torobo.tools.interaction.induction import ExperimenterSignals
from torobo.tools.interaction.session import INTERACTION
from torobo.tools.run import parse_settings

LEAD_IN_S = 1.0  # robot time [s] before the first taught cycle (the grip is taken up)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "teach",
        help="record teaching data by moving the compliant robot",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--patterns",
        default="AABBCCDD",
        help="the cycles to teach, one pattern letter per cycle (default AABBCCDD)",
    )
    p.add_argument(
        "--spec",
        default=None,
        help="teaching spec (.json/.yaml) of the patterns (default: the bundled "
        "model's, i.e. the paper's)",
    )
    p.add_argument("--out", default=None, help="teaching data .npz (default out/teach-<stamp>.npz)")
    p.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot YAML (default: bundled)")
    p.add_argument(
        "--stiffness",
        type=float,
        default=600.0,
        help="experimenter hand stiffness [N/m] (default 600: a firm teaching grip)",
    )
    p.add_argument("--damping", type=float, default=30.0, help="[N s/m] (default 30)")
    p.add_argument("--force-limit", type=float, default=40.0, help="[N] per hand (default 40)")
    p.add_argument("--seed", type=int, default=0, help="sensor noise seed")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a robot YAML setting (repeatable)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    spec = (
        TeachingSpec.load(args.spec)
        if args.spec
        else TeachingSpec.from_dict(load_model(DEFAULT_MODEL).spec)
    )
    unknown = sorted(set(args.patterns) - set(spec.pattern_names))
    if not args.patterns or unknown:
        raise DataError(
            f"--patterns {args.patterns!r}: use the spec's patterns "
            f"{', '.join(spec.pattern_names)}, one letter per cycle"
        )
    out = Path(args.out) if args.out else stamped("teach").with_suffix(".npz")
    if out.suffix != ".npz":
        raise DataError(f"--out {out}: teaching data is an .npz file, e.g. {out}.npz")
    config = override(
        load_robot_config(args.robot),
        {
            **INTERACTION,
            "controller.k_r": 0.0,
            "backend.mujoco.seed": args.seed,
            **parse_settings(args.set),
        },
    )
    if config.backend.type != "mujoco":
        raise DataError(
            f"{args.robot}: teaching by the simulated experimenter needs the MuJoCo backend; "
            "on the real robot, run it compliant (`torobo run CONFIG --planner hold --set "
            "controller.k_r=0 --set controller.k_p=...`) while a person moves the arms, and "
            "turn the recorded planner joints into teaching data (docs/pvrnn.md, CSV format)"
        )
    L, step_s = spec.cycle_length, 1.0 / config.control.planner_rate_hz
    if abs(spec.step_s - step_s) > 1e-9:
        raise DataError(
            f"the spec's patterns take {spec.step_s:g} s per step, the robot's planner runs "
            f"every {step_s:g} s (control.planner_rate_hz)"
        )
    if tuple(config.planner_joints) != spec.joint_names:
        raise DataError(
            f"the spec's joints {list(spec.joint_names)} are not the robot's planner "
            f"joints {config.planner_joints}"
        )
    script = np.vstack([*(spec.patterns[p] for p in args.patterns), spec.rest[None]])
    robot = MujocoRobot(config)
    robot.connect()
    try:
        experimenter = Experimenter(
            robot, HandImpedance(args.stiffness, args.damping, args.force_limit)
        )
        experimenter.guide(
            experimenter.kinematics.path(script),
            start_time=LEAD_IN_S,
            step_period=step_s,
            release_at_end=True,
        )
        loop = build_loop(
            config,
            robot,
            HoldPlanner(),
            folder=out.with_name(out.stem + "-recording"),
            mode="lockstep",
            hooks=[ExperimenterSignals(experimenter)],
            metadata={"planner": "none (kinaesthetic teaching)", "taught": args.patterns},
        )
        result = loop.run(LEAD_IN_S + len(script) * step_s + 1.0)
    finally:
        robot.close()
    if result.status != "completed":
        raise DataError(f"teaching stopped early ({result.status}: {result.reason})")
    theta = load_run(result.folder).signal("theta", "planner")
    first = round(LEAD_IN_S / step_s)
    taught = theta[first : first + len(args.patterns) * L]
    rms = float(np.sqrt(np.mean((taught - script[:-1]) ** 2)))
    names = list(spec.pattern_names)
    state_of = {pattern: state for state, pattern in spec.pfsm.states.items()}
    labels = np.array([[names.index(p) for p in args.patterns]])
    states = np.array([[spec.pfsm.state_names.index(state_of[p]) for p in args.patterns]])
    data = TeachingData(
        taught[None], [len(taught)], spec.joint_names, spec.joint_ranges, spec, labels, states
    )
    data.save(out)
    print(
        f"taught {len(args.patterns)} cycles ({args.patterns}), {len(taught)} steps; the "
        f"compliant robot followed the scripted hands to {rms:.3f} rad RMS -> {out} "
        f"(recording: {result.folder}); train with: torobo train {out} --out RUN"
    )
    return 0
