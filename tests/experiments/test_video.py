"""Videos: skipped with a reason when there is no GL, a real MP4 when EGL works."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.experiments.run import RunRequest
from resadapt.experiments.video import FINAL_HOLD_S, FPS, TextOverlay, render_run_video

REQUEST = RunRequest("arm", "residual", "payload", {}, 1.0, 0)


@pytest.mark.parametrize("backend", ["invalid", "glfw"])
def test_video_is_skipped_cleanly_without_gl(tmp_path, monkeypatch, backend):
    monkeypatch.setenv("MUJOCO_GL", backend)  # glfw without a display cannot make a context
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    message = render_run_video(REQUEST, tmp_path)
    assert message.startswith("video skipped: no OpenGL"), message
    assert backend in message and "\n" not in message
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_one_second_video_with_egl(tmp_path, monkeypatch):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    monkeypatch.setenv("MUJOCO_GL", "egl")
    message = render_run_video(REQUEST, tmp_path)
    if message.startswith("video skipped"):
        pytest.skip(message)
    assert message.startswith("video: "), message
    path = tmp_path / "video.mp4"
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(path))
    expected = round(1.0 * FPS) + 1 + round(FINAL_HOLD_S * FPS)  # t = 0 .. 1 s, then the hold
    assert abs(frames - expected) <= 1 and seconds == pytest.approx(expected / FPS, abs=0.1)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    assert tuple(meta["size"]) == (640, 480)
    first = np.frombuffer(next(reader), np.uint8).reshape(480, 640, 3)
    reader.close()
    assert first[8:60, 8:200].max() > 200  # the overlay text is there
    assert [p.name for p in tmp_path.iterdir()] == ["video.mp4"]


def test_overlay_draws_text_in_place():
    frame = np.zeros((120, 200, 3), np.uint8)
    TextOverlay().draw(frame, ["t =  1.23 s", "payload 12.0 kg"])
    assert frame[:50, :150].max() > 200 and frame[60:].max() == 0
