"""Data sets: many scenes, many views, paired snowy and clean images with every layer.

    snowcover dataset SPEC.toml [--workers N] [--ray [ADDRESS]]

``spec.Spec`` reads and checks the TOML spec; ``sample.Worker`` makes one sample, a pure
function of (spec, index); ``run.run`` makes the set (resumable, in processes or on Ray)
and writes its index and COCO annotations; :func:`load` reads a set back as numpy arrays.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from .run import COCO, INDEX, run
from .spec import Spec

__all__ = ["Spec", "run", "load", "DataSet", "MissingSample"]


class MissingSample(InputError, LookupError):
    """``ds[i]`` of a sample that the set does not hold (not made yet, or failed)."""


class DataSet:
    """A set on disk, read lazily.

    ``ds[i]`` is sample i, the index the spec draws it from (0 <= i < ``ds.count``; -1 the
    last), whether or not the samples before it were made; a sample not made (missing, or
    failed) raises :class:`MissingSample` naming it, an index past the count IndexError.
    Iterating gives the samples that are there, in index order; ``len(ds)`` is how many
    are there (so in a partial set ``ds[len(ds) - 1]`` need not be one of them: use
    ``ds.indices``). ``ds.count``: the spec's count; ``ds.indices``: the indices made;
    ``ds.index``: every sample's entry of index.jsonl, failed and missing ones included."""

    def __init__(self, folder):
        self.folder = Path(folder)
        index = self.folder / INDEX
        if not index.is_file():
            raise InputError(self.folder, f"is not a snowcover data set (no {INDEX}; run "
                                          "'snowcover dataset SPEC.toml' to make one)")
        self.index = [json.loads(line) for line in index.read_text().splitlines() if line.strip()]
        self.samples = [e for e in self.index if e["status"] == "done"]
        self.indices = [e["index"] for e in self.samples]
        self.count = len(self.index)
        self._by_index = {e["index"]: e for e in self.index}

    def __repr__(self) -> str:
        status = [e.get("status") for e in self.index]
        made = status.count("done")
        rest = "".join(f", {n} {what}" for what in ("failed", "missing") if (n := status.count(what)))
        scenes = len({e.get("scene") for e in self.index})
        return (f"<DataSet {str(self.folder)!r}: {made:,} of {len(status):,} samples made{rest}, "
                f"from {scenes} scene{'s' if scenes != 1 else ''}>")

    def __len__(self) -> int:
        """How many samples the set holds (made), not its count."""
        return len(self.samples)

    def __iter__(self):
        """The samples that are there, in index order (each as ``ds[i]`` gives it)."""
        return (self[i] for i in self.indices)

    def __getitem__(self, i: int) -> dict:
        """Sample ``i`` (its index in the set, as its folder and record.json name it):
        snowy, clean (H, W, 3) uint8; coverage (H, W) float32; mask (H, W) bool; depth
        (H, W) float32; normal (H, W, 3) float32; snow_depth (H, W) float32; instance
        (H, W) int32 (0 on background, else 1 + the mesh's index, as in instance.png and
        record.json's meshes); record (dict)."""
        from PIL import Image

        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"a data set is indexed by a sample's number, not {type(i).__name__}")
        i = int(i) + self.count if i < 0 else int(i)
        entry = self._by_index.get(i)
        if entry is None:
            raise IndexError(f"{self.folder}: sample {i} is out of range [0, {self.count - 1}] "
                             f"(the set's count is {self.count})")
        if entry["status"] != "done":
            why = ("failed" + (f": {entry['error']}" if entry.get("error") else "") if entry["status"] == "failed"
                   else "is not made yet: run 'snowcover dataset SPEC.toml' again to finish the set")
            raise MissingSample(self.folder, f"sample {i} ({entry['folder']}) {why}")
        d = self.folder / entry["folder"]
        return {
            "snowy": np.asarray(Image.open(d / "snowy.png").convert("RGB")),
            "clean": np.asarray(Image.open(d / "clean.png").convert("RGB")),
            "coverage": np.load(d / "coverage.npy").astype(np.float32),
            "mask": np.asarray(Image.open(d / "mask.png")) > 127,
            "depth": np.load(d / "depth.npy"),
            "normal": np.load(d / "normal.npy").astype(np.float32),
            "snow_depth": np.load(d / "snow_depth.npy").astype(np.float32),
            "instance": np.asarray(Image.open(d / "instance.png")).astype(np.int32),
            "record": json.loads((d / "record.json").read_text()),
        }

    def coco(self) -> dict:
        """The COCO annotations of the set (annotations.json)."""
        return json.loads((self.folder / COCO).read_text())


def load(folder) -> DataSet:
    """A data set made by ``snowcover dataset``, read back lazily as numpy arrays."""
    return DataSet(folder)
