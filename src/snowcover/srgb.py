"""The sRGB transfer function and 8-bit quantisation: plain numpy, used wherever a linear
image meets a file."""

from __future__ import annotations

import numpy as np

#: sRGB transfer function constants (IEC 61966-2-1).
SRGB_LINEAR_LIMIT = 0.0031308
SRGB_GAMMA = 2.4


def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1] (same shape, float32)."""
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= SRGB_LINEAR_LIMIT, 12.92 * c,
                    1.055 * np.power(c, 1.0 / SRGB_GAMMA) - 0.055).astype(np.float32)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded [0, 1] -> linear [0, 1]."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** SRGB_GAMMA).astype(np.float32)


def to_uint8(c: np.ndarray) -> np.ndarray:
    """[0, 1] floats -> uint8, rounding to nearest."""
    return np.rint(np.clip(c, 0.0, 1.0) * 255.0).astype(np.uint8)
