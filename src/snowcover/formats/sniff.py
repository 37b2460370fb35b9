"""What a file is, by its content: every format's signature, tried in one place.

A sniffer is ``accept(head, size) -> bool`` (head: the file's first SNIFF_BYTES bytes, or
all of it; size: its length in bytes). The built-in ones are tried in SNIFFERS' order,
the most specific first (magic numbers, then lengths, then text); a new format adds its
own with :func:`register_sniffer` (``formats.register_reader(..., sniff=accept)`` does
that), tried after them, so a format added can never change what an existing file is.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Callable

from ..errors import InputError

#: Bytes read from the start of a file to tell its format by content.
SNIFF_BYTES = 4096
#: GLB container: its first four bytes.
GLB_MAGIC = b"glTF"
#: Binary STL: an 80-byte header, a uint32 triangle count, then 50 bytes a triangle.
STL_HEADER_BYTES, STL_TRIANGLE_BYTES = 84, 50
#: Where a binary STL's uint32 triangle count starts, bytes (after its 80-byte header).
STL_COUNT_OFFSET = 80
#: Longest first word an OFF header may be: OFF with its prefixes (COFF, NOFF, STOFF, 4OFF, ...).
MAX_OFF_KEYWORD_CHARS = 6
#: The first word of an OBJ statement (what its first non-comment line may start with).
OBJ_STATEMENTS = {b"v", b"vn", b"vt", b"vp", b"f", b"o", b"g", b"s", b"l", b"p", b"mtllib", b"usemtl",
                  b"mg", b"cstype", b"deg", b"bmat", b"step", b"curv", b"curv2", b"surf", b"call", b"csh",
                  b"maplib", b"usemap", b"lod", b"shadow_obj", b"trace_obj", b"bevel", b"c_interp", b"d_interp"}
#: What a text file starts with once a UTF-8 byte-order mark and white space are skipped.
_LEADING = b"\xef\xbb\xbf \t\r\n"


def _text(head: bytes) -> bytes:
    return head.lstrip(_LEADING)


def _first_word(head: bytes) -> bytes:
    words = _text(head).split(None, 1)
    return words[0] if words else b""


def is_glb(head: bytes, size: int) -> bool:
    """A binary glTF: its magic number."""
    return head.startswith(GLB_MAGIC)


def is_ply(head: bytes, size: int) -> bool:
    """A PLY: its first line is ``ply``."""
    return head.startswith((b"ply\n", b"ply\r"))


def is_binary_stl(head: bytes, size: int) -> bool:
    """A binary STL: its length is fixed by the triangle count in its header."""
    if size < STL_HEADER_BYTES:
        return False
    count = struct.unpack_from("<I", head, STL_COUNT_OFFSET)[0] if len(head) >= STL_HEADER_BYTES else -1
    return size == STL_HEADER_BYTES + STL_TRIANGLE_BYTES * count


def is_off(head: bytes, size: int) -> bool:
    """An OFF: its first word is OFF, or OFF with a prefix (COFF, NOFF, STOFF, 4OFF, ...),
    perhaps with the vertex count glued on (``OFF8 6 12``: trimesh reads that too)."""
    first = _first_word(head)
    keyword = first.rstrip(b"0123456789")  # a header glued to its counts ("OFF8 6 12"), as trimesh reads it
    return keyword.endswith(b"OFF") and len(keyword) <= MAX_OFF_KEYWORD_CHARS


def is_ascii_stl(head: bytes, size: int) -> bool:
    """An ASCII STL: ``solid`` first, a ``facet`` after it."""
    return _first_word(head) == b"solid" and b"facet" in _text(head)


def is_gltf(head: bytes, size: int) -> bool:
    """A glTF (JSON): a JSON object, a key or its closing brace first."""
    text = _text(head)
    return text.startswith(b"{") and text[1:].lstrip(b" \t\r\n")[:1] in (b'"', b"}")


def is_obj(head: bytes, size: int) -> bool:
    """An OBJ: its first line that is not blank or a comment opens with an OBJ statement;
    or the head read holds comments and blank lines only and the file goes on past it (an
    exporter's long preamble: OBJ is then the only text format that starts so)."""
    for line in _text(head).splitlines():
        words = line.split(None, 1)
        if not words or words[0].startswith(b"#"):
            continue
        return words[0] in OBJ_STATEMENTS
    return size > len(head)


#: (format kind, accept) in the order tried; the first that accepts a file names its format.
SNIFFERS: list[tuple[str, Callable[[bytes, int], bool]]] = [
    ("glb", is_glb), ("ply", is_ply), ("stl", is_binary_stl), ("off", is_off), ("stl", is_ascii_stl),
    ("gltf", is_gltf), ("obj", is_obj)]


def register_sniffer(kind: str, accept: Callable[[bytes, int], bool]) -> None:
    """Tell files of format ``kind`` by ``accept(head, size) -> bool``, tried after every
    sniffer registered before it."""
    SNIFFERS.append((kind, accept))


def sniff(head: bytes, size: int) -> str | None:
    """The format a file's content says it is ('glb', 'ply', 'off', 'stl', 'gltf', 'obj', or
    a registered one), or None when its first bytes match none (random bytes, a truncated file).

    head: the file's first SNIFF_BYTES (or all of it); size: its length in bytes."""
    for kind, accept in SNIFFERS:
        if accept(head, size):
            return kind
    return None


#: First letters of the formats' names read as "an": an OBJ, an OFF, an STL (but a PLY, a GLB).
_AN_LETTERS = "AEFHILMNORSX"


def _article(name: str) -> str:
    return "an" if name[:1].upper() in _AN_LETTERS else "a"


def check_kind(p: Path, kind: str, readers) -> None:
    """A file whose content says it is another format than its extension (``kind``): say so.

    readers: the registered formats (formats.READERS, a registry.Registry), for their
    names and what a file of each was expected to start with."""
    with open(p, "rb") as f:
        head = f.read(SNIFF_BYTES)
    found = sniff(head, p.stat().st_size)
    expected = readers[kind].expected
    if found is None and expected is not None and p.stat().st_size:
        raise InputError(p, f"cannot read {readers[kind].name} file: {expected}, "
                            "nor any other format's (truncated or corrupt?)")
    if found is None or found == kind:
        return
    name = readers[found].name
    raise InputError(p, f"is {_article(name)} {name} file, not {readers[kind].name}: rename it to .{found}")
