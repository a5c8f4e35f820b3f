"""`torobo view`: the figure of a real PV-RNN run, from a full and from a compact recording;
the rerun recording of a run saved to a file (no viewer, no socket), its forward kinematics
against MuJoCo's, and the PCA of the latent state; a folder that is no run is refused."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.recording.recorder import load_run
from torobo.tools.cli import main
from torobo.tools.view.series import series
from torobo.tools.view.stream import _at, kinematics_of, latent_pca


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A 3 s run of the bundled PV-RNN on the simulated robot, recorded full and compact."""
    base = tmp_path_factory.mktemp("view")
    out = {}
    for level in ("full", "compact"):
        folder = base / level
        args = ["run", "--planner", "pvrnn", "--duration", "3", "--record", level]
        assert main([*args, "--out", str(folder), "--quiet"]) == 0
        out[level] = folder
    return out


def test_view_draws_a_run_from_either_recording(runs, capsys):
    for level, folder in runs.items():
        assert main(["view", str(folder)]) == 0
        assert (folder / "view.png").stat().st_size > 30_000, level
    assert f"-> {runs['full'] / 'view.png'}" in capsys.readouterr().out


def test_view_3d_draws_the_arms_and_the_latent_state(runs):
    """`--3d`: the rerun view's 3D content as a still figure (the arms, d by PCA)."""
    assert main(["view", str(runs["compact"]), "--3d"]) == 0
    assert (runs["compact"] / "view_3d.png").stat().st_size > 30_000


def test_compact_series_are_the_full_ones_decimated(runs):
    """A compact run's signals come from its decimated table: every 10th tick, float32."""
    full, compact = load_run(runs["full"]), load_run(runs["compact"])
    t_full, q_full = series(full, "q")
    t, q = series(compact, "q")
    np.testing.assert_array_equal(t, t_full[::10].astype(np.float32))
    np.testing.assert_array_equal(q, q_full[::10].astype(np.float32))
    tau = series(compact, "tau_ext", compact.meta["planner_joints"])
    assert len(tau[0]) == len(t_full)  # kept at the control rate


def test_view_refuses_a_folder_that_is_no_run(tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == 2
    assert f"error: {tmp_path}: not a run folder (no run.json)" in capsys.readouterr().err


def test_rerun_recording_is_saved_to_a_file(runs, tmp_path, capsys):
    pytest.importorskip("rerun")
    path = tmp_path / "run.rrd"
    assert main(["view", str(runs["full"]), "--rerun", str(path)]) == 0
    assert path.read_bytes()[:4] == b"RRF2"  # rerun's file format
    assert path.stat().st_size > 100_000


def test_kinematics_match_mujoco(runs):
    """The 3D view places the planner joints and hands where MuJoCo does for the same
    angles."""
    run = load_run(runs["full"])
    kin = kinematics_of(run)
    config = load_robot_config(DEFAULT_ROBOT)
    model = mujoco.MjModel.from_xml_path(str(config.model_path))
    data = mujoco.MjData(model)
    q = run.signal("q")[-1]
    for name, value in zip(run.meta["joint_names"], q, strict=True):
        data.joint(name).qpos = value
    mujoco.mj_forward(model, data)
    joints, chains = kin.place(q)
    for name, at in zip(run.meta["planner_joints"], joints, strict=True):
        np.testing.assert_allclose(at, data.joint(name).xanchor, atol=1e-12)
    for chain, hand in zip(chains, ("left_arm/hand", "right_arm/hand"), strict=True):
        np.testing.assert_allclose(chain[-1], data.site(hand).xpos, atol=1e-12)


def test_latent_pca_keeps_the_largest_variance_first():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(500, 3)) * [5.0, 2.0, 0.5] @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    d = np.hstack([d, np.zeros((500, 7))])
    xyz = latent_pca(d)
    assert xyz.shape == (500, 3)
    np.testing.assert_allclose(xyz.std(axis=0), [5.0, 2.0, 0.5], rtol=0.1)
    assert latent_pca(d[:, :2]).shape == (500, 3)  # fewer units than 3: padded


def test_run_streams_live_to_a_rerun_file(tmp_path):
    """`torobo run --rerun FILE.rrd` streams the running loop (robot in 3D, excess torque,
    the planner's diagnostics) into the file."""
    pytest.importorskip("rerun")
    path = tmp_path / "live.rrd"
    args = ["run", "--planner", "hold", "--duration", "1", "--out", str(tmp_path / "run")]
    assert main([*args, "--rerun", str(path), "--quiet"]) == 0
    assert path.read_bytes()[:4] == b"RRF2"
    assert path.stat().st_size > 15_000  # 30 frames of the robot and its torques, compressed


def test_live_latent_axes_are_fitted_once_then_kept(tmp_path):
    """The live stream fits the PCA axes of d on the first LATENT_FIT_STEPS planner steps and
    keeps them (a point's place does not move as the run goes on)."""
    pytest.importorskip("rerun")
    from torobo.tools.view.stream import LATENT_FIT_STEPS, LiveStream, open_stream

    live = LiveStream(open_stream(str(tmp_path / "l.rrd"), "test"), None, 0.001, [])
    rng = np.random.default_rng(0)
    for _ in range(LATENT_FIT_STEPS - 1):
        live._log_latent("d_layer1", rng.normal(size=60))
    assert "d_layer1" not in live._axes
    live._log_latent("d_layer1", rng.normal(size=60))
    axes = live._axes["d_layer1"][1]
    np.testing.assert_allclose(axes @ axes.T, np.eye(3), atol=1e-12)
    for _ in range(20):
        live._log_latent("d_layer1", 5 + rng.normal(size=60))
    assert live._axes["d_layer1"][1] is axes


DEMO_SESSION = ["--steps", "30", "--first", "5", "--every", "20", "--duration", "10"]
"""A 3 s session of `torobo demo` (the README's), recorded compact as the demo records."""


def test_rerun_file_of_a_demo_session_with_the_hands_forces(tmp_path, capsys):
    """`torobo view SESSION --rerun F.rrd` on a session of `torobo demo` (compact: the hands'
    forces at the control rate, where the hands are at 100 Hz) writes the file, exit 0."""
    pytest.importorskip("rerun")
    out = tmp_path / "demo"
    assert main(["demo", *DEMO_SESSION, "--w", "0.01", "--no-video", "--out", str(out)]) == 0
    session = out / "sessions" / "model_w0.01_trained"
    run = load_run(session)
    assert run.meta["recording"] == "compact"
    assert len(series(run, "experimenter.force")[0]) == 10 * len(
        series(run, "experimenter.hand")[0]
    )
    path = tmp_path / "session.rrd"
    assert main(["view", str(session), "--rerun", str(path)]) == 0
    assert f"{session} -> {path}" in capsys.readouterr().out
    assert path.read_bytes()[:4] == b"RRF2"


def test_a_series_is_read_at_a_time_on_its_own_times():
    """A 1 kHz and a 100 Hz series of the same 3 s are each read at their own row for a time;
    past the end, their last row."""
    fast = (np.arange(3000) / 1000, np.arange(3000.0))
    slow = (np.arange(300) / 100, np.arange(300.0))
    assert (_at(fast, 0.25), _at(slow, 0.25)) == (250.0, 25.0)
    assert (_at(fast, 2.9995), _at(slow, 2.9995)) == (2999.0, 299.0)
