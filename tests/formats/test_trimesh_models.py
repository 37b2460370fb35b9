"""Files other tools read: the quirks of trimesh's own test models (its repository's
``models/``, a corpus of files seen in the wild), reproduced here, and the corpus itself
where a copy is given (SNOWCOVER_TRIMESH_MODELS=path/to/trimesh/models; not committed:
``git clone --depth 1 https://github.com/mikedh/trimesh`` gives it)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from snowcover import Camera
from snowcover.errors import InputError, SnowcoverError, SnowcoverWarning
from snowcover.formats import load

CUBE_V = "".join(f"v {x} {y} {z}\n" for x in (0, 1) for y in (0, 1) for z in (0, 1))
CUBE_F = ((1, 3, 4), (1, 4, 2), (5, 6, 8), (5, 8, 7), (1, 2, 6), (1, 6, 5),
          (3, 7, 8), (3, 8, 4), (1, 5, 7), (1, 7, 3), (2, 4, 8), (2, 8, 6))


def test_faces_naming_texture_coordinates_never_defined_keep_their_geometry(tmp_path):
    """As trimesh's cubevt.obj: every corner v/vt, and no vt in the file."""
    p = tmp_path / "cubevt.obj"
    p.write_text(CUBE_V + "".join(f"f {a}/{a} {b}/{b} {c}/{c}\n" for a, b, c in CUBE_F))
    with pytest.warns(SnowcoverWarning, match=r"cubevt\.obj: texture indices past.*without those texture"):
        scene = load(p)
    assert scene.triangle_count == 12 and scene.meshes[0].uvs is None


def test_faces_naming_normals_never_defined_keep_their_geometry(tmp_path):
    """As trimesh's face_in_group_name_mid_file.obj: v//vn corners, no vn."""
    p = tmp_path / "mid.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ng quad\nf 1//1 2//1 3//1\nf 1//1 3//1 4//1\n")
    with pytest.warns(SnowcoverWarning, match=r"mid\.obj: normal indices past.*without those normals"):
        scene = load(p)
    assert scene.triangle_count == 2


def test_a_face_naming_a_vertex_never_defined_is_still_one_error(tmp_path):
    p = tmp_path / "past.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1/1 2/1 9/1\n")
    with pytest.raises(InputError, match=r"past\.obj: face indices past the vertex array: line 4 uses vertex 9"):
        load(p)


def test_an_off_header_glued_to_its_counts_after_white_space(tmp_path):
    """As trimesh's whitespace.off: '\\t   OFF8 6 12 # or nah'."""
    p = tmp_path / "whitespace.off"
    v = "\n".join(f"{x} {y} {z}" for x in (0, 1) for y in (0, 1) for z in (0, 1))
    p.write_text("\t        OFF8 12 # or nah\n" + v + "\n" + "".join(f"3 {a - 1} {b - 1} {c - 1}\n" for a, b, c in CUBE_F))
    assert load(p).triangle_count == 12


MODELS = Path(os.environ.get("SNOWCOVER_TRIMESH_MODELS", "../shared/trimesh-models"))
EXTENSIONS = {".obj", ".ply", ".stl", ".glb", ".gltf", ".off"}
FILES = sorted(p for p in MODELS.iterdir() if p.suffix.lower() in EXTENSIONS) if MODELS.is_dir() else []


def trimesh_faces(path: Path) -> int:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return len(getattr(trimesh.load(path, force="mesh"), "faces", ()))
    except Exception:  # trimesh's own refusal, whatever it raises
        return 0


@pytest.mark.skipif(not FILES, reason="trimesh's models/ not given (SNOWCOVER_TRIMESH_MODELS=path/to/trimesh/models)")
@pytest.mark.gl
@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_every_file_trimesh_reads_renders_and_every_refusal_is_trimeshs_too(path, renderer):
    faces = trimesh_faces(path)
    if faces == 0:
        with pytest.raises(SnowcoverError):
            load(path)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SnowcoverWarning)
        scene = load(path)
    frame = renderer.render(scene, Camera.orbit(scene, aspect=renderer.size[0] / renderer.size[1]))
    assert frame.mask.any() and np.isfinite(frame.snow[frame.mask]).all()
