"""Animations: a snowfall over its timeline, or a turntable round a snowy scene, to a video.

``animate`` steps a :class:`~snowcover.snowfall.fall.Snowfall` from frame to frame (at the
timeline's step) and draws each frame's instant, the camera orbiting as the timeline's
camera keys say (or spinning, ``turntable``). Frames go to an MP4 (imageio's ffmpeg
plugin, H.264), a GIF (Pillow) or a folder of PNGs; the file is written under a temporary
name and renamed when complete, so an interrupted run leaves nothing half-written.
Imported lazily by the command line.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from .camera import DEFAULT_AZIMUTH_DEG, DEFAULT_ELEVATION_DEG, DEFAULT_FOV_DEG, Camera
from .errors import MissingExtra, OutputError, ParamError
from .outputs import os_cause

#: What an animation can be written as, by the output's extension ("" is a folder of PNGs).
VIDEO_EXTENSIONS = {".mp4": "mp4", ".gif": "gif", "": "frames"}
#: Frames and frame rate when none are given; a turntable's turn, degrees over the frames.
DEFAULT_FRAMES, DEFAULT_FPS, TURN_DEG = 48, 12, 360.0
#: H.264 wants even image sides (yuv420p); the encoder's quality (imageio-ffmpeg: 0-10).
MP4_QUALITY = 7
MAX_FRAMES, MAX_FPS = 100_000, 240


def output_kind(path) -> str:
    """'mp4', 'gif' or 'frames' (a folder, for a path without an extension)."""
    p = Path(path)
    kind = VIDEO_EXTENSIONS.get(p.suffix.lower())
    if kind is None:
        raise OutputError(p, f"unsupported animation type {p.suffix}; use .mp4, .gif or a folder name")
    return kind


def frame_times(duration_h: float, frames: int) -> np.ndarray:
    """(frames,) float64 hours: the first frame at 0, the last at the end of the snowfall."""
    return np.linspace(0.0, duration_h, frames) if frames > 1 else np.array([duration_h])


def camera_at(scene, timeline, t: float, index: int, frames: int, aspect: float, turntable: bool,
              orbit: dict) -> Camera:
    """The camera of frame ``index``: the orbit options, the timeline's camera keys at ``t``
    over them, and with ``turntable`` the azimuth turned by TURN_DEG over the frames."""
    keys = dict(orbit)
    if timeline is not None:
        keys.update(timeline.camera_at(t))
    azimuth = keys.get("azimuth", DEFAULT_AZIMUTH_DEG)
    if turntable:
        azimuth += TURN_DEG * index / max(frames, 1)
    return Camera.orbit(scene, azimuth, keys.get("elevation", DEFAULT_ELEVATION_DEG), keys.get("distance"),
                        keys.get("fov", DEFAULT_FOV_DEG), aspect=aspect)


class _Writer:
    """Frames into an MP4, a GIF or a folder of PNGs, under a temporary name until closed."""

    def __init__(self, path: Path, kind: str, fps: int, size):
        self.path, self.kind, self.fps = path, kind, fps
        parent = path.parent if str(path.parent) else Path(".")
        if kind == "frames":
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=parent))
        else:
            fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=parent)
            os.close(fd)
            self.tmp = Path(name)
        self.frames = []
        self.count = 0
        self._mp4 = None
        if kind == "mp4":
            import imageio.v2 as imageio

            from .extras import require

            try:
                require("mp4")
            except MissingExtra:
                self.tmp.unlink(missing_ok=True)
                raise

            w, h = size
            if w % 2 or h % 2:
                raise ParamError(f"an MP4 (H.264) needs even image sides, not {w}x{h}")
            self._mp4 = imageio.get_writer(str(self.tmp), format="FFMPEG", fps=fps, codec="libx264",
                                           quality=MP4_QUALITY, pixelformat="yuv420p", macro_block_size=1,
                                           ffmpeg_log_level="error")

    def add(self, image: np.ndarray):
        if self.kind == "frames":
            from PIL import Image

            Image.fromarray(image).save(self.tmp / f"frame_{self.count:05d}.png", compress_level=1)
        elif self.kind == "mp4":
            self._mp4.append_data(image)
        else:
            self.frames.append(image)
        self.count += 1

    def close(self):
        if self.kind == "mp4":
            self._mp4.close()
        elif self.kind == "gif":
            from PIL import Image

            images = [Image.fromarray(f) for f in self.frames]
            images[0].save(self.tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=int(round(1000 / self.fps)), loop=0, optimize=False)
        if self.kind == "frames":
            if self.path.exists():
                shutil.rmtree(self.path)
            os.replace(self.tmp, self.path)
        else:
            os.chmod(self.tmp, 0o644)
            os.replace(self.tmp, self.path)

    def abort(self):
        if self._mp4 is not None:
            try:
                self._mp4.close()
            except Exception:  # the encoder may already be gone; the file is removed anyway
                pass
        if self.kind == "frames":
            shutil.rmtree(self.tmp, ignore_errors=True)
        else:
            self.tmp.unlink(missing_ok=True)


def _remove_made(folder):
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


def animate(scene, path, renderer, params, timeline=None, frames: int = DEFAULT_FRAMES,
            fps: int = DEFAULT_FPS, turntable: bool = False, orbit: dict | None = None, aov=None,
            control=None, progress=None) -> dict:
    """Render the snowfall of ``timeline`` (or, without one, the scene as it is, which is
    a turntable) into ``path`` (.mp4, .gif, or a folder of PNGs). ``aov``: a folder that
    gets each frame's intermediates (frame_NNNNN/). Returns counts and timings."""
    from .outputs import write_aovs
    from .progress import bar
    from .snowfall.fall import Snowfall

    kind = output_kind(path)
    if not 1 <= frames <= MAX_FRAMES or not 1 <= fps <= MAX_FPS:
        raise ParamError(f"--frames must be in [1, {MAX_FRAMES}] and --fps in [1, {MAX_FPS}]")
    path = Path(path)
    if timeline is None:
        turntable = True
    w, h = renderer.size
    fall = Snowfall(scene, timeline, params) if timeline is not None else None
    times = frame_times(timeline.duration_h, frames) if timeline is not None else np.zeros(frames)
    made_aov = aov is not None and not Path(aov).exists()  # made here, so removed again on failure
    if made_aov:
        try:
            Path(aov).mkdir()
        except OSError as e:
            raise OutputError(aov, os_cause(e)) from e
    writer = _Writer(path, kind, fps, (w, h))
    steps = bar(frames, "frames", "frame", progress)
    t0 = time.perf_counter()
    try:
        for i, t in enumerate(times):
            camera = camera_at(scene, timeline, float(t), i, frames, w / h, turntable, orbit or {})
            if fall is not None:
                fall.run(renderer.engine, float(t), control=control)
                instant = fall.instant()
            else:
                instant = None
            if aov is not None:
                frame = renderer.render(scene, camera, params, control, instant=instant)
                write_aovs(Path(aov) / f"frame_{i:05d}", frame)
                image = frame.image()
            else:
                image = renderer.image(scene, camera, params, control, instant=instant)
            writer.add(np.ascontiguousarray(image))
            steps.update()
        writer.close()
    except OSError as e:
        writer.abort()
        _remove_made(aov if made_aov else None)
        raise OutputError(path, os_cause(e)) from e
    except BaseException:
        writer.abort()
        _remove_made(aov if made_aov else None)
        raise
    finally:
        steps.close()
    elapsed = time.perf_counter() - t0
    return {"frames": frames, "seconds": elapsed, "fps_rendered": frames / elapsed if elapsed > 0 else 0.0,
            "steps": 0 if fall is None else fall.steps_taken}
