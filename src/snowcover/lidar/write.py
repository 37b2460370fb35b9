"""A sweep written to disk, by the file's extension; every file complete or not there.

- ``.npz``: numpy arrays ``points`` (N, 3) float32 world (y up), ``range`` (N,) float32 m,
  ``ring`` (N,) uint16, ``azimuth`` (N,) float32 deg, ``intensity`` (N,) float32 in
  [0, 1], ``label`` (N,) uint32, ``snow_depth`` (N,) float32 world units, ``mesh`` (N,)
  int32, ``sensor_to_world`` (4, 4) float64, ``mesh_names`` (k,) str, ``sensor`` str,
  ``elevations_deg`` (beams,) float64. Read with ``np.load`` (no pickle needed).
- ``.bin`` and ``.label`` beside it: KITTI's and SemanticKITTI's layout. The .bin holds
  x, y, z, intensity as little-endian float32, four a point, x y z in the SENSOR's frame
  (x forward, y left, z up); the .label one little-endian uint32 a point, its lower 16
  bits the class, its upper 16 the instance (always 0 here).
- ``.ply``: binary little-endian, one vertex a point with x y z (float, world, y up),
  intensity, range, azimuth, snow_depth (float), ring (ushort), label (uint), mesh (int).
- ``.las``: LAS 1.4, point format 6 (laspy). x y z in the world turned z up (world x,
  -world z, world y: the inverse of ``--up z``), at 0.1 mm; intensity scaled to 0-65535;
  classification the ASPRS class (labels.ASPRS: accumulated snow 111, user definable);
  extra dimensions ``label`` (uint32 SemanticKITTI/WADS), ``snow_depth`` (float32),
  ``ring`` (uint16), ``mesh`` (int32), ``range`` (float32).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..outputs import atomic_path, check_output, os_cause
from .labels import asprs_class

#: What a sweep may be written as.
SWEEP_EXTENSIONS = (".npz", ".bin", ".ply", ".las")
#: LAS coordinates are stored as integers of this step, metres (0.1 mm).
LAS_SCALE_M = 1e-4
#: LAS intensity is uint16: the [0, 1] intensity times this.
LAS_INTENSITY_MAX = 65535
#: The instance id in the upper 16 bits of a .label entry, and the class's mask.
LABEL_CLASS_MASK, INSTANCE_SHIFT = 0xFFFF, 16
#: The PLY vertex properties after x y z: (name, PLY type, numpy dtype, Sweep field).
PLY_FIELDS = (("intensity", "float", "<f4", "intensity"), ("range", "float", "<f4", "range"),
              ("azimuth", "float", "<f4", "azimuth"), ("snow_depth", "float", "<f4", "snow_depth"),
              ("ring", "ushort", "<u2", "ring"), ("label", "uint", "<u4", "label"), ("mesh", "int", "<i4", "mesh"))
#: World (y up) -> LAS (z up): (x, y, z) -> (x, -z, y).
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def label_path(path) -> Path:
    """The .label file that goes beside a .bin."""
    return Path(path).with_suffix(".label")


def check_sweep_output(path) -> Path:
    """Fail early, before any work, if ``path`` (and a .bin's .label) cannot be written."""
    out = check_output(path, SWEEP_EXTENSIONS)
    if out.suffix.lower() == ".bin":
        check_output(label_path(out))
    if out.suffix.lower() == ".las":
        _laspy(out)
    return out


def _laspy(path):
    from ..extras import require

    return require("las", path)


def write_sweep(sweep, path) -> list[Path]:
    """Write ``sweep`` to ``path`` in the format its extension names (see the module's
    docstring); returns the files written (a .bin's .label too)."""
    path = check_sweep_output(path)
    kind = path.suffix.lower()
    try:
        if kind == ".npz":
            with atomic_path(path) as tmp:
                _npz(sweep, tmp)
            return [path]
        if kind == ".bin":
            label = label_path(path)
            with atomic_path(path) as tmp_bin, atomic_path(label) as tmp_label:
                _kitti(sweep, tmp_bin, tmp_label)
            return [path, label]
        with atomic_path(path) as tmp:
            (_ply if kind == ".ply" else _las)(sweep, tmp)
        return [path]
    except OSError as e:
        raise OutputError(path, os_cause(e)) from e


def _npz(sweep, tmp: Path) -> None:
    with open(tmp, "wb") as f:
        np.savez(f, points=sweep.points, range=sweep.range, ring=sweep.ring, azimuth=sweep.azimuth,
                 intensity=sweep.intensity, label=sweep.label, snow_depth=sweep.snow_depth, mesh=sweep.mesh,
                 sensor_to_world=sweep.sensor_to_world, mesh_names=np.array(sweep.mesh_names, dtype=str),
                 sensor=np.array(sweep.sensor.name), elevations_deg=np.asarray(sweep.sensor.elevations_deg))


def _kitti(sweep, tmp_bin: Path, tmp_label: Path) -> None:
    xyzi = np.column_stack([sweep.sensor_points(), sweep.intensity]).astype("<f4")
    xyzi.tofile(tmp_bin)
    labels = (sweep.label.astype(np.uint32) & LABEL_CLASS_MASK) | (np.uint32(0) << INSTANCE_SHIFT)
    labels.astype("<u4").tofile(tmp_label)


def _ply(sweep, tmp: Path) -> None:
    dtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")] + [(name, np_type) for name, _, np_type, _ in PLY_FIELDS]
    data = np.empty(len(sweep), dtype=dtype)
    for k, axis in enumerate("xyz"):
        data[axis] = sweep.points[:, k]
    for name, _, _, attr in PLY_FIELDS:
        data[name] = getattr(sweep, attr)
    header = ["ply", "format binary_little_endian 1.0", f"comment snowcover LiDAR sweep, {sweep.sensor.name}, "
              "world y up", f"element vertex {len(sweep)}", "property float x", "property float y",
              "property float z"] + [f"property {ply} {name}" for name, ply, _, _ in PLY_FIELDS] + ["end_header"]
    with open(tmp, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        f.write(data.tobytes())


def _las(sweep, tmp: Path) -> None:
    laspy = _laspy(tmp)
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.add_extra_dims([laspy.ExtraBytesParams(name="label", type=np.uint32, description="SemanticKITTI/WADS"),
                           laspy.ExtraBytesParams(name="snow_depth", type=np.float32, description="world units"),
                           laspy.ExtraBytesParams(name="ring", type=np.uint16, description="beam"),
                           laspy.ExtraBytesParams(name="mesh", type=np.int32, description="mesh index"),
                           laspy.ExtraBytesParams(name="range", type=np.float32, description="metres")])
    xyz = sweep.points.astype(np.float64) @ Y_UP_TO_Z_UP.T
    header.offsets = xyz.min(axis=0) if len(xyz) else np.zeros(3)
    header.scales = np.full(3, LAS_SCALE_M)
    header.system_identifier = f"snowcover {sweep.sensor.name}"[:32]  # the field's 32 bytes
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    las.intensity = np.round(np.clip(sweep.intensity, 0.0, 1.0) * LAS_INTENSITY_MAX).astype(np.uint16)
    las.classification = asprs_class(sweep.label)
    las.return_number = np.ones(len(sweep), np.uint8)
    las.number_of_returns = np.ones(len(sweep), np.uint8)
    las.label, las.snow_depth, las.ring = sweep.label, sweep.snow_depth, sweep.ring
    las.mesh, las.range = sweep.mesh, sweep.range
    las.write(str(tmp))
