"""Scene files in, mesh files out: the format registries.

Each format family is one module here that registers what it does:

    register_reader("ply", read_ply, extensions=(".ply",), name="PLY", expected="no 'ply' header")
    register_writer("ply", write_ply, extensions=(".ply",))

:func:`load` picks a reader by the file's extension, after its content (sniff.py) has been
checked to agree; :func:`save` picks a writer the same way. A new format is a module that
registers itself, and one import line at the end of this file; nothing else changes. The
readers of scenes, depth maps and control maps are each a registry.Registry. The
modules import trimesh where they use it, so importing this package costs little.

    obj.py     OBJ (read, written)            ply.py    PLY (read, written), STL, OFF (read)
    gltf.py    GLB (read, written), glTF      usd.py    USD (written)
    depth.py   depth maps, intrinsics         image.py  control maps in, coverage textures out
    sniff.py   what a file is, by content     registry.py  the readers' registry type
    common.py, writing.py   what the readers, writers share
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..errors import InputError, OutputError, ParamError
from ..geometry.normals import AUTO_SMOOTH_DEG
from ..scene import UP_AXES, Scene, Unit
from . import sniff as _sniff
from .registry import Format, Registry


@dataclass(frozen=True)
class Writer:
    """A registered writer. ``write(meshes, path: Path, to_file) -> None`` writes snowy
    meshes (export.SnowyMesh; see writing.py) to ``path`` (a temporary name: save renames
    it), ``to_file`` a (3, 3) rotation from snowcover's y-up world to the file's axes or
    None. textures: it carries a baked texture (export --bake); cutouts: it keeps an
    alpha cut-out (glTF MASK)."""

    kind: str
    write: Callable
    extensions: tuple[str, ...]
    textures: bool = False
    cutouts: bool = False


#: Scene readers (registry.Format; each one's ``read(p: Path, up: str, crease_deg: float) ->
#: Scene``: the file at ``p`` (it exists, is not empty, and its content does not say it is
#: another format) in snowcover's world, y up (``up``: the file's up axis, "y" or "z"),
#: normals smooth within ``crease_deg`` degrees where the file gives none; failures as
#: InputError). SUPPORTED: their extensions (lower case) -> format kind.
READERS = Registry("scene")
SUPPORTED: dict[str, str] = READERS.extensions
#: Writers by format kind ("obj", "glb", ...); WRITABLE: extension (lower case) -> kind.
WRITERS: dict[str, Writer] = {}
WRITABLE: dict[str, str] = {}


def _claim(table: dict, kind: str, extensions, what: str) -> tuple[str, ...]:
    extensions = tuple(e.lower() for e in extensions)
    for e in extensions:
        if not e.startswith(".") or table.get(e, kind) != kind:
            raise ValueError(f"{what} {kind!r}: extension {e!r} is not a new '.ext'")
    table.update({e: kind for e in extensions})
    return extensions


#: Format kind -> the unit its files are in by the format's own rule (glTF: metres), for
#: formats that have one; a file of another format is in metres assumed, unless told.
UNITS: dict[str, Unit] = {}


def register_reader(kind: str, read: Callable[[Path, str, float], Scene], *, extensions, name: str,
                    expected: str | None = None, sniff: Callable[[bytes, int], bool] | None = None,
                    unit: Unit | None = None) -> Format:
    """Read files with these ``extensions`` as format ``kind`` with ``read`` (see READERS).
    ``sniff(head, size) -> bool``: tells the format's files by their content (see sniff.py),
    for a format the built-in sniffers do not know. name: the format in messages ("OBJ");
    expected: what a file of it starts with, said when its content matches no format;
    unit: the unit the format's specification puts its files in (None: it says none)."""
    reader = READERS.register(kind, read, extensions=extensions, name=name, expected=expected)
    if unit is not None:
        UNITS[kind] = unit
    if sniff is not None:
        _sniff.register_sniffer(kind, sniff)
    return reader


def register_writer(kind: str, write: Callable, *, extensions, textures: bool = False,
                    cutouts: bool = False) -> Writer:
    """Write files with these ``extensions`` as format ``kind`` with ``write`` (see Writer)."""
    writer = Writer(kind, write, _claim(WRITABLE, kind, extensions, "writer"), textures, cutouts)
    WRITERS[kind] = writer
    return writer


def load(path, up: str = "y", crease_deg: float = AUTO_SMOOTH_DEG, unit=None) -> Scene:
    """Read a scene file into a :class:`Scene` (world units as in the file, y up).

    path: a file of a registered format (SUPPORTED: .obj, .ply, .stl, .off, .glb, .gltf).
    up: "y" if the file is y-up (kept as is), "z" if z-up (rotated by ``Z_UP_TO_Y_UP``).
    One :class:`Mesh` per geometry instance (an OBJ: per object), with its node transform
    applied; point clouds and paths are skipped. Faces touching NaN/inf vertices and
    zero-area faces are dropped with a :class:`SnowcoverWarning`; faces wound against
    their neighbours are turned (``orient``), with one. Normals the file gives are kept;
    without them glTF meshes get flat normals (as its spec says) and other formats normals
    smooth within ``crease_deg`` degrees and split across sharper edges (Blender's auto
    smooth). Uncoloured meshes get DEFAULT_SURFACE_COLOR. The scene's source is ``path``;
    its unit (scene.Unit): ``unit`` where given (a Unit, or a name of UNIT_METRES or metres
    per world unit, said as --unit; the coordinates are kept as they are), else the format's own (UNITS: glTF is in
    metres), else metres assumed.

    Raises ParamError for a bad ``up`` or ``unit``, InputError for a missing, unreadable,
    corrupt or triangle-free file.
    """
    if up not in UP_AXES:
        raise ParamError(f"up must be one of {', '.join(map(repr, UP_AXES))} (the file's up axis), got {up!r}")
    told = unit if isinstance(unit, Unit) or unit is None else Unit.named(unit, f"--unit {unit}")
    p = Path(path)
    if not p.exists():
        raise InputError(p, "file not found")
    if p.is_dir():
        raise InputError(p, "is a directory, not a scene file")
    reader = READERS.for_extension(p.suffix)
    if reader is None:
        raise InputError(p, f"unsupported file type {p.suffix or '(no extension)'!r}; "
                            f"supported: {', '.join(READERS.extensions)}")
    if p.stat().st_size == 0:
        raise InputError(p, "file is empty (0 bytes)")
    _sniff.check_kind(p, reader.kind, READERS)
    scene = reader.read(p, up, crease_deg)
    scene.source = str(path)
    scene.unit = told or UNITS.get(reader.kind) or Unit(1.0, f"{reader.name} does not say its unit: metres assumed")
    return scene


def save(meshes, path, to_file=None) -> Path:
    """Write snowy meshes (export.SnowyMesh) to ``path`` with the writer its extension names
    (WRITABLE: .glb, .ply, .obj, .usd/.usda/.usdc/.usdz), through a temporary name renamed into place. ``to_file``:
    (3, 3) rotation from snowcover's y-up world to the file's axes, or None. Returns the path;
    raises OutputError for a path that cannot be written."""
    from ..outputs import atomic_path, check_output, os_cause

    path = check_output(path, WRITABLE)
    writer = WRITERS[WRITABLE[path.suffix.lower()]]
    try:
        with atomic_path(path) as tmp:
            writer.write(meshes, tmp, to_file)
    except OSError as e:
        raise OutputError(path, os_cause(e)) from e
    return path


def writer_for(path) -> Writer:
    """The writer of ``path``'s extension (it must be one of WRITABLE)."""
    return WRITERS[WRITABLE[Path(path).suffix.lower()]]


# The format families, imported by name in this order: each registers its formats (and so
# the order SUPPORTED lists them in).
from . import obj  # noqa: E402,F401
from . import ply  # noqa: E402,F401
from . import gltf  # noqa: E402,F401
from . import usd  # noqa: E402,F401
from . import splat  # noqa: E402,F401
from .image import coverage_folder, load_control, write_coverage  # noqa: E402

__all__ = ["load", "save", "load_control", "register_reader", "register_writer", "writer_for",
           "Format", "Registry", "Writer", "READERS", "WRITERS", "SUPPORTED", "WRITABLE", "coverage_folder",
           "write_coverage"]
