"""A session's video."""

from __future__ import annotations

import pytest

from torobo.configs import DEFAULT_MODEL
from torobo.tools.interaction.schedule import Schedule
from torobo.tools.interaction.session import SessionSettings, run_session

pytestmark = pytest.mark.integration


def test_video_of_a_session(tmp_path):
    """The video recorder films the robot with the experimenter's hands marked and writes an
    MP4 (skipped where this machine has no OpenGL for offscreen rendering)."""
    from torobo.hal.errors import RenderingUnavailableError
    from torobo.tools.interaction.video import VideoRecorder

    recorders = []

    def film(robot, experimenter):
        recorders.append(
            VideoRecorder(
                robot,
                experimenter,
                control_rate_hz=1000.0,
                planner_every=100,
                fps=5,
                size=(160, 120),
                start=50,
                stop=70,
            )
        )
        return recorders

    settings = SessionSettings(
        model=str(DEFAULT_MODEL), schedule=Schedule(first=50, every=40, duration=30, steps=80)
    )
    try:
        run_session(settings, tmp_path / "run", extra_hooks=film)
    except RenderingUnavailableError as exc:
        pytest.skip(f"no offscreen rendering here: {exc}")
    (recorder,) = recorders
    assert len(recorder.frames) == 11  # steps 50..70 at 5 frames per second (0.2 s)
    assert recorder.frames[0].shape == (120, 160, 3)
    assert recorder.save(tmp_path / "v.mp4").stat().st_size > 1000
