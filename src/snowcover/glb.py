"""A small edit of a binary glTF (GLB) after trimesh has written it: a second colour set.

Blender's glTF importer (3.4 and later) keeps POSITION, NORMAL, TEXCOORD_n and COLOR_n and
drops application attributes such as ``_snow``. So the snow amount is also written as the
colour set COLOR_1 (grey: the amount in R, G and B), which Blender imports as the colour
attribute "Col.001". trimesh writes only COLOR_0, and any other attribute with a leading
underscore; this adds the accessor to the container (its JSON chunk and binary chunk),
leaving every byte trimesh wrote where it was.
"""

from __future__ import annotations

import json
import struct

import numpy as np

#: GLB container: magic, version, chunk types; accessor component type of float32.
MAGIC, VERSION = b"glTF", 2
JSON_CHUNK, BIN_CHUNK = 0x4E4F534A, 0x004E4942
FLOAT, ARRAY_BUFFER = 5126, 34962


def _chunks(data: bytes) -> tuple[dict, bytes]:
    if data[:4] != MAGIC:
        raise ValueError("not a GLB")
    offset, doc, blob = 12, None, b""
    while offset < len(data):
        length, kind = struct.unpack_from("<II", data, offset)
        body = data[offset + 8: offset + 8 + length]
        if kind == JSON_CHUNK:
            doc = json.loads(body)
        elif kind == BIN_CHUNK:
            blob = bytes(body)
        offset += 8 + length
    return doc, blob


def _pack(doc: dict, blob: bytes) -> bytes:
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(text), JSON_CHUNK) + text + struct.pack("<II", len(blob), BIN_CHUNK) + blob
    return MAGIC + struct.pack("<II", VERSION, 12 + len(body)) + body


def _read_accessor(doc: dict, blob: bytes, index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", 4 * width)
    raw = np.frombuffer(blob, dtype=np.uint8, count=stride * acc["count"], offset=start)
    return raw.reshape(acc["count"], stride)[:, :4 * width].copy().view(np.float32).reshape(acc["count"], width)


def add_grey_colour_set(data: bytes, attribute: str = "_snow", colour_set: str = "COLOR_1") -> bytes:
    """The GLB ``data`` with, on every primitive that has the float attribute
    ``attribute``, a VEC4 float colour set ``colour_set`` = (a, a, a, 1) of its first
    component a."""
    doc, blob = _chunks(data)
    blob = bytearray(blob)
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attrs = prim.get("attributes", {})
            if attribute not in attrs or colour_set in attrs:
                continue
            amount = np.clip(_read_accessor(doc, bytes(blob), attrs[attribute])[:, 0], 0.0, 1.0)
            grey = np.ascontiguousarray(np.stack([amount, amount, amount, np.ones_like(amount)], axis=1),
                                        dtype="<f4")
            blob += b"\0" * (-len(blob) % 4)
            doc.setdefault("bufferViews", []).append({"buffer": 0, "byteOffset": len(blob),
                                                      "byteLength": grey.nbytes, "target": ARRAY_BUFFER})
            blob += grey.tobytes()
            doc.setdefault("accessors", []).append({"bufferView": len(doc["bufferViews"]) - 1,
                                                    "componentType": FLOAT, "count": len(grey), "type": "VEC4"})
            attrs[colour_set] = len(doc["accessors"]) - 1
    doc["buffers"][0]["byteLength"] = len(blob)
    from . import __version__

    doc.setdefault("asset", {})["generator"] = f"snowcover {__version__} (through trimesh)"
    return _pack(doc, bytes(blob))
