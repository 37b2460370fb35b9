"""A splat drawn: its snow made on an engine, and a camera's Frame of it.

``snow(engine, scene, params)`` makes (and the engine keeps, by derived keys) the splat's
occlusion map and its snow (splat/sky.py, splat/snow.py); ``draw`` puts the snowy splat,
or the splat as read, through a camera into a renderer's targets and ``resolve``s them as
a mesh's draw leaves them, so readback.read_frame gives the same Frame a mesh does;
``read_image`` is the picture alone.
"""

from __future__ import annotations

import numpy as np

from ..passes import splat as splat_pass
from ..passes.readback import read_rgba
from ..srgb import linear_to_srgb, srgb_to_linear
from .sky import floaters, sky_map
from .snow import SplatSnow, snow_on


def _buffers(engine, name: str, gaussians, terms=None):
    """The engine's storage buffers of ``gaussians`` (resource ``name``: one held at a time);
    ``terms``: None, or a function giving their (n, 4) snow terms, called only when they
    are uploaded (not each frame)."""
    def make(old):
        if old is not None:
            old.release()
        return splat_pass.upload(engine.ctx, gaussians, None if terms is None else terms())

    return engine.cache.get(name, make, gaussians=gaussians)


def _control_key(control) -> str | None:
    """What a control map is, for a key: its shape and a digest of its values (a painted
    map changes in place)."""
    if control is None:
        return None
    import hashlib

    a = np.ascontiguousarray(control, np.float32)
    return f"{a.shape}:{hashlib.sha1(a.tobytes()).hexdigest()}"


def snow(engine, scene, params, control=None) -> SplatSnow:
    """The snow of ``scene`` (splat.gaussians.SplatScene) under ``params`` (SnowParams)
    and ``control`` ((h, w) in [0, 1] over the occlusion map, multiplying f_e, or None),
    made on ``engine`` and kept there until the splat, the params or the map change."""
    sky, view, floater = splat_sky(engine, scene, params)
    return engine.cache.get("splat_snow", lambda old: snow_on(scene, sky, view, floater, params, control),
                            splat=scene.gaussians, snow_params=params, control=_control_key(control),
                            unit=scene.unit)


def splat_sky(engine, scene, params) -> tuple:
    """(the occlusion map (snow.skydata.SkyData), its camera.SkyView, the floaters (n,)
    bool) of ``scene`` (a SplatScene) along ``params.direction``, made on ``engine`` and
    kept there until the splat or the map's params change."""
    from ..camera import SkyView

    engine.kit.make_current()
    g = scene.gaussians

    def make(old):
        floater = floaters(g)
        keep = ~floater
        view = SkyView.fit(g.means[keep] if keep.any() else g.means, params.direction)
        buffers = _buffers(engine, "splat_gpu", g)
        return sky_map(engine.kit, buffers, g, view, params.map_size, keep), view, floater

    return engine.cache.get("splat_sky", make, params, splat=g)


class SkyTexture:
    """A splat's occlusion map as a texture and its projection (camera.SkyView), as the
    viewer shows and paints a mesh's (``depth``, ``view``)."""

    def __init__(self, depth, view):
        self.depth, self.view = depth, view

    def release(self):
        self.depth.release()


def sky_texture(engine, scene, params) -> SkyTexture:
    """The occlusion map of ``scene`` (a SplatScene) on ``engine``'s GPU, one float a texel."""
    import moderngl

    sky, view, _ = splat_sky(engine, scene, params)

    def make(old):
        if old is not None:
            old.release()
        data = np.ascontiguousarray(sky.depth, np.float32)
        tex = engine.ctx.texture(data.shape[::-1], 1, data.tobytes(), dtype="f4")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return SkyTexture(tex, view)

    return engine.cache.get("splat_sky_texture", make, splat=scene.gaussians)


def draw(engine, targets, scene, camera, params, with_snow: bool = True, aovs: bool = True,
         control=None, instant=None) -> None:
    """Draw ``scene`` (a SplatScene) through ``camera`` (already framed for the image) into
    ``targets``' four float targets (gl.targets.Targets.aov), resolved as a mesh's draw
    leaves them (``resolve``): the snowy splat, or with ``with_snow`` False the Gaussians as
    read (the clean twin); without ``aovs`` the colour target alone (``read_image``).
    ``instant`` (a snowfall's) is a ParamError: a splat is snowed at one depth."""
    from ..errors import ParamError

    if instant is not None:
        raise ParamError("a timeline's snowfall runs on meshes: a splat is snowed at one depth")
    ctx, kit = engine.ctx, engine.kit
    w, h = targets.size
    if with_snow:
        made = snow(engine, scene, params, control)
        gaussians, name, terms, snow_depth = made.snowy, "splat_snowy_gpu", made.terms, made.depth
    else:
        gaussians, name, terms, snow_depth = scene.gaussians, "splat_gpu", None, 0.0
    buffers = _buffers(engine, name, gaussians, terms)
    view = camera.view()
    proj = camera.projection(w / h)
    depth = -(gaussians.means.astype(np.float64) @ view[2, :3] + view[2, 3])
    drawn = splat_pass.order(depth, near=camera.near)
    fbo = targets.aov()[0 if aovs else 1]
    to_file = scene.file.to_file if scene.file is not None else np.eye(3)
    with ctx.scope(fbo):
        ctx.viewport = (0, 0, w, h)
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        splat_pass.draw(kit, buffers, drawn, view, (w, h), sky=False, fetch=splat_pass.has_fetch(ctx), proj=proj,
                        eye=camera.eye, sh_frame=to_file, aovs=aovs)
    if aovs:
        resolve(engine, targets, camera, params, snow_depth)
    else:
        resolve_colour(targets, params)


def _over_background(color: np.ndarray, params) -> np.ndarray:
    """(..., 3) display values: the composited ``color`` (..., 4: sums, 1 - T) over the
    background (SnowParams.background, linear, in display values)."""
    bg = linear_to_srgb(np.asarray(params.background, np.float64))
    return np.clip(color[..., :3] + (1.0 - color[..., 3])[..., None] * bg, 0.0, 1.0)


def read_image(targets) -> np.ndarray:
    """(h, w, 3) uint8 sRGB picture of the last ``draw`` into ``targets`` (its colour target,
    resolved), top row first."""
    from ..srgb import to_uint8

    return to_uint8(linear_to_srgb(read_rgba(targets.aov()[0], 0, targets.size)[..., :3]))


def resolve_colour(targets, params) -> None:
    """The colour target alone resolved (see ``resolve``): linear RGB over the background,
    1 - T in alpha; what the viewer shows and ``read_image`` reads."""
    w, h = targets.size
    color = np.frombuffer(targets.textures[0].read(), np.float32).reshape(h, w, 4)
    out = np.concatenate([srgb_to_linear(_over_background(color, params)), color[..., 3:]], axis=-1)
    targets.textures[0].write(np.ascontiguousarray(out, np.float32).tobytes())


def resolve(engine, targets, camera, params, snow_depth: float) -> None:
    """Turn the sums the splat pass left in ``targets``' four float targets into what a
    mesh's draw leaves there (readback.read_frame reads both alike): colour linear RGB
    over the background; snow (f_p, f_e, f_inc) the opacity-weighted means (of the
    Gaussians that are no floaters, with fetch), and 1 (the
    splat's index + 1) where the accumulated opacity reached 1/2, 0 elsewhere (the mask);
    position (the median Gaussian's point, its view depth) and normal (its normal, the
    snow's depth on it). In core GL without fetch the point and normal are the opacity-
    weighted means and the snow's depth f_p x ``snow_depth``. On the CPU: read, made,
    written back."""
    w, h = targets.size
    tex = targets.textures
    color, snow_t, pos, nrm = (np.frombuffer(t.read(), np.float32).reshape(h, w, 4) for t in tex[:4])
    acc = color[..., 3]
    weight = np.maximum(acc, 1e-12)[..., None]
    mask = (acc >= splat_pass.MEDIAN_OPACITY)[..., None]
    fetch = splat_pass.has_fetch(engine.ctx)
    terms = snow_t[..., :3] / (np.maximum(snow_t[..., 3:], 1e-12) if fetch else weight)
    if fetch:
        point, normal, depth, thick = pos[..., :3], nrm[..., :3], pos[..., 3:], nrm[..., 3:]
    else:
        point = pos[..., :3] / weight
        normal = nrm[..., :3] / np.maximum(np.linalg.norm(nrm[..., :3], axis=-1, keepdims=True), 1e-12)
        view = camera.view()
        depth = -(point @ view[2, :3] + view[2, 3])[..., None]
        thick = terms[..., :1] * snow_depth
    out = [np.concatenate([srgb_to_linear(_over_background(color, params)), acc[..., None]], axis=-1),
           np.concatenate([np.where(mask, terms, 0.0), mask.astype(np.float32)], axis=-1),
           np.where(mask, np.concatenate([point, depth], axis=-1), 0.0),
           np.where(mask, np.concatenate([normal, np.maximum(thick, 0.0)], axis=-1), 0.0)]
    for t, a in zip(tex[:4], out):
        t.write(np.ascontiguousarray(a, np.float32).tobytes())
