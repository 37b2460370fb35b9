"""The textures the snow reads besides the maps: the noise volume (§4.2), the §4.3
normalisation cube map and the control map (§8). Each is made from explicit inputs with
a kit (gl/kit.py); the engine caches them."""

from __future__ import annotations

import moderngl
import numpy as np

from ..errors import ParamError
from ..snow.noise import noise_volume


def normalize_cube_faces(size: int) -> bytes:
    """§4.3: the six faces (+x, -x, +y, -y, +z, -z) of a cube map whose texels hold
    their own unit direction as 0.5 * dir + 0.5, RGB uint8."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    b, a = np.meshgrid(c, c, indexing="ij")  # rows: t (b), columns: s (a)
    one = np.ones_like(a)
    faces = [(one, -b, -a), (-one, -b, a), (a, one, b), (a, -one, -b), (a, -b, one), (-a, -b, -one)]
    out = []
    for x, y, z in faces:
        v = np.stack([x, y, z], axis=-1)
        v /= np.linalg.norm(v, axis=-1, keepdims=True)
        out.append(np.rint((v * 0.5 + 0.5) * 255.0).astype(np.uint8))
    return np.ascontiguousarray(np.stack(out)).tobytes()


def check_control(control) -> np.ndarray:
    """The control map as (h, w) float32, or a ParamError: it must be finite, in [0, 1]."""
    c = np.asarray(control, dtype=np.float32)
    if c.ndim != 2 or not np.all(np.isfinite(c)):
        raise ParamError("the control map must be a finite (h, w) array")
    if c.size and (c.min() < 0.0 or c.max() > 1.0):
        raise ParamError(f"the control map must lie in [0, 1], not [{c.min():g}, {c.max():g}] "
                         "(an 8-bit image: divide by 255)")
    return c


def noise_texture(kit, params) -> moderngl.Texture:
    """The seeded 3D noise volume (§4.2) of ``params.seed`` and ``noise_size``: RGBA8,
    linear, repeating."""
    s = params.noise_size
    tex = kit.ctx.texture3d((s, s, s), 4, noise_volume(params.seed, s).tobytes())
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = tex.repeat_z = True
    return tex


def cube_texture(kit, params) -> moderngl.TextureCube | None:
    """The §4.3 normalisation cube map of ``cube_map_size`` texels a face, or None when
    ``cube_map_normalize`` is off."""
    if not params.cube_map_normalize:
        return None
    s = params.cube_map_size
    tex = kit.ctx.texture_cube((s, s), 3, normalize_cube_faces(s))
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    return tex


def control_texture(kit, control) -> moderngl.Texture:
    """The control map ``control`` (checked: check_control) as an R float32 texture,
    linear, clamped; row 0 of the map is north (world -z), the texture's top (v = 1)."""
    c = check_control(control)
    h, w = c.shape
    tex = kit.ctx.texture((w, h), 1, np.ascontiguousarray(c[::-1]).tobytes(), dtype="f4")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = False
    return tex


def write_control(tex: moderngl.Texture, control) -> None:
    """New contents of the control map into its texture (the same size), clamped to [0, 1]."""
    tex.write(np.ascontiguousarray(np.clip(np.asarray(control, dtype=np.float32), 0.0, 1.0)[::-1]).tobytes())
