"""Write the corpus of bad inputs in tests/data/bad/ (run: .venv/bin/python tests/data/make_bad.py).

Every file is made here from code: nothing is downloaded. The list of cases and what each
must do is tests/test_bad_inputs.py's; this script only writes the files.
"""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

BAD = Path(__file__).parent / "bad"
SEED = 20261213
EXTENSIONS = ("obj", "ply", "stl", "off", "glb", "gltf")


def _box() -> trimesh.Trimesh:
    return trimesh.creation.box((1.0, 1.0, 1.0))


def _glb_bytes(mesh) -> bytes:
    return trimesh.Scene(mesh).export(file_type="glb")


def _lying_glb() -> bytes:
    """A GLB whose JSON chunk header claims more bytes than the file has."""
    data = bytearray(_glb_bytes(_box()))
    json_len = struct.unpack_from("<I", data, 12)[0]
    struct.pack_into("<I", data, 12, json_len + 10_000)
    return bytes(data)


def _textured_gltf(folder: Path, name: str, texture: bytes | None):
    """A glTF with an external texture file that is missing (None) or corrupt."""
    mesh = _box()
    uv = np.random.default_rng(SEED).random((len(mesh.vertices), 2))
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.new("RGB", (4, 4), (200, 30, 30)))
    files = trimesh.Scene(mesh).export(file_type="gltf")
    doc = json.loads(files["model.gltf"])
    for image in doc.get("images", []):
        image["uri"] = f"{name}.png"
        image.pop("bufferView", None)
        image.pop("mimeType", None)
    for key, blob in files.items():
        if key != "model.gltf" and not key.endswith(".png"):
            (folder / key).write_bytes(blob)
    (folder / f"{name}.gltf").write_text(json.dumps(doc))
    if texture is not None:
        (folder / f"{name}.png").write_bytes(texture)


def _short_buffer_gltf(folder: Path):
    """A glTF whose binary buffers hold half the bytes its accessors read."""
    files = trimesh.Scene(_box()).export(file_type="gltf")
    doc = json.loads(files["model.gltf"])
    for i, buffer in enumerate(doc["buffers"]):
        blob = files[buffer["uri"]]
        buffer["uri"] = f"short_buffer_{i}.bin"
        (folder / buffer["uri"]).write_bytes(blob[: len(blob) // 2])
    (folder / "short_buffer.gltf").write_text(json.dumps(doc))


def main():
    if BAD.exists():
        shutil.rmtree(BAD)
    BAD.mkdir(parents=True)
    rng = np.random.default_rng(SEED)
    (BAD / "empty.obj").write_bytes(b"")
    (BAD / "empty.glb").write_bytes(b"")
    for ext in EXTENSIONS:
        (BAD / f"random.{ext}").write_bytes(rng.integers(0, 256, 2048, dtype=np.uint8).tobytes())
    box = _box()
    glb = _glb_bytes(box)
    (BAD / "truncated.glb").write_bytes(glb[: len(glb) // 2])
    ply = box.export(file_type="ply")
    (BAD / "truncated.ply").write_bytes(ply[: len(ply) - 40])
    obj = box.export(file_type="obj")
    (BAD / "truncated.obj").write_text(obj[: obj.index("f ")] + "f 1 2\nf 3 4 99999999999999999999x\n")
    sphere = trimesh.creation.icosphere(2)  # 320 faces: cut mid-way through the face list
    ascii_ply = trimesh.exchange.ply.export_ply(sphere, encoding="ascii")
    (BAD / "truncated_ascii.ply").write_bytes(ascii_ply[: len(ascii_ply) * 3 // 4])
    (BAD / "ply_named.obj").write_bytes(ply)
    (BAD / "zero_index.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")
    (BAD / "huge.obj").write_text("v -1e20 0 0\nv 1e20 0 0\nv 0 1e20 0\nf 1 2 3\n")
    _short_buffer_gltf(BAD)
    (BAD / "lying_json.glb").write_bytes(_lying_glb())
    (BAD / "faces_past_vertices.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n")
    # texture and normal indices past their arrays, and a texture index 0 (trimesh drops the
    # first two and takes the third for the first coordinate, silently)
    (BAD / "texture_past.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\n"
                                          "f 1/1 2/2 3/3\nf 1/1 2/2 3/9\n")
    (BAD / "normal_past.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 1\n"
                                         "f 1//1 2//2 3//1\nf 1//1 3//2 2//7\n")
    (BAD / "texture_zero.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/0/1 2/1/1 3/1/1\n")
    (BAD / "faces_past_vertices.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 7\n")
    (BAD / "nan.obj").write_text("v nan 0 0\nv 1 nan 0\nv 0 1 nan\nf 1 2 3\n")
    (BAD / "inf.obj").write_text("v inf 0 0\nv 1 -inf 0\nv 0 1 inf\nf 1 2 3\n")
    (BAD / "degenerate.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 0 0\nf 1 2 3\nf 1 4 2\n")
    (BAD / "no_faces.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "end_header\n0 0 0\n1 0 0\n0 1 0\n")
    trimesh.PointCloud(rng.random((50, 3))).export(BAD / "point_cloud.ply")
    (BAD / "a_directory.obj").mkdir()
    (BAD / "a_directory.obj" / ".gitkeep").write_text("")  # git keeps no empty folders
    _textured_gltf(BAD, "texture_missing", None)
    _textured_gltf(BAD, "texture_corrupt", rng.integers(0, 256, 300, dtype=np.uint8).tobytes())
    # partly bad: these must render, with a warning that counts what was dropped
    v = box.vertices.copy()
    v[0] = np.nan
    lines = [f"v {a} {b} {c}" for a, b, c in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in box.faces]
    lines += ["v 5 5 5", "f 9 9 9"]  # and one zero-area face
    (BAD / "partly_nan.obj").write_text("\n".join(lines) + "\n")
    # valid, with an awkward name: must work
    box.export(BAD / "välid scène ❄.glb")


if __name__ == "__main__":
    main()
