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

from .run import COCO, INDEX, run
from .spec import Spec

__all__ = ["Spec", "run", "load", "DataSet"]


class DataSet:
    """A set on disk, read lazily: ``len(ds)``, ``ds[i]`` (a dict of numpy arrays and the
    record), ``ds.index`` (every sample's entry of index.jsonl, failed ones included)."""

    def __init__(self, folder):
        from ..errors import InputError

        self.folder = Path(folder)
        index = self.folder / INDEX
        if not index.is_file():
            raise InputError(self.folder, f"is not a snowcover data set (no {INDEX}; run "
                                          "'snowcover dataset SPEC.toml' to make one)")
        self.index = [json.loads(line) for line in index.read_text().splitlines() if line.strip()]
        self.samples = [e for e in self.index if e["status"] == "done"]

    def __repr__(self) -> str:
        status = [e.get("status") for e in self.index]
        made = status.count("done")
        rest = "".join(f", {n} {what}" for what in ("failed", "missing") if (n := status.count(what)))
        scenes = len({e.get("scene") for e in self.index})
        return (f"<DataSet {str(self.folder)!r}: {made:,} of {len(status):,} samples made{rest}, "
                f"from {scenes} scene{'s' if scenes != 1 else ''}>")

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> dict:
        """Sample ``i`` of the made ones: snowy, clean (H, W, 3) uint8; coverage (H, W)
        float32; mask (H, W) bool; depth (H, W) float32; normal (H, W, 3) float32;
        snow_depth (H, W) float32; instance (H, W) int32 (-1 background, else the mesh's
        index); record (dict)."""
        from PIL import Image

        entry = self.samples[i]
        d = self.folder / entry["folder"]
        return {
            "snowy": np.asarray(Image.open(d / "snowy.png").convert("RGB")),
            "clean": np.asarray(Image.open(d / "clean.png").convert("RGB")),
            "coverage": np.load(d / "coverage.npy").astype(np.float32),
            "mask": np.asarray(Image.open(d / "mask.png")) > 127,
            "depth": np.load(d / "depth.npy"),
            "normal": np.load(d / "normal.npy").astype(np.float32),
            "snow_depth": np.load(d / "snow_depth.npy").astype(np.float32),
            "instance": np.asarray(Image.open(d / "instance.png")).astype(np.int32) - 1,
            "record": json.loads((d / "record.json").read_text()),
        }

    def coco(self) -> dict:
        """The COCO annotations of the set (annotations.json)."""
        return json.loads((self.folder / COCO).read_text())


def load(folder) -> DataSet:
    """A data set made by ``snowcover dataset``, read back lazily as numpy arrays."""
    return DataSet(folder)
