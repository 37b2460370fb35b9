"""Photographs in a data set: the ``[[photos]]`` entries of a spec, and their samples.

Each entry names one RGB-D photo (``image``) or a folder of them (``glob``, the other
paths then naming each photo's files with ``{stem}``, its file name without the
extension); paths are relative to the spec's folder. A photo's sample keeps the photo's
camera (its intrinsics and up: no orbit, no pose) and its size; only the snow is drawn
from the spec's [snow]. Its clean image is the photo's own pixels, its snowy one
``composite.snowy_photo``'s (the photo's bytes wherever no snow lies), and the mask,
the layers and the COCO annotation are the scene samples' (``sample.LAYOUT``).
"""

from __future__ import annotations

import glob
import hashlib
import json
import time
from pathlib import Path

import numpy as np

from ..errors import InputError, ParamError, SnowcoverError
from ..params import did_you_mean, unknown_names
from ..photo.source import Disparity, PhotoSource

#: The keys of a [[photos]] entry.
PATH_KEYS = ("depth", "intrinsics", "exclude")
INLINE_K = ("fx", "fy", "cx", "cy")
PHOTO_KEYS = ("image", "glob", *PATH_KEYS, "depth_scale", "disparity", *INLINE_K, "fov", "up",
              "exclude_labels", "stride", "max_depth", "unseen", "depth_model")
DISPARITY_KEYS = ("focal", "baseline", "doffs")
#: What a glob entry's paths name each photo's files by: its file name without the extension.
STEM = "{stem}"


# --- the spec's entries --------------------------------------------------------------------------
def parse(base: Path, entries) -> tuple:
    """The [[photos]] entries -> a tuple of PhotoSource (absolute paths), in order, a glob's
    matches sorted. Each photo's files are checked (``PhotoSource.check``); a mistake is
    one ParamError naming the entry (1 = the first) and the photo."""
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise ParamError("photos must be [[photos]] tables, each with image (or glob), depth and intrinsics")
    out = []
    for n, entry in enumerate(entries, 1):
        where = f"[[photos]] #{n}"
        try:
            images = _images(base, entry)
        except ParamError as e:
            raise ParamError(f"{where}: {e}") from None
        for image in images:
            try:
                source = _source(base, entry, image)
                source.check()
            except (ParamError, InputError) as e:
                raise ParamError(f"{where} ({_name(base, image)}): {e}") from None
            out.append(source)
    if len(set(s.image for s in out)) != len(out):
        twice = sorted({_name(base, s.image) for s in out if [t.image for t in out].count(s.image) > 1})
        raise ParamError(f"photos: {', '.join(twice)} given more than once")
    return tuple(out)


def _images(base: Path, entry: dict) -> list:
    unknown = set(entry) - set(PHOTO_KEYS)
    if unknown:
        raise ParamError(f"unknown key(s) {unknown_names(unknown, PHOTO_KEYS)}; an entry takes "
                         f"{', '.join(PHOTO_KEYS)}")
    if ("image" in entry) == ("glob" in entry):
        raise ParamError("give image (one photo) or glob (a folder of them), not " +
                         ("both" if "image" in entry else "neither"))
    if "depth" not in entry:
        raise ParamError("'depth' is missing (the photo's depth or disparity map)")
    for key in ("image", "glob", *PATH_KEYS):
        if key in entry and not isinstance(entry[key], str):
            raise ParamError(f"{key} must be a file name, not {entry[key]!r}")
    if "image" in entry:
        if STEM in entry["image"]:
            raise ParamError(f"image names one photo; {STEM} goes with glob")
        return [_path(base, entry["image"])]
    if STEM not in entry["depth"]:
        raise ParamError(f"depth must name each photo's depth with {STEM} (its file name without the "
                         f"extension), as in \"depth/{STEM}.png\"; {entry['depth']!r} names one file for all")
    from PIL import Image

    images = set(Image.registered_extensions())
    pattern = _path(base, entry["glob"])
    found = sorted(str(Path(p).resolve()) for p in glob.glob(pattern, recursive=True)
                   if Path(p).suffix.lower() in images and Path(p).is_file())
    if not found:
        raise ParamError(f"glob {entry['glob']!r} matches no image in {Path(pattern).parent}")
    return found


def _path(base: Path, name: str) -> str:
    return name if Path(name).is_absolute() else str(base / name)


def _source(base: Path, entry: dict, image: str) -> PhotoSource:
    stem = Path(image).stem
    paths = {k: str(Path(_path(base, entry[k].replace(STEM, stem))).resolve()) for k in PATH_KEYS if k in entry}
    if paths.get("depth") == image:
        raise ParamError("depth names the photo itself")
    inline = [k for k in INLINE_K if k in entry]
    K = None
    if inline:
        if len(inline) != len(INLINE_K):
            raise ParamError(f"inline intrinsics need all of {', '.join(INLINE_K)} (pixels); "
                             f"missing {', '.join(k for k in INLINE_K if k not in entry)}")
        fx, fy, cx, cy = (entry[k] for k in INLINE_K)
        K = ((fx, 0.0, cx), (0.0, fy, cy), (0.0, 0.0, 1.0))
    up = entry.get("up", "auto")
    return PhotoSource(image, paths["depth"], intrinsics=paths.get("intrinsics"), K=K, fov=entry.get("fov"),
                       up=up if isinstance(up, str) else tuple(up) if isinstance(up, list) else up,
                       depth_scale=entry.get("depth_scale"), disparity=_disparity(entry.get("disparity")),
                       exclude=paths.get("exclude"), exclude_labels=_labels(entry.get("exclude_labels", [])),
                       stride=entry.get("stride", "auto"), max_depth=entry.get("max_depth"),
                       unseen=entry.get("unseen", "solid"), depth_model=entry.get("depth_model", "surface"))


def _labels(v) -> tuple:
    if not isinstance(v, list):
        raise ParamError(f"exclude_labels must be a list of whole numbers, not {v!r}")
    return tuple(v)


def _disparity(table):
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ParamError("disparity must be a table {focal = px, baseline = metres, doffs = px}")
    unknown = set(table) - set(DISPARITY_KEYS)
    if unknown:
        name = sorted(unknown)[0]
        raise ParamError(f"disparity: unknown key {name!r}{did_you_mean(name, DISPARITY_KEYS)}; it takes "
                         f"{', '.join(DISPARITY_KEYS)}")
    missing = [k for k in ("focal", "baseline") if k not in table]
    if missing:
        raise ParamError(f"disparity needs {' and '.join(missing)}")
    return Disparity(table["focal"], table["baseline"], table.get("doffs", 0.0))


def _name(base: Path, path: str) -> str:
    """A file as records name it: relative to the spec's folder where it lies below it."""
    try:
        return Path(path).relative_to(base).as_posix()
    except ValueError:
        return path


def _depth(spec, shot, draw) -> str:
    """The record's line on the snow's depth: the spec's [snow] thickness, or a photo's own
    default (photo.shot.PHOTO_SNOW_DEPTH_M)."""
    from ..photo.shot import PHOTO_SNOW_DEPTH_M
    from ..snow.derive import depth_line

    params = draw.params if "thickness" in spec.snow else draw.params.replace(thickness=None)
    return depth_line(shot.scene, params, PHOTO_SNOW_DEPTH_M, "a photo's default, a light fall")


def entry(source: PhotoSource, base: Path) -> dict:
    """A photo as JSON values, its paths as ``_name`` gives them (record.json's "photo")."""
    d = source.disparity
    return {"image": _name(base, source.image), "depth": _name(base, source.depth),
            "intrinsics": None if source.intrinsics is None else _name(base, source.intrinsics),
            "K": None if source.K is None else [list(map(float, row)) for row in source.K],
            "fov": source.fov, "up": source.up if isinstance(source.up, str) else [float(v) for v in source.up],
            "depth_scale": source.depth_scale,
            "disparity": None if d is None else {"focal": d.focal, "baseline": d.baseline, "doffs": d.doffs},
            "exclude": None if source.exclude is None else _name(base, source.exclude),
            "exclude_labels": list(source.exclude_labels), "stride": source.stride, "max_depth": source.max_depth,
            "unseen": source.unseen, "depth_model": source.depth_model}


def digest(photos: tuple, base: Path) -> dict:
    """The photos as spec.json records them: how many, and a SHA-256 of every entry (files
    and options, not the files' bytes), so a set is never grown or resumed with photos
    added, removed, reordered or read otherwise."""
    text = json.dumps([entry(s, base) for s in photos], sort_keys=True).encode()
    return {"photos": len(photos), "sha256": hashlib.sha256(text).hexdigest()}


# --- a photo's sample ----------------------------------------------------------------------------
def camera_record(shot) -> dict:
    """The photo's camera as record.json holds it: its size, its own K (OpenCV: pixel
    (0, 0)'s centre at (0, 0), unlike a scene sample's), up in camera axes, the
    world_from_camera rotation, ``camera_to_world`` in OpenGL axes (x right, y up, looking
    down -z) and ``world_to_camera_opencv``, as a scene sample's camera."""
    cam = shot.camera
    K = cam.intrinsics
    view = cam.view()
    w, h = shot.size
    return {"width": w, "height": h, "fov_y_deg": cam.fov,
            "fx": float(K[0, 0]), "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2]),
            "K": K.tolist(), "K_pixel_centres": "OpenCV: pixel (0, 0)'s centre at (0, 0)",
            "up_camera": [float(v) for v in shot.up], "world_from_camera": shot.rotation.tolist(),
            "up_auto": None if shot.up_found is None else {"inlier_share": float(shot.up_found[0]),
                                                           "angle_deg": float(shot.up_found[1]),
                                                           "not_the_ground": shot.up_rejected},
            "camera_to_world": np.linalg.inv(view).tolist(),
            "world_to_camera_opencv": (np.diag([1.0, -1.0, -1.0, 1.0]) @ view).tolist()}


def render(worker, draw, base: dict) -> dict:
    """Sample ``draw`` of a photo (``draw.photo``), as ``sample.Worker._render`` returns one:
    {"record", "seconds", "write"}; a photo that cannot be read: a failed record."""
    from ..snow import derive
    from .._version import __version__
    from ..photo.composite import snowy_photo
    from ..photo.source import draw as draw_shot
    from .coco import coco_rle

    spec = worker.spec
    t0 = time.perf_counter()
    try:
        shot = worker.shot(draw.photo)
    except SnowcoverError as e:
        return {"record": {**base, "status": "failed", "error": str(e)}, "seconds": {}}
    r = worker.renderer(shot.size)
    t1 = time.perf_counter()
    frame = draw_shot(r, shot, draw.params)
    snowy = snowy_photo(frame, shot.image)
    t2 = time.perf_counter()
    # thresholded as stored (float16), so mask.png is exactly coverage.npy >= threshold
    mask = frame.mask & (frame.snow.astype(np.float16) >= spec.mask_threshold)
    record = {
        **base, "status": "done",
        "photo": {**entry(draw.photo, Path(spec.path).parent), "stride_used": shot.stride},
        "meshes": [{"instance": i + 1, "name": m.name} for i, m in enumerate(shot.scene.meshes)],
        "camera": camera_record(shot),
        "snow": {k: list(v) if isinstance(v, tuple) else v for k, v in draw.params.to_dict().items()},
        "resolved": {"thickness": derive.thickness(shot.scene, draw.params), "depth": _depth(spec, shot, draw),
                     "ring_radius": derive.ring_radius(draw.params, derive.sky_view(shot.scene, draw.params))},
        "mask_threshold": spec.mask_threshold,
        "coverage_mean": float(frame.snow[frame.mask].mean()) if frame.mask.any() else 0.0,
        "coco": coco_rle(mask),
        "renderer": r.info["renderer"], "snowcover": __version__,
    }
    name = base["folder"].rsplit("/", 1)[-1]
    return {"record": record, "seconds": {"load": t1 - t0, "render": t2 - t1, "record": time.perf_counter() - t2},
            "write": lambda: worker._write(spec, name, frame, snowy, shot.image, mask, record)}


def from_spec(base: Path, data: dict) -> tuple:
    """The [[photos]] entries (dataset/photos.py), and what does not apply to photos: a
    photo's camera and size are its own, so [camera] and size are for scenes only, and
    poses (a camera per sample) do not mix with photos."""
    if "photos" not in data:
        return ()
    if "poses" in data:
        raise ParamError("poses give each sample's camera in a scene, and a photo's camera is its own: "
                         "give poses or [[photos]], not both")
    if "scenes" not in data:
        for key, what in (("camera", "[camera] ranges move the camera round a scene"),
                          ("size", "size is the image size of a scene's samples"),
                          ("up", "up is the scene files' up axis (a photo's goes in its entry)")):
            if key in data:
                raise ParamError(f"{what}, and this spec has only photos, each drawn by its own camera "
                                 f"(intrinsics and up) at its own size: remove {what.split()[0]}")
    return parse(base, data["photos"])
