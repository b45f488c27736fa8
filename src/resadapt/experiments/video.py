"""MP4 videos of a run from a tracking camera (MuJoCo offscreen rendering, imageio-ffmpeg).

The run is executed again (same request, same seed, so the same trajectory) with a frame hook:
every 1/fps s of simulated time the plant is rendered, the time, controller and payload are
written on the frame, and the frame is streamed to ffmpeg. Nothing is held in memory.

MuJoCo picks its OpenGL backend once, when ``mujoco`` is first imported (``MUJOCO_GL``: egl for
headless GPUs/software EGL, osmesa, glfw with a display). The command line has imported mujoco
long before a video is asked for, so :func:`render_run_video` renders in a child process whose
``MUJOCO_GL`` defaults to ``egl``. When no GL context can be made there, the video is skipped
with a message saying why; the run itself is unaffected. :func:`execute_with_video` renders in
the current process (whatever backend it has).
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from resadapt.experiments.run import RunOutcome, RunRequest, execute, resolve

VIDEO_NAME = "video.mp4"
FPS = 30
WIDTH, HEIGHT = 640, 480
EXIT_NO_GL = 3
FINAL_HOLD_S = 1.0  # the last frame (with the outcome written on it) is held this long
RICH_RENDERING = os.environ.get("RESADAPT_VIDEO_RICH", "") not in ("", "0")  # shadows etc.
VIDEO_HINT = "videos need imageio-ffmpeg: pip install 'resadapt[video]'"

class NoGLError(RuntimeError):
    """No OpenGL context could be created for offscreen rendering."""


# ----------------------------------------------------------------------------- text overlay


class TextOverlay:
    """Anti-aliased text stamped onto RGB frames (matplotlib's FreeType renderer, no figures)."""

    def __init__(self, size_px: int = 14):
        from matplotlib import font_manager
        from matplotlib.ft2font import FT2Font

        self.font = FT2Font(font_manager.findfont("DejaVu Sans Mono"))
        self.font.set_size(size_px, 72)
        self.line_height = int(round(size_px * 1.45))
        self.size_px = size_px

    @functools.lru_cache(maxsize=256)  # noqa: B019 - bounded, one overlay per video
    def _bitmap(self, text: str) -> tuple[np.ndarray, int]:
        """(alpha in [0, 1] of shape (h, w), descent [px]) of one line."""
        self.font.set_text(text, 0.0)
        self.font.draw_glyphs_to_bitmap(antialiased=True)
        image = np.asarray(self.font.get_image(), dtype=np.float32) / 255.0
        return image, int(round(self.font.get_descent() / 64.0))

    def draw(self, frame: np.ndarray, lines: Sequence[str], x: int = 8, y: int = 6) -> np.ndarray:
        """Write ``lines`` top-left on ``frame`` (H, W, 3 uint8, modified in place) over a
        translucent dark box."""
        lines = [line for line in lines if line]
        if not lines:
            return frame
        bitmaps = [self._bitmap(line) for line in lines]
        height, width = frame.shape[:2]
        box_w = min(width - x, max(b.shape[1] for b, _ in bitmaps) + 10)
        box_h = min(height - y, self.line_height * len(lines) + 6)
        region = frame[y:y + box_h, x:x + box_w]
        region[:] = (region * 0.45).astype(np.uint8)
        for i, (alpha, descent) in enumerate(bitmaps):
            baseline = y + 4 + self.line_height * (i + 1) - (self.line_height - self.size_px) // 2
            bottom = baseline + descent
            top = bottom - alpha.shape[0]
            left = x + 5
            t0, l0 = max(top, 0), max(left, 0)
            t1, l1 = min(bottom, height), min(left + alpha.shape[1], width)
            if t1 <= t0 or l1 <= l0:
                continue
            a = alpha[t0 - top:t1 - top, l0 - left:l1 - left, None]
            patch = frame[t0:t1, l0:l1].astype(np.float32)
            frame[t0:t1, l0:l1] = (patch * (1.0 - a) + 255.0 * a).astype(np.uint8)
        return frame


# ----------------------------------------------------------------------------- rendering


def _writer(path: Path, width: int, height: int, fps: int):
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ImportError(VIDEO_HINT) from None
    gen = imageio_ffmpeg.write_frames(
        str(path), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24",
        pix_fmt_out="yuv420p", quality=7, macro_block_size=8, ffmpeg_log_level="error",
    )
    gen.send(None)
    return gen


def make_renderer(model, width: int, height: int):
    """A ``mujoco.Renderer``; NoGLError (with the reason) when no GL context can be made."""
    try:
        import mujoco
    except Exception as exc:  # e.g. RuntimeError on an invalid MUJOCO_GL
        raise NoGLError(f"{type(exc).__name__}: {exc}") from None
    vis = model.vis.global_
    vis.offwidth = max(int(vis.offwidth), width)
    vis.offheight = max(int(vis.offheight), height)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # ImportError, mujoco.FatalError, AttributeError from a bad backend
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise NoGLError(f"{type(exc).__name__}: {message}") from None


class FrameRecorder:
    """Renders the robot every 1/fps s of simulated time and streams frames to an MP4."""

    def __init__(self, request: RunRequest, path: Path, fps: int = FPS, width: int = WIDTH,
                 height: int = HEIGHT):
        self.request, self.path = request, Path(path)
        self.fps, self.width, self.height = fps, width, height
        self.overlay = TextOverlay()
        self.robot = self.renderer = self.camera = self.writer = None
        self.next_t = 0.0
        self.frames = 0
        self._last: np.ndarray | None = None
        self._tmp = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix}")
        spec, scenario, _, _ = resolve(request)
        self.scenario = scenario.name
        self.camera_spec = spec.camera  # how this robot is framed (RobotSpec.camera)

    # -- hooks for run.execute
    def on_build(self, robot) -> None:
        import mujoco

        self.robot = robot
        self.renderer = make_renderer(robot.model, self.width, self.height)
        cam = mujoco.MjvCamera()
        settings = self.camera_spec
        body = settings.body
        body_id = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_BODY, body) if body else -1
        if body and body_id < 0:
            raise ValueError(f"camera body {body!r} is not a body of the {self.request.robot} "
                             "model (RobotSpec.camera)")
        # A free camera whose look-at point is moved to the tracked body's frame every frame
        # (not mjCAMERA_TRACKING, which follows the subtree centre of mass: that moves with
        # swinging limbs, and is stale when a robot edits body masses at run time).
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = settings.lookat
        self._track_id = body_id if body_id >= 0 else None
        cam.distance = settings.distance
        cam.azimuth = settings.azimuth
        cam.elevation = settings.elevation
        self.camera = cam
        # Shadows and floor reflections cost ~5x the frame time under software EGL (llvmpipe).
        self._off_flags = [] if RICH_RENDERING else [mujoco.mjtRndFlag.mjRND_SHADOW,
                                                      mujoco.mjtRndFlag.mjRND_REFLECTION]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = _writer(self._tmp, self.width, self.height, self.fps)
        self._frame(record=None)

    def on_step(self, _step: int) -> None:
        if self.robot.data.time + 1e-9 >= self.next_t:
            try:
                record = self.robot.record()
            except Exception:
                record = None
            self._frame(record)

    # -- frames
    def _lines(self, record: dict | None, extra: str = "") -> list[str]:
        r = self.request
        t = float(self.robot.data.time)
        payload = None
        if record is not None and "payload_mass" in record:
            payload = float(np.asarray(record["payload_mass"]).reshape(-1)[0])
        else:
            payload = _config_payload(self.robot)
        lines = [f"t = {t:5.2f} s", f"{r.robot} {r.controller} | {self.scenario}"]
        if payload is not None:
            lines.append(f"payload {payload:5.1f} kg")
        if extra:
            lines.append(extra)
        return lines

    def _frame(self, record: dict | None, extra: str = "") -> None:
        if self._track_id is not None:
            self.camera.lookat[:] = self.robot.data.xpos[self._track_id]
        self.renderer.update_scene(self.robot.data, camera=self.camera)
        for flag in self._off_flags:
            self.renderer.scene.flags[flag] = False
        pixels = np.array(self.renderer.render(), dtype=np.uint8, copy=True)
        self.overlay.draw(pixels, self._lines(record, extra))
        self.writer.send(np.ascontiguousarray(pixels))
        self._last = pixels
        self.frames += 1
        self.next_t += 1.0 / self.fps

    def finish(self, outcome: RunOutcome | None) -> Path:
        """Write the outcome on a final held frame, close the file and move it in place."""
        if outcome is not None and self.robot is not None:
            s = outcome.summary
            verdict = (f"FELL at {s['survived_s']:.2f} s" if s["fell"]
                       else f"done: {s['survived_s']:.2f} s")
            self._frame(None, extra=verdict)
            for _ in range(int(FINAL_HOLD_S * self.fps) - 1):
                self.writer.send(self._last)
                self.frames += 1
        self.close()
        os.replace(self._tmp, self.path)
        return self.path

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


def _config_payload(robot) -> float | None:
    """The configured payload [kg], for robots whose config has one (not every robot's)."""
    payload = getattr(robot.config, "payload", None)
    mass = getattr(payload, "mass", None)
    return float(mass) if isinstance(mass, (int, float)) else None


@dataclass(frozen=True)
class Video:
    path: Path
    frames: int
    fps: int


def execute_with_video(request: RunRequest, out_dir: Path, fps: int = FPS, width: int = WIDTH,
                       height: int = HEIGHT, name: str = VIDEO_NAME) -> tuple[RunOutcome, Video]:
    """Run ``request`` in this process while rendering ``out_dir/name``.

    Raises NoGLError (before simulating anything) if this process cannot render. The outcome's
    timing figures include rendering time; use the plain run for timing.
    """
    recorder = FrameRecorder(request, Path(out_dir) / name, fps, width, height)
    try:
        outcome = execute(request, on_step=recorder.on_step, on_build=recorder.on_build)
        path = recorder.finish(outcome)
    except BaseException:
        recorder.close()
        if recorder._tmp.exists():
            recorder._tmp.unlink()
        raise
    return outcome, Video(path, recorder.frames, fps)


# ----------------------------------------------------------------------------- child process


def _child_env(env: dict[str, str] | None = None) -> dict[str, str]:
    out = dict(os.environ if env is None else env)
    out.setdefault("MUJOCO_GL", "egl")
    return out


def render_run_videos(jobs: Sequence[tuple[RunRequest, Path]], fps: int = FPS,
                      width: int = WIDTH, height: int = HEIGHT,
                      env: dict[str, str] | None = None) -> list[str]:
    """Render each ``(request, out_dir)`` to ``out_dir/video.mp4``, in parallel child
    processes; returns one message per job (where the video is, or why it was skipped)."""
    procs = []
    for request, out_dir in jobs:
        cmd = [sys.executable, "-m", "resadapt.experiments.video",
               "--request", json.dumps(asdict(request)), "--out", str(out_dir),
               "--fps", str(fps), "--width", str(width), "--height", str(height)]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True, env=_child_env(env)))
    messages = []
    for proc in procs:
        stdout, stderr = proc.communicate()
        messages.append(_message(proc.returncode, stdout, stderr))
    return messages


def _message(returncode: int, stdout: str, stderr: str) -> str:
    last = stdout.strip().splitlines()[-1] if stdout.strip() else ""
    try:
        reply = json.loads(last)
    except json.JSONDecodeError:
        reply = {}
    if returncode == 0 and reply.get("path"):
        return f"video: {reply['path']} ({reply.get('frames')} frames)"
    if returncode == EXIT_NO_GL:
        return (f"video skipped: no OpenGL for offscreen rendering "
                f"(MUJOCO_GL={reply.get('mujoco_gl')!r}: {reply.get('reason')}); "
                "try MUJOCO_GL=egl or MUJOCO_GL=osmesa")
    detail = reply.get("reason") or (stderr.strip().splitlines()[-1] if stderr.strip()
                                     else f"exit status {returncode}")
    return f"video failed: {detail}"


def render_run_video(request: RunRequest, out_dir: Path) -> str:
    """Re-run ``request`` and write ``out_dir/video.mp4``; returns what happened, in one line."""
    return render_run_videos([(request, Path(out_dir))])[0]


def _main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m resadapt.experiments.video")
    p.add_argument("--request", required=True, help="RunRequest fields as JSON")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--fps", type=int, default=FPS)
    p.add_argument("--width", type=int, default=WIDTH)
    p.add_argument("--height", type=int, default=HEIGHT)
    args = p.parse_args(argv)
    gl = os.environ.get("MUJOCO_GL", "")

    def reply(code: int, **fields) -> int:
        print(json.dumps({"mujoco_gl": gl, **fields}))
        return code

    request = RunRequest(**json.loads(args.request))
    try:  # probe GL on a tiny model before simulating anything
        import mujoco

        probe = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        make_renderer(probe, 16, 16).close()
    except NoGLError as exc:
        return reply(EXIT_NO_GL, reason=str(exc))
    except Exception as exc:
        return reply(EXIT_NO_GL, reason=f"{type(exc).__name__}: {exc}")
    try:
        outcome, video = execute_with_video(request, args.out, args.fps, args.width, args.height)
    except NoGLError as exc:
        return reply(EXIT_NO_GL, reason=str(exc))
    except Exception as exc:
        return reply(1, reason=f"{type(exc).__name__}: {exc}")
    return reply(0, path=str(video.path), frames=video.frames,
                 survived_s=outcome.summary["survived_s"])


if __name__ == "__main__":
    raise SystemExit(_main())
