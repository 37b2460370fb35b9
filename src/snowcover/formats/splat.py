"""Gaussian splats as scenes: a PLY whose header declares the 3DGS properties (read by the
PLY family, which asks ``splat_kind`` first), and Niantic's SPZ (.spz) registered here.
The reading itself is snowcover.splat.read's."""

from __future__ import annotations

from pathlib import Path

from . import register_reader

#: The first bytes of an SPZ: a gzip stream (versions 1-3) or the NGSP container (4).
SPZ_MAGICS = (b"\x1f\x8b", b"NGSP")


def is_spz(head: bytes, size: int) -> bool:
    """An SPZ: gzip's magic number or NGSP's."""
    return head.startswith(SPZ_MAGICS)


def read_spz(p: Path, up: str, crease_deg: float):
    """An SPZ as a splat.SplatScene (``crease_deg``: unused, a splat has no faces)."""
    from ..splat.read import read_splat

    return read_splat(p, up, kind="spz")


register_reader("spz", read_spz, extensions=(".spz",), name="SPZ", sniff=is_spz,
                expected="neither a gzip stream nor an NGSP container")
