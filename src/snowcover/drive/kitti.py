"""The KITTI odometry / SemanticKITTI layout of a drive, read and written.

A sequence folder (KITTI's ``sequences/NN/``) holds::

    velodyne/NNNNNN.bin    x y z intensity, little-endian float32, the Velodyne frame
                           (x forward, y left, z up), one sweep a file
    labels/NNNNNN.label    where present: one little-endian uint32 a point, its lower 16
                           bits the SemanticKITTI class, its upper 16 the instance
    image_2/NNNNNN.png     the left colour camera
    calib.txt              "P0: ..." to "P3: ..." (3×4 projection matrices of the
                           rectified cameras, row by row) and "Tr: ..." (3×4, Velodyne ->
                           camera 0)
    poses.txt              camera 0 in the first camera 0's frame, 3×4 row by row, a line
                           a frame (SemanticKITTI keeps it here; KITTI's devkit in
                           ``poses/NN.txt`` two folders up, tried second)
    times.txt              seconds of each frame, a line a frame

Camera 2 sees ``P2 = K [I | b]`` of camera 0's rectified coordinates X0, so it stands at
X0 = -b (``b = K⁻¹ P2[:, 3]``) with camera 0's axes. The files nobody here changes
(calib.txt, poses.txt, times.txt) go into the snowy drive as they are. No GL here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..lidar.write import INSTANCE_SHIFT, LABEL_CLASS_MASK
from .log import LAYOUTS, Drive, DriveFrame, mean_up

SWEEPS, LABELS, IMAGES = "velodyne", "labels", "image_2"
CALIB, POSES, TIMES = "calib.txt", "poses.txt", "times.txt"
#: Bytes of one return in a .bin (x, y, z, intensity as float32) and of one .label entry.
POINT_BYTES, LABEL_BYTES = 16, 4
#: The lower 16 bits of a .label entry are the class, the upper 16 the instance (as lidar/ writes them).
CLASS_MASK, INSTANCE_SHIFT = LABEL_CLASS_MASK, INSTANCE_SHIFT
#: The calib.txt entries read: camera 2's projection and the Velodyne-to-camera-0 transform.
CAMERA_KEY, VELODYNE_KEY = "P2", "Tr"
#: Largest |RᵀR − I| entry (unitless) of a pose's or Tr's rotation: KITTI's files carry 6-9
#: significant digits; beyond this a matrix scales or shears.
ROTATION_TOLERANCE = 1e-3
#: The image file extensions tried for a frame, in order.
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg")


def _numbers(path: Path, line: str, where: str, count: int) -> np.ndarray:
    try:
        values = np.array([float(v) for v in line.split()], dtype=np.float64)
    except ValueError:
        raise InputError(path, f"{where}: not numbers ({line.strip()[:60]!r})") from None
    if len(values) != count:
        raise InputError(path, f"{where}: {len(values)} numbers, not {count}")
    if not np.isfinite(values).all():
        raise InputError(path, f"{where}: NaN or infinity")
    return values


def _rigid(m34: np.ndarray, path: Path, where: str) -> np.ndarray:
    m = np.vstack([m34.reshape(3, 4), (0.0, 0.0, 0.0, 1.0)])
    R = m[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > ROTATION_TOLERANCE:
        raise InputError(path, f"{where} is not a rotation and a translation")
    return m


def _text(path: Path, what: str) -> str:
    if not path.is_file():
        raise InputError(path, f"file not found (the drive's {what})")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(path, f"cannot read it: {e}") from None


def read_calib(path: Path) -> dict:
    """calib.txt -> {"P0": (3, 4), ..., "Tr": (4, 4)} float64; InputError naming the file
    where P2 or Tr is missing or malformed."""
    found = {}
    for n, line in enumerate(_text(path, "calibration").splitlines(), 1):
        if ":" not in line:
            continue
        key, rest = line.split(":", 1)
        found[key.strip()] = _numbers(path, rest, f"line {n} ({key.strip()})", 12)
    for key in (CAMERA_KEY, VELODYNE_KEY):
        if key not in found:
            raise InputError(path, f"no {key}: line ({'camera 2' if key == CAMERA_KEY else 'Velodyne to camera 0'})")
    out = {k: v.reshape(3, 4) for k, v in found.items()}
    out[VELODYNE_KEY] = _rigid(found[VELODYNE_KEY], path, "Tr")
    if not abs(np.linalg.det(out[CAMERA_KEY][:, :3])) > 0:
        raise InputError(path, "P2's left 3×3 is singular: not a camera")
    return out


def read_poses(path: Path) -> list[np.ndarray]:
    """poses.txt -> (4, 4) float64 camera-0-to-world matrices, a line each (blank lines skipped)."""
    lines = [(n, line) for n, line in enumerate(_text(path, "poses").splitlines(), 1) if line.strip()]
    return [_rigid(_numbers(path, line, f"line {n}", 12), path, f"the pose on line {n}") for n, line in lines]


def read_times(path: Path) -> list[float]:
    """times.txt -> seconds, a line each."""
    lines = [(n, line) for n, line in enumerate(_text(path, "times").splitlines(), 1) if line.strip()]
    return [float(_numbers(path, line, f"line {n}", 1)[0]) for n, line in lines]


def read_sweep(path: Path) -> np.ndarray:
    """A .bin -> (n, 4) float32 x y z intensity (the Velodyne frame); InputError for a
    size that is not whole returns, or NaN coordinates."""
    size = path.stat().st_size if path.is_file() else None
    if size is None:
        raise InputError(path, "file not found")
    if size % POINT_BYTES:
        raise InputError(path, f"{size} bytes is not a whole number of returns ({POINT_BYTES} bytes each: x y z "
                               "intensity as float32)")
    xyzi = np.fromfile(path, dtype="<f4").reshape(-1, 4)
    if not np.isfinite(xyzi[:, :3]).all():
        raise InputError(path, "holds NaN or infinite coordinates")
    return xyzi


def read_label_file(path: Path, points: int) -> np.ndarray:
    """A .label -> (points,) uint32; InputError where its length is another sweep's."""
    size = path.stat().st_size if path.is_file() else None
    if size is None:
        raise InputError(path, "file not found")
    if size != points * LABEL_BYTES:
        raise InputError(path, f"{size} bytes holds {size / LABEL_BYTES:g} labels; its sweep has {points} returns "
                               f"({points * LABEL_BYTES} bytes)")
    return np.fromfile(path, dtype="<u4")


def _image_of(folder: Path, stem: str) -> Path:
    for ext in IMAGE_EXTENSIONS:
        p = folder / f"{stem}{ext}"
        if p.is_file():
            return p
    raise InputError(folder / f"{stem}.png", "image not found (each sweep needs its camera frame)")


def _poses_path(folder: Path) -> Path:
    here = folder / POSES
    if here.is_file():
        return here
    devkit = folder.parent.parent / "poses" / f"{folder.name}.txt"
    return devkit if devkit.is_file() else here


def sniff(folder: Path) -> bool:
    """Whether ``folder`` is a KITTI sequence: it has velodyne/ or calib.txt."""
    return (folder / SWEEPS).is_dir() or (folder / CALIB).is_file()


def read(folder: Path) -> Drive:
    """The KITTI sequence in ``folder`` -> Drive. Every file's presence and size is
    checked before anything is read in full; InputError naming the first bad one."""
    from ..formats.image import read_with_pillow

    folder = Path(folder)
    sweep_dir = folder / SWEEPS
    if not sweep_dir.is_dir():
        raise InputError(sweep_dir, "folder not found (the drive's LiDAR sweeps, NNNNNN.bin)")
    sweeps = sorted(p for p in sweep_dir.glob("*.bin") if p.stem.isdigit())  # not ._000000.bin, not temporaries
    if not sweeps:
        raise InputError(sweep_dir, "holds no .bin sweeps named by their frame (000000.bin)")
    calib = read_calib(folder / CALIB)
    poses_path, times_path = _poses_path(folder), folder / TIMES
    poses, times = read_poses(poses_path), read_times(times_path)
    for path, what, n in ((poses_path, "poses", len(poses)), (times_path, "times", len(times))):
        if n != len(sweeps):
            raise InputError(path, f"{n} {what} for {len(sweeps)} sweeps in {sweep_dir}: they must count alike")
    label_dir = folder / LABELS
    labelled = label_dir.is_dir()
    K = np.array(calib[CAMERA_KEY][:, :3], dtype=np.float64)
    b = np.linalg.solve(K, calib[CAMERA_KEY][:, 3])
    cam0_to_cam2 = np.eye(4)
    cam0_to_cam2[:3, 3] = -b  # camera 2's centre in camera 0's rectified frame
    frames, counts, size = [], [], None
    for i, (sweep, pose, t) in enumerate(zip(sweeps, poses, times)):
        size_bytes = sweep.stat().st_size
        if size_bytes % POINT_BYTES:
            read_sweep(sweep)  # the message
        n = size_bytes // POINT_BYTES
        label = label_dir / f"{sweep.stem}.label" if labelled else None
        if label is not None and not label.is_file():
            label = None  # labels where present: this frame has none
        if label is not None and label.stat().st_size != n * LABEL_BYTES:
            read_label_file(label, n)  # the message
        image = _image_of(folder / IMAGES, sweep.stem)
        w_h = read_with_pillow(image, lambda im: (int(im.size[0]), int(im.size[1])))
        if size is not None and w_h != size:
            raise InputError(image, f"is {w_h[0]}×{w_h[1]} pixels; the drive's first image is {size[0]}×{size[1]}")
        size = w_h
        index = int(sweep.stem)
        frames.append(DriveFrame(index, float(t), sweep, label, image, pose @ calib[VELODYNE_KEY], pose @ cam0_to_cam2))
        counts.append(n)
    if not math.isfinite(K[0, 0]) or K[0, 0] <= 0:
        raise InputError(folder / CALIB, f"P2's focal length {K[0, 0]:g} is not a camera's")
    files = {CALIB: folder / CALIB, POSES: poses_path, TIMES: times_path}
    return Drive(folder, "kitti", tuple(frames), K, size, mean_up([f.sensor_to_world for f in frames]), files,
                 np.array(counts, np.int64))


LAYOUTS.register("kitti", read, name="KITTI odometry", sniff=sniff,
                 expected="velodyne/NNNNNN.bin, image_2/, calib.txt, poses.txt, times.txt")


# --- writing -----------------------------------------------------------------------------------
def matrix_line(m) -> str:
    """A 3×4 (or the top of a 4×4) matrix as KITTI writes it: 12 numbers, row by row."""
    return " ".join(f"{v:.12e}" for v in np.asarray(m, np.float64)[:3, :4].ravel())


def write_calib(path: Path, projections: dict, velodyne_to_camera0) -> None:
    """calib.txt: "P0: ..." for each of ``projections`` (name -> (3, 4)), then "Tr: ..."."""
    lines = [f"{k}: {matrix_line(v)}" for k, v in projections.items()] + [f"Tr: {matrix_line(velodyne_to_camera0)}"]
    path.write_text("\n".join(lines) + "\n")


def write_poses(path: Path, poses) -> None:
    path.write_text("".join(matrix_line(p) + "\n" for p in poses))


def write_times(path: Path, times) -> None:
    path.write_text("".join(f"{t:.6e}\n" for t in times))


def write_sweep_files(bin_path: Path, label_path: Path, xyzi: np.ndarray, labels: np.ndarray) -> None:
    """(n, 4) x y z intensity and (n,) uint32 labels (class | instance << 16) to a .bin and
    a .label (the paths as given: the caller makes them atomic)."""
    np.ascontiguousarray(xyzi, dtype="<f4").tofile(bin_path)
    np.ascontiguousarray(labels, dtype="<u4").tofile(label_path)
