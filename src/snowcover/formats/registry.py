"""One registry type for the files snowcover reads: scenes, depth maps, control maps.

Each family of files keeps one :class:`Registry`; a format registers itself once, in the
module that reads it, with its kind, its reader, the extensions it claims, its name in
messages and, where its files are told by their first bytes, a sniffer. The family's
loader then asks its registry: by extension (scene files, whose content is checked to
agree: sniff.py), or by content (depth maps, control maps).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Format:
    """A registered format. kind: its key ("obj", "exr", ...); read: its reader (what it
    takes and returns is the family's); extensions: the lower-case ".ext" it claims;
    name: the format in messages ("OBJ"); sniff: ``sniff(head: bytes) -> bool``, whether
    a file's first bytes are this format's (None: told by its extension alone, or, in a
    family read by content, whatever the formats before it did not take); expected: what
    a file of it starts with, said when its content matches no format (None: nothing)."""

    kind: str
    read: Callable
    extensions: tuple[str, ...]
    name: str
    sniff: Callable[[bytes], bool] | None = None
    expected: str | None = None


class Registry:
    """The formats of one family by kind, in the order registered. ``extensions``: every
    claimed extension -> its format's kind (one kind an extension)."""

    def __init__(self, what: str):
        self.what = what
        self.formats: dict[str, Format] = {}
        self.extensions: dict[str, str] = {}

    def register(self, kind: str, read: Callable, *, extensions=(), name: str, sniff=None,
                 expected: str | None = None) -> Format:
        """Add format ``kind`` (see Format); a ValueError for a kind registered already or an
        extension another kind claims, or one that is not a '.ext'."""
        if kind in self.formats:
            raise ValueError(f"{self.what} format {kind!r} is registered already")
        extensions = tuple(e.lower() for e in extensions)
        for e in extensions:
            if not e.startswith(".") or self.extensions.get(e, kind) != kind:
                raise ValueError(f"{self.what} format {kind!r}: extension {e!r} is not a new '.ext'")
        self.extensions.update({e: kind for e in extensions})
        fmt = self.formats[kind] = Format(kind, read, extensions, name, sniff, expected)
        return fmt

    def __getitem__(self, kind: str) -> Format:
        return self.formats[kind]

    def __contains__(self, kind: str) -> bool:
        return kind in self.formats

    def __iter__(self):
        return iter(self.formats.values())

    def __len__(self) -> int:
        return len(self.formats)

    def copy(self) -> "Registry":
        """A registry holding the same formats (to register more without changing this one)."""
        other = Registry(self.what)
        other.formats, other.extensions = dict(self.formats), dict(self.extensions)
        return other

    def for_extension(self, suffix: str) -> Format | None:
        """The format claiming ``suffix`` (".glb", any case), or None."""
        kind = self.extensions.get(suffix.lower())
        return None if kind is None else self.formats[kind]

    def by_content(self, head: bytes) -> Format | None:
        """The first format whose sniffer takes ``head`` (a file's first bytes), else the
        first without a sniffer (a family's catch-all), else None."""
        for fmt in self:
            if fmt.sniff is not None and fmt.sniff(head):
                return fmt
        return next((fmt for fmt in self if fmt.sniff is None), None)
