"""A run in the rerun viewer: the planner joints and the hands in 3D (forward kinematics of the
robot's MuJoCo model from the recorded angles) with the experimenter's forces as arrows, every
recorded signal as a time series, and the PV-RNN's deterministic state d of each layer
projected by PCA to 3 dimensions (as in the paper's appendix). `log_run` sends a recorded run;
`live_hooks` stream a running one. Against the timeline `time` (robot time [s]).

rerun is an optional extra (`pip install torobo-hri[view]`). A viewer we start listens on
127.0.0.1 only; a saved `.rrd` file needs no viewer and opens no socket."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from torobo.config import load_robot_config
from torobo.configs import ROBOTS_DIR
from torobo.controllers.recording.recorder import Run, load_run
from torobo.controllers.recording.ticks import Tick
from torobo.errors import ToroboError
from torobo.tools.view.series import planner_layers, series

if TYPE_CHECKING:
    import rerun as rr  # an extra (`view`): imported where used

PORT = 9876
"""The viewer's gRPC port on 127.0.0.1."""
FRAME_HZ = 30.0
"""Rate of the 3D frames [Hz of robot time]."""
SIGNAL_HZ = 100.0
"""Rate of the time series of tick signals [Hz of robot time] (a compact recording's rate)."""
LATENT_FIT_STEPS = 50
"""Planner steps whose d fixes the live stream's PCA axes (5 s at 10 Hz)."""
ARROW_M_PER_N = 0.01
"""Length of a force arrow [m] per newton."""
HANDS = ("left_arm/hand", "right_arm/hand")
"""The hand sites of the model (the experimenter holds them)."""
_SPAWNED: list[int] = []  # the port of the viewer this process started, once it has


class ViewError(ToroboError, RuntimeError):
    """rerun is not installed, or its viewer does not start."""


@dataclass
class Stream:
    """A rerun recording stream and where it goes (a file, or the viewer's address)."""

    rec: rr.RecordingStream
    where: str


def open_stream(target: str, name: str) -> Stream:
    """A stream to a new viewer on 127.0.0.1 (`target` "spawn") or into the file `target`.

    Raises:
        ViewError: rerun is not installed, or the viewer did not start.
    """
    try:
        import rerun as rr
    except ImportError:
        raise ViewError("--rerun needs rerun: pip install 'torobo-hri[view]'") from None
    rec = rr.RecordingStream("torobo-hri", recording_id=name)
    if target != "spawn":
        rec.save(target)
        return Stream(rec, target)
    try:
        if not _SPAWNED:  # one viewer for all the streams of a command (the demo's sessions)
            rr.Viewer.spawn(port=PORT, extra_args=("--bind", "127.0.0.1"))
            _SPAWNED.append(PORT)
    except Exception as exc:  # no display, no graphics adapter, port taken, ...
        raise ViewError(
            f"the rerun viewer did not start ({exc}); save to a file instead: --rerun FILE.rrd"
        ) from None
    url = f"rerun+http://127.0.0.1:{PORT}/proxy"
    rec.connect_grpc(url)
    return Stream(rec, url)


class Kinematics:
    """Positions [m] of the planner joints and the hands from joint angles.

    Args:
        model_path: the robot's MJCF; joint_names: the angles' joints (config order);
        planner_joints: the joints to place.
    """

    def __init__(self, model_path: Path, joint_names: Sequence[str], planner_joints: Sequence[str]):
        self.model = mujoco.MjModel.from_xml_path(str(model_path))
        self.data = mujoco.MjData(self.model)
        jid = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joint_names]
        self._qadr = self.model.jnt_qposadr[jid]
        self._planner = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in planner_joints
        ]
        self._arms = [
            [i for i, j in enumerate(planner_joints) if j.startswith(h.split("/")[0])]
            for h in HANDS
        ]
        self._hands = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, h) for h in HANDS]

    def place(self, q: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """(planner joint positions (J, 3), per arm its chain: joints then hand (n, 3))."""
        self.data.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        joints = self.data.xanchor[self._planner].copy()
        chains = [
            np.vstack([joints[arm], self.data.site_xpos[h]])
            for arm, h in zip(self._arms, self._hands, strict=True)
            if h >= 0
        ]
        return joints, chains


def kinematics_of(run: Run) -> Kinematics:
    """The kinematics of the robot a run was recorded on (its config, else the bundled model
    of the same name)."""
    meta = run.meta
    try:
        path = load_robot_config(meta["config_path"]).model_path
    except Exception:  # the config moved or changed since: the bundled model it named
        path = ROBOTS_DIR / meta["config"]["model"]
    return Kinematics(path, meta["joint_names"], meta["planner_joints"])


def log_robot(
    rec,
    kin: Kinematics,
    q: np.ndarray,
    force: np.ndarray | None = None,
    hand: np.ndarray | None = None,
) -> None:
    """One 3D frame at the stream's current time: joints, arm chains, hand forces (2, 3)."""
    import rerun as rr

    joints, chains = kin.place(q)
    rec.log("robot/joints", rr.Points3D(joints, radii=0.02, labels=None))
    rec.log("robot/arms", rr.LineStrips3D(chains, radii=0.008))
    if force is not None and hand is not None:
        rec.log(
            "robot/experimenter_force",
            rr.Arrows3D(origins=hand, vectors=force * ARROW_M_PER_N, colors=[220, 40, 40]),
        )


def log_run(stream: Stream, folder: str | Path) -> None:
    """Send the run recorded in `folder`: its signals, the robot in 3D, the PV-RNN's d."""
    import rerun as rr

    rec, run = stream.rec, load_run(folder, control=True)
    for table in ("ticks", "decimated", "planner"):
        data = run.tables.get(table)
        if (
            data is None
            or not len(data)
            or (
                table == "ticks"
                and "decimated" in run.tables
                and run.tables["decimated"] is not None
            )
        ):
            continue  # a compact run's signals come from its decimated table
        rate = 1.0 / float(run.meta["control_period_s"])
        every = max(1, round(rate / SIGNAL_HZ)) if table == "ticks" else 1
        t = np.asarray(data["time"][::every], dtype=float)
        times = [rr.TimeColumn("time", duration=t)]
        assert data.dtype.names is not None  # a table is a structured array
        for column in data.dtype.names:
            if column == "time":
                continue
            values = np.asarray(data[column][::every], dtype=float)
            rec.send_columns(
                f"signals/{table}/{column}",
                indexes=times,
                columns=rr.Scalars.columns(scalars=values),
            )
    q = series(run, "q")
    if q is not None:
        kin = kinematics_of(run)
        force, hand = series(run, "experimenter.force"), series(run, "experimenter.hand")
        t = q[0]
        step = max(1, round(1.0 / FRAME_HZ / max(float(np.median(np.diff(t))), 1e-9)))
        for i in range(0, len(t), step):
            rec.set_time("time", duration=float(t[i]))
            f = h = None
            if force is not None and hand is not None:  # each on its own table's times
                f, h = _at(force, t[i]).reshape(2, 3), _at(hand, t[i]).reshape(2, 3)
            log_robot(rec, kin, q[1][i], f, h)
    _log_latent(rec, run)
    rec.flush()


def _at(signal: tuple[np.ndarray, np.ndarray], t: float) -> np.ndarray:
    """The row of a (time, values) series at time `t` [s]: the first at or after it, the last
    past its end. A compact run records the hands' forces at the control rate but where the
    hands are in its decimated table, so each series is looked up on its own times."""
    times, values = signal
    return values[min(int(np.searchsorted(times, t)), len(times) - 1)]


def latent_pca(d: np.ndarray) -> np.ndarray:
    """The rows of d (steps, units) projected on their first three principal components."""
    centred = d - d.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    out = centred @ vt[:3].T
    return np.pad(out, ((0, 0), (0, 3 - out.shape[1])))


def _log_latent(rec, run: Run) -> None:
    import rerun as rr

    for name in planner_layers(run, "d_layer"):
        path = run.signal(name, "planner")
        if path.ndim < 2 or len(path) < 3:
            continue
        t = run.signal("time", "planner")  # there: planner_layers finds layers only beside it
        xyz = latent_pca(path)
        rec.log(f"pvrnn/{name}/path", rr.LineStrips3D([xyz], radii=0.01), static=True)
        rec.send_columns(
            f"pvrnn/{name}/now",
            indexes=[rr.TimeColumn("time", duration=t)],
            columns=rr.Points3D.columns(positions=xyz).partition(np.ones(len(xyz), dtype=int)),
        )


class LiveStream:
    """A loop hook streaming a running loop: the robot in 3D every 1/FRAME_HZ of robot time
    (with the experimenter's forces where one acts), the excess torque of the planner joints
    and, at every planner step, the planner's scalar diagnostics and the PV-RNN's d of each
    layer by PCA (the axes fitted on its first `LATENT_FIT_STEPS` steps, then kept)."""

    signals: Sequence = ()

    def __init__(
        self,
        stream: Stream,
        kin: Kinematics,
        period: float,
        planner_idx: list[int],
        experimenter=None,
    ) -> None:
        self.rec, self.kin, self.experimenter = stream.rec, kin, experimenter
        self.every = max(1, round(1.0 / FRAME_HZ / period))
        self.planner_idx = planner_idx
        self._latent: dict[str, list[np.ndarray]] = {}
        self._axes: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def __call__(self, tick: Tick) -> None:
        import rerun as rr

        rec = self.rec
        if tick.planner_step is not None:
            rec.set_time("time", duration=float(tick.state.time))
            for key, value in tick.planner_step.diagnostics.items():
                value = np.atleast_1d(np.asarray(value, dtype=float))
                if value.size == 1:
                    rec.log(f"signals/planner/{key}", rr.Scalars(value))
                elif key.startswith("d_layer"):
                    self._log_latent(key, value)
        if tick.index % self.every:
            return
        rec.set_time("time", duration=float(tick.state.time))
        excess = np.linalg.norm(tick.excess.raw[self.planner_idx])
        rec.log("signals/ticks/excess_torque_norm", rr.Scalars([excess]))
        f = h = None
        if self.experimenter is not None:
            values = self.experimenter.values()
            f = values["experimenter.force"].reshape(2, 3)
            h = values["experimenter.hand"].reshape(2, 3)
        log_robot(rec, self.kin, tick.state.position, f, h)

    def _log_latent(self, name: str, d: np.ndarray) -> None:
        import rerun as rr

        seen = self._latent.setdefault(name, [])
        seen.append(d)
        if name not in self._axes:
            if len(seen) < LATENT_FIT_STEPS:
                return
            rows = np.array(seen)
            mean = rows.mean(axis=0)
            self._axes[name] = (mean, np.linalg.svd(rows - mean, full_matrices=False)[2][:3])
        mean, axes = self._axes[name]
        path = (np.array(seen) - mean) @ axes.T
        self.rec.log(f"pvrnn/{name}/path", rr.LineStrips3D([path], radii=0.01))
        self.rec.log(f"pvrnn/{name}/now", rr.Points3D(path[-1:], radii=0.05))


def live_hooks(target: str, name: str, config, experimenter=None) -> list:
    """The hooks that stream a loop of the robot of `config` to `target` (see
    `open_stream`), with the forces of `experimenter` where one acts."""
    stream = open_stream(target, name)
    kin = Kinematics(config.model_path, config.joint_names, config.planner_joints)
    idx = [config.joint_names.index(j) for j in config.planner_joints]
    return [LiveStream(stream, kin, 1.0 / config.control.rate_hz, idx, experimenter)]
