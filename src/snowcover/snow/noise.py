"""The seeded noise of §4.2: a wrapping 3D texture of random 3-vectors, summed in octaves.

The GPU samples the same volume (``gl/shaders/noise.glsl``); :func:`octave_noise` is a
numpy mirror of that lookup with the texture's trilinear filtering and repeat wrap, so
tests can check the shader pixel by pixel.
"""

from __future__ import annotations

import numpy as np

#: Offset, in base-octave tiles, of the second noise lookup (``noise_lookups = 2``: the
#: first serves f_inc and the diffuse normal, the second f_e and the specular normal).
SECOND_LOOKUP_OFFSET = np.array([0.37, 0.61, 0.13])


def noise_volume(seed: int, size: int) -> np.ndarray:
    """(size, size, size, 4) uint8: random RGB in [0, 255] (A is 255), indexed [z, y, x].

    The same seed always gives the same bytes (numpy's PCG64 generator).
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    vol = np.empty((size, size, size, 4), np.uint8)
    vol[..., :3] = rng.integers(0, 256, size=(size, size, size, 3), dtype=np.uint8)
    vol[..., 3] = 255
    return vol


def _texels(volume: np.ndarray) -> np.ndarray:
    """(s³, 3) float32 texel values in [0, 1], flattened [z, y, x]."""
    return (volume[..., :3].reshape(-1, 3).astype(np.float32) / 255.0)


def _corners(coords: np.ndarray, s: int):
    """The eight corners of GL_LINEAR + GL_REPEAT lookups in a volume of side ``s`` at
    texture coordinates ``coords`` (m, 3) float64 (x, y, z in tiles): yields (flat texel
    index (m,) int64, [z, y, x] order; weight (m,) float32)."""
    t = coords * s - 0.5
    i0 = np.floor(t).astype(np.int64)
    w = (t - i0).astype(np.float32)
    i0 %= s
    i1 = (i0 + 1) % s
    for dz in (0, 1):
        z = (i1 if dz else i0)[:, 2] * (s * s)
        wz = w[:, 2] if dz else 1 - w[:, 2]
        for dy in (0, 1):
            zy = z + (i1 if dy else i0)[:, 1] * s
            wzy = wz * (w[:, 1] if dy else 1 - w[:, 1])
            for dx in (0, 1):
                yield zy + (i1 if dx else i0)[:, 0], wzy * (w[:, 0] if dx else 1 - w[:, 0])


def sample_trilinear(volume: np.ndarray, coords: np.ndarray, _texel_cache=None) -> np.ndarray:
    """Sample ``volume`` (s, s, s, 4) uint8 at texture coordinates ``coords`` (..., 3)
    (x, y, z in tiles, wrapping) as GL_LINEAR + GL_REPEAT does. Returns (..., 3) float64
    in [0, 1]."""
    flat = _texels(volume) if _texel_cache is None else _texel_cache
    c = np.asarray(coords, dtype=np.float64)
    out = np.zeros((c.size // 3, 3), np.float32)
    for index, weight in _corners(c.reshape(-1, 3), volume.shape[0]):
        out += weight[:, None] * flat[index]
    return out.astype(np.float64).reshape(c.shape[:-1] + (3,))


def octave_noise(volume: np.ndarray, coords: np.ndarray, octaves: int) -> np.ndarray:
    """Sum of ``octaves`` lookups, each at double the frequency and half the amplitude of
    the last, divided by the sum of amplitudes. (..., 3) float64 in [0, 1]."""
    flat = _texels(volume)
    total = np.zeros(np.shape(coords)[:-1] + (3,))
    amplitude, norm = 1.0, 0.0
    for k in range(octaves):
        total += amplitude * sample_trilinear(volume, np.asarray(coords) * (2.0 ** k), flat)
        norm += amplitude
        amplitude *= 0.5
    return total / norm


def octave_scalar_noise(volume: np.ndarray, coords: np.ndarray, octaves: int) -> np.ndarray:
    """``scalar_noise(octave_noise(volume, coords, octaves))`` (..., ) float64 in [0, 1],
    made on the volume's channel mean: the mean of a trilinear lookup is the lookup of the
    mean, so one channel is gathered instead of three (about 3x faster for many points)."""
    mean = _texels(volume).mean(axis=1).astype(np.float32)
    c = np.asarray(coords, dtype=np.float64).reshape(-1, 3)
    total = np.zeros(len(c))
    amplitude, norm = 1.0, 0.0
    for k in range(octaves):
        out = np.zeros(len(c), np.float32)
        for index, weight in _corners(c * (2.0 ** k), volume.shape[0]):
            out += weight * mean[index]
        total += amplitude * out
        norm += amplitude
        amplitude *= 0.5
    return (total / norm).reshape(np.shape(coords)[:-1])


def scalar_noise(v: np.ndarray) -> np.ndarray:
    """The paper's single noise value: the mean of the three components, in [0, 1]."""
    return np.mean(v, axis=-1)


def vector_noise(v: np.ndarray) -> np.ndarray:
    """The paper's distortion vector: components expanded to [-1, 1], normalised."""
    e = 2.0 * v - 1.0
    n = np.linalg.norm(e, axis=-1, keepdims=True)
    return e / np.maximum(n, 1e-12)
