"""One sample of a data set: a pure function of (spec, index), rendered and written.

A :class:`Worker` holds what a process reuses between samples: one Renderer (its own GL
context) and each scene loaded once. ``Worker.make(index)`` draws the sample from the
spec, renders the snowy picture with the layers the spec asks for (``layers``; all by
default) and its clean twin, reads back only the targets those need, and writes them into
the sample's folder atomically (a hidden temporary folder renamed into place when
complete). Everything written is a function of the spec and the index, so the same sample
made again, by any worker, gives the same bytes.
"""

from __future__ import annotations

import functools
import json
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np
from PIL import Image

from ..snow import derive
from .._version import __version__
from ..builtin import DEMO_SCENE_NAME
from ..camera import Camera
from ..errors import SnowcoverError
from ..passes.readback import read_layers
from ..srgb import linear_to_srgb, to_uint8
from .coco import coco_rle
from .layout import (LAYER_NEEDS, LAYERS, LAYOUT, MIN_DIGITS, PNG_COMPRESS_LEVEL, PNG_LEVELS,  # noqa: F401
                     SAMPLES, _layers, output_keys, output_record)
from .spec import Draw, Spec


def folder_name(index: int) -> str:
    """The folder of sample ``index`` inside ``samples/``: "000042" (whatever the count)."""
    return str(index).zfill(MIN_DIGITS)


def _png(path: Path, image: np.ndarray, level: int = PNG_COMPRESS_LEVEL):
    Image.fromarray(image).save(path, format="PNG", compress_level=level)


def camera_record(camera: Camera, size) -> dict:
    """Intrinsics and extrinsics of ``camera`` for an image of ``size`` (w, h) pixels.

    Pixel (0, 0) is the top-left pixel and covers [0, 1] x [0, 1], so the principal point
    is (w / 2, h / 2); pixels are square. ``camera_to_world`` is in OpenGL axes (x right,
    y up, looking down -z); ``world_to_camera_opencv`` in OpenCV's (x right, y down,
    looking down +z), so that K @ (R p + t) projects a world point p to pixels."""
    w, h = size
    fy = (h / 2.0) / math.tan(math.radians(camera.fov) / 2.0)
    view = camera.view()
    opencv = np.diag([1.0, -1.0, -1.0, 1.0]) @ view
    return {
        "width": w, "height": h, "fov_y_deg": camera.fov,
        "fx": fy, "fy": fy, "cx": w / 2.0, "cy": h / 2.0,
        "K": [[fy, 0.0, w / 2.0], [0.0, fy, h / 2.0], [0.0, 0.0, 1.0]],
        "near": camera.near, "far": camera.far,
        "eye": list(camera.eye), "target": list(camera.target), "up": list(camera.up),
        "camera_to_world": np.linalg.inv(view).tolist(),
        "world_to_camera_opencv": opencv.tolist(),
    }


#: Low bits of a float32 dropped to index the sRGB table (what is left: sign, exponent and 7
#: mantissa bits, 65536 buckets). A bucket spans a relative width of 2^-7, under one 8-bit
#: sRGB step everywhere in [0, 1] (the steepest, relative to c, is 255 * 1.055 / 2.4 * c^(1/2.4)
#: < 113 steps per unit of ln c), so the 8-bit value changes at most once inside a bucket.
SRGB_BUCKET_SHIFT = 16


def _encode(c: np.ndarray) -> np.ndarray:
    """The reference: Frame.image's encoding, to_uint8(linear_to_srgb(c)), uint8."""
    with np.errstate(invalid="ignore"):  # (NaN, in the tables' buckets of NaNs)
        return to_uint8(linear_to_srgb(c))


@functools.cache
def _srgb_tables() -> tuple:
    """(low, high, threshold) per bucket of float32 bit patterns: the 8-bit sRGB value of a
    bucket's patterns below ``threshold`` (uint32 bit pattern) is ``low``, from it on
    ``high``; each found by bisecting the reference itself, so the table gives its bytes.
    Made once per process (about 10 ms)."""
    first = np.arange(1 << (32 - SRGB_BUCKET_SHIFT), dtype=np.int64) << SRGB_BUCKET_SHIFT
    last = first + (1 << SRGB_BUCKET_SHIFT) - 1
    low, high = (_encode(b.astype(np.uint32).view(np.float32)) for b in (first, last))
    steps = low != high
    a, b, want = first[steps], last[steps], high[steps]  # the reference gives low at a, want at b
    while np.any(b - a > 1):
        m = (a + b) // 2
        up = _encode(m.astype(np.uint32).view(np.float32)) == want
        a, b = np.where(up, a, m), np.where(up, m, b)
    threshold = np.full(first.size, np.iinfo(np.uint32).max, np.uint32)  # (no step in the bucket)
    threshold[steps] = b
    return low, high, threshold


def _srgb(layers) -> np.ndarray | None:
    """(H, W, 3) uint8 sRGB of read_layers' linear colour ((H, W, 3) float32), the bytes of
    Frame.image, by table (a third of the time of the power function), or None where the
    colour was not read."""
    if layers.color is None:
        return None
    low, high, threshold = _srgb_tables()
    bits = np.ascontiguousarray(layers.color, dtype=np.float32).view(np.uint32)
    bucket = bits >> SRGB_BUCKET_SHIFT
    return np.where(bits >= threshold[bucket], high[bucket], low[bucket])


class Worker:
    """Makes samples of one spec in this process: one Renderer, scenes loaded once each.

    A sample's files are written by a thread of its own while the next sample renders
    (PNG and zlib work let go of the GIL), at most one sample behind, so a sample's arrays
    are never held twice over."""

    def __init__(self, spec: Spec):
        from concurrent.futures import ThreadPoolExecutor

        self.spec = spec
        self._renderer = None
        self._scenes: dict = {}
        self._shot = None  # (PhotoSource, Shot or the error reading it): the last photo's
        self.bare_targets: dict = {}  # id(scene) -> the LiDAR's bare Target ([lidar] bare)
        self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="snowcover-write")
        self._pending = None

    def renderer(self, size=None):
        """The worker's one Renderer, drawing at ``size`` (w, h) pixels (None: the spec's,
        for scenes; a photo's sample is drawn at the photo's size)."""
        size = tuple(self.spec.size if size is None else size)
        if self._renderer is None:
            from ..renderer import Renderer

            self._renderer = Renderer(size)
        self._renderer.resize(size)  # (nothing when it draws at that size already)
        return self._renderer

    def shot(self, source):
        """The photo ``source`` (a PhotoSource) read into a Shot, kept until another photo
        is read (samples of a photo come one after another; a folder of photos would not
        fit in memory at once). The next one is read before this one is let go, so the
        renderer's cache, keyed by the scene object's id, never meets a new scene at the
        old one's address."""
        if self._shot is None or self._shot[0] != source:
            try:
                found = source.read(seed=self.spec.seed)
            except SnowcoverError as e:
                found = e
            self._shot = (source, found)
        found = self._shot[1]
        if isinstance(found, SnowcoverError):
            raise found
        return found

    def scene(self, path: str):
        """The scene at ``path``, loaded once (a file that cannot be read fails every time
        with the same error, read once)."""
        if path not in self._scenes:
            import warnings

            from ..formats import load
            from ..scene import Unit

            try:
                with warnings.catch_warnings():  # a repaired mesh is still a usable sample
                    warnings.simplefilter("ignore")
                    if path == DEMO_SCENE_NAME:  # (the spec found no file of that name)
                        from ..demo import demo_scene

                        self._scenes[path] = demo_scene()
                    else:
                        unit = None if self.spec.unit is None else Unit.named(self.spec.unit,
                                                                              f"the spec's unit {self.spec.unit}")
                        self._scenes[path] = load(path, up=self.spec.up, unit=unit)
            except SnowcoverError as e:
                self._scenes[path] = e
        found = self._scenes[path]
        if isinstance(found, SnowcoverError):
            raise found
        return found

    def close(self):
        """Wait for the last files, then free the renderer and its context."""
        self._writer.shutdown(wait=True)
        if self._renderer is not None:
            self._renderer.release()
            self._renderer = None

    def camera(self, draw: Draw, scene) -> Camera:
        if draw.pose is not None:
            return Camera.from_matrix(draw.pose, draw.fov).for_image(scene, self.spec.size[0] / self.spec.size[1])
        w, h = self.spec.size
        return Camera.orbit(scene, draw.azimuth, draw.elevation, draw.distance, draw.fov, aspect=w / h)

    def make(self, index: int) -> dict:
        """Make sample ``index`` and write it; returns {"record": ..., "seconds": {stage: s}}.
        A sample whose scene cannot be read returns a record with status "failed"."""
        return self.submit(index).result()

    def make_many(self, indices) -> list:
        """Make these samples, each written while the next renders; their results in order."""
        return [f.result() for f in [self.submit(i) for i in indices]]

    def submit(self, index: int):
        """Render sample ``index`` now and write it in the background: a Future of
        ``make``'s result (done once the sample's folder is in place)."""
        from concurrent.futures import Future

        result = self._render(index)
        if "write" not in result:
            done = Future()
            done.set_result(result)
            return done
        write = result.pop("write")
        if self._pending is not None:
            self._pending.result()  # at most one sample waits to be written

        def finish():
            t = time.perf_counter()
            write()
            result["seconds"]["encode and write"] = time.perf_counter() - t
            return result

        self._pending = self._writer.submit(finish)
        return self._pending

    def _render(self, index: int) -> dict:
        spec = self.spec
        draw = spec.draw(index)
        name = folder_name(index)
        base = {"index": index, "folder": f"{SAMPLES}/{name}", "scene": spec.scene_name(draw.scene)}
        if draw.photo is not None:
            from . import photos

            return photos.render(self, draw, base)
        t0 = time.perf_counter()
        try:
            scene = self.scene(draw.scene)
        except SnowcoverError as e:
            return {"record": {**base, "status": "failed", "error": str(e)}, "seconds": {}}
        r = self.renderer()
        camera = self.camera(draw, scene)
        t1 = time.perf_counter()
        r.draw(scene, camera, draw.params)
        r.ctx.finish()
        t2 = time.perf_counter()
        layers = _layers(spec)
        frame = read_layers(r.targets, {LAYER_NEEDS[n] for n in layers if n in LAYER_NEEDS})
        t3 = time.perf_counter()
        # the clean twin drawn and read back, where it is asked for
        clean = r.image(scene, camera, draw.params, snow=False) if "clean.png" in layers else None
        t4 = time.perf_counter()
        extra, swept, lidar_s = {}, None, 0.0
        if spec.lidar is not None:
            from .lidar import sweeps

            extra, swept, lidar_s = sweeps(self, scene, draw.params, camera, index)
            t4 += lidar_s
        # thresholded as stored (float16), so mask.png is exactly coverage.npy >= threshold
        mask = frame.mask & (frame.snow.astype(np.float16) >= spec.mask_threshold)
        record = {
            **base, "status": "done",
            "meshes": [{"instance": i + 1, "name": m.name} for i, m in enumerate(scene.meshes)],
            "camera": camera_record(camera, spec.size),
            "snow": {k: list(v) if isinstance(v, tuple) else v for k, v in draw.params.to_dict().items()},
            "resolved": {"thickness": derive.thickness(scene, draw.params), "depth": derive.depth_line(scene, draw.params),
                         "unit": {"metres": scene.unit.metres, "said": scene.unit.said},
                         "ring_radius": derive.ring_radius(draw.params, derive.sky_view(scene, draw.params))},
            "mask_threshold": spec.mask_threshold,
            "coverage_mean": float(frame.snow[frame.mask].mean()) if frame.mask.any() else 0.0,
            "coco": coco_rle(mask),
            "renderer": r.info["renderer"], "snowcover": __version__,
            **({"lidar": swept} if swept is not None else {}),
        }
        seconds = {"load": t1 - t0, "render": t2 - t1, "read-back": t3 - t2, "clean twin": t4 - t3 - lidar_s,
                   **({"lidar": lidar_s} if swept is not None else {}), "record": time.perf_counter() - t4}
        return {"record": record, "seconds": seconds,
                "write": lambda: self._write(spec, name, frame, _srgb(frame), clean, mask, record, extra)}

    @staticmethod
    def _write(spec: Spec, name: str, frame, snowy: np.ndarray, clean: np.ndarray, mask: np.ndarray,
               record: dict, extra: dict | None = None):
        """The files of a sample that the spec's ``layers`` name, and record.json, into a
        hidden temporary folder renamed into place at the end. frame: a Frame, or
        passes.readback.read_layers' layers (None where not asked for); snowy, clean: (H, W,
        3) uint8 sRGB or None where not asked for; mask: (H, W) bool; extra: more files,
        name -> write(path) (a [lidar] sweep's)."""
        samples = Path(spec.out) / SAMPLES
        final = samples / name
        tmp = samples / f".{name}.{os.getpid()}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        try:
            level = getattr(spec, "png_compress_level", None)
            level = PNG_COMPRESS_LEVEL if level is None else level
            files = {
                "snowy.png": lambda p: _png(p, snowy, level),
                "clean.png": lambda p: _png(p, clean, level),
                "coverage.npy": lambda p: np.save(p, frame.snow.astype(np.float16)),
                "coverage.png": lambda p: _png(p, to_uint8(frame.snow), level),
                "mask.png": lambda p: _png(p, np.where(mask, 255, 0).astype(np.uint8), level),
                "depth.npy": lambda p: np.save(p, frame.depth.astype(np.float32)),
                "normal.npy": lambda p: np.save(p, frame.normal.astype(np.float16)),
                "snow_depth.npy": lambda p: np.save(p, frame.thickness.astype(np.float16)),
                "instance.png": lambda p: _png(p, (frame.instance + 1).astype(np.uint16), level),  # 0: background
            }
            for layer in _layers(spec):
                files[layer](tmp / layer)
            for extra_name, write in (extra or {}).items():
                write(tmp / extra_name)
            (tmp / "record.json").write_text(json.dumps(record, indent=1, sort_keys=True))
            if final.exists():  # made meanwhile by another run: the same bytes
                shutil.rmtree(tmp)
            else:
                os.replace(tmp, final)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
