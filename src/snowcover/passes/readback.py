"""Read-back: render targets to numpy, flipped so the top image row comes first."""

from __future__ import annotations

import numpy as np


def read_rgba(fbo, attachment: int, size) -> np.ndarray:
    """(h, w, 4) float32 from colour attachment ``attachment``, top row first."""
    w, h = size
    raw = fbo.read(components=4, attachment=attachment, dtype="f4")
    return np.frombuffer(raw, dtype=np.float32).reshape(h, w, 4)[::-1]
