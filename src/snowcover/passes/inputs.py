"""What every pass reads besides the camera, made on demand and cached by what it reads.

The scene on the GPU, the occlusion map (with a snowfall's layer of the meshes that stay),
a melt's sun map (the same pass along the sun) and each vertex's sun, the §6 packed ring,
the noise volume, the §4.3 cube map, the control map's texture and method 1's per-vertex
snow: each is a resource of gl/resources.py, whose key is derived from the SnowParams
fields that name it and from its inputs, and each is made here by one small maker from the
passes. ``surface()`` gathers them for a draw (passes.surface's
SurfaceInputs). Handed a kit; knows no renderer.
"""

from __future__ import annotations

import moderngl
import numpy as np

from ..snow import derive
from ..errors import ParamError
from ..gl.kit import current
from ..gl.meshes import GpuScene
from ..gl.resources import ResourceCache, release_value
from ..snow.noise import noise_volume
from ..snow.vertex import depth_limits, from_values, limited, sun_visibility, vertex_snow
from . import surface
from .displace import gpu_vertex_snow
from .reach import change_reach, map_texels, reached
from .sun import gpu_sun_visibility
from .sky import footprint, pack_ring, render_sky_map, ring_offsets, union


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


def moving_corners(scene, pose) -> np.ndarray:
    """(k, 3) world corners of the boxes of the meshes ``pose`` moves, where it puts them."""
    out = []
    for mesh, t in zip(scene.meshes, pose.transforms):
        if t is not None:
            lo, hi = mesh.bounds
            box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            out.append(box @ np.asarray(t)[:3, :3].T + np.asarray(t)[:3, 3])
    return np.concatenate(out) if out else np.zeros((0, 3))


def check_control(control) -> np.ndarray:
    """The control map as (h, w) float32, or a ParamError: it must be finite, in [0, 1]."""
    c = np.asarray(control, dtype=np.float32)
    if c.ndim != 2 or not np.all(np.isfinite(c)):
        raise ParamError("the control map must be a finite (h, w) array")
    if c.size and (c.min() < 0.0 or c.max() > 1.0):
        raise ParamError(f"the control map must lie in [0, 1], not [{c.min():g}, {c.max():g}] "
                         "(an 8-bit image: divide by 255)")
    return c


def _limited(params) -> bool:
    """Whether method 1's depth is limited by the slope or the support's width."""
    return params.displacement != "off" and (params.slide == "repose" or params.support == "width")


class PassInputs:
    """The cached inputs of one kit's passes. ``cache.made``: how many times each was made."""

    def __init__(self, kit):
        self.kit = kit
        self.cache = ResourceCache()
        self._moving = {}         # per map ("sky", "sun"): (static layer's generation, texels) of the movers
        self._changed = {}        # per map: (generation of the map last drawn over, texels redrawn or None: all)
        self._made_snow = None    # (key, per mesh (n, 4) values) of the GPU's last per-vertex snow
        self._texels = None       # (scene, map, movers; per still mesh (n, 2) texels of its vertices)
        self._offsets = None      # what the GPU's method-1 offsets were last written from
        self._control_ref = None  # the control array of the texture (keeps its id unique)
        self.kit.programs.on_evict(self._forget_program)

    def _forget_program(self, program) -> None:
        gpu = self.cache.peek("scene")
        if gpu is not None:
            gpu.forget_program(program)

    # --- the scene, the control map, noise, cube map ----------------------------------------
    @current
    def gpu_scene(self, scene, pose=None) -> GpuScene:
        """The scene on the GPU (made once per Scene object: scenes are immutable), every
        mesh where ``pose`` (snowfall.Pose) puts it."""
        def make(old):
            release_value(old)
            return GpuScene(self.kit.ctx, scene)

        gpu = self.cache.get("scene", make, scene=id(scene))
        gpu.set_pose(None if pose is None else pose.transforms)
        return gpu

    @current
    def control(self, control) -> moderngl.Texture:
        """The control map's texture (the kit's white texel without one), checked first."""
        if control is None:
            self.cache.get("control", lambda old: release_value(old), control=None)
            return self.kit.white

        def make(old):
            c = check_control(control)
            release_value(old)
            h, w = c.shape
            # row 0 of the map is north (world -z), which is the texture's top (v = 1)
            tex = self.kit.ctx.texture((w, h), 1, np.ascontiguousarray(c[::-1]).tobytes(), dtype="f4")
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            self._control_ref = control
            return tex

        return self.cache.get("control", make, control=id(control))

    @current
    def update_control(self, control) -> None:
        """Upload new contents of ``control`` (the array the texture was made from, changed
        in place, e.g. by a brush): no new texture; per-vertex snow is made again."""
        tex = self.control(control)
        tex.write(np.ascontiguousarray(np.clip(np.asarray(control, dtype=np.float32), 0.0, 1.0)[::-1]).tobytes())
        self.cache.changed("control")

    @current
    def noise(self, params) -> moderngl.Texture:
        """The seeded 3D noise volume (§4.2): RGBA8, linear, repeating."""
        def make(old):
            release_value(old)
            s = params.noise_size
            tex = self.kit.ctx.texture3d((s, s, s), 4, noise_volume(params.seed, s).tobytes())
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = tex.repeat_z = True
            return tex

        return self.cache.get("noise", make, params)

    @current
    def cube(self, params) -> moderngl.TextureCube | None:
        """The §4.3 normalisation cube map, or None when it is not used."""
        def make(old):
            release_value(old)
            if not params.cube_map_normalize:
                return None
            s = params.cube_map_size
            tex = self.kit.ctx.texture_cube((s, s), 3, normalize_cube_faces(s))
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            return tex

        return self.cache.get("cube", make, params)

    # --- the occlusion map and the ring -------------------------------------------------------
    @current
    def sky_map(self, scene, params, pose=None):
        """The occlusion map (passes.sky.SkyMap) of ``scene`` along ``params.direction``,
        its meshes where ``pose`` puts them. With some meshes moving, it starts from a layer
        of the still ones (drawn once) and redraws only where the movers were or are."""
        return self._map("sky", scene, params, pose)

    @current
    def sun_map(self, scene, params, pose, sun):
        """A melt's sun map: the sky pass (``sky_map``: with meshes moving, from a layer of
        the still ones, made again when the sun has moved) along the light of a sun towards
        ``sun`` (3,), a unit world vector above the horizon, in a cache slot of its own."""
        return self._map("sun", scene, params.replace(direction=tuple(-float(c) for c in sun)), pose)

    @current
    def sun_visibility(self, scene, params, pose, sun) -> list:
        """Per mesh (n,) float in [0, 1]: whether the sun towards ``sun`` reaches each
        vertex (the sun map's single test, no fall cone), on the GPU or from the read-back
        map as ``params.vertex_snow`` says (passes.sun, vertex_snow.sun_visibility)."""
        lit = params.replace(direction=tuple(-float(c) for c in sun))
        sky = self.sun_map(scene, params, pose, sun)
        models = [None] * len(scene.meshes) if pose is None else pose.transforms

        def make(old):
            if params.vertex_snow == "gpu":
                return gpu_sun_visibility(self.kit, self.gpu_scene(scene, pose), sky, lit)
            return [sun_visibility(m, sky.data(), lit, model) for m, model in zip(scene.meshes, models)]

        return self.cache.get("sun_vertex", make, lit, pose=None if pose is None else pose.key)

    def _map(self, slot: str, scene, params, pose):
        """The sky pass of ``slot`` ("sky" or "sun"): with some meshes moving, from the layer
        of the still meshes (drawn once per direction), redrawn only where the movers were or
        are; else every mesh drawn."""
        gpu = self.gpu_scene(scene, pose)

        def make(old):
            fit = None if pose is None else pose.sky_points
            moving = None if pose is None else [t is not None for t in pose.transforms]
            base = restore = None
            layered = moving is not None and any(moving) and not all(moving)
            if layered:
                base = self._static_layer(slot, gpu, params, pose, moving)
                now = footprint(base.view, moving_corners(scene, pose), params.map_size)
                generation = self.cache.generation[f"{slot}_static"]
                held = self._moving.get(slot)
                if held is not None and held[0] == generation and old is not None and old.size == params.map_size:
                    restore = union(held[1], now)  # only where the movers were or are
                self._moving[slot] = (generation, now)
            else:
                self._moving.pop(slot, None)
            self._changed[slot] = (self.cache.generation[slot], restore)  # the map drawn over, and where
            return render_sky_map(self.kit, gpu, params.direction, params.map_size, fit_points=fit, reuse=old,
                                  only=moving if base is not None else None, base=base, restore=restore,
                                  view=None if base is None else base.view)

        key = None if pose is None else pose.key
        return self.cache.get(slot, make, params, pose=key)

    def _static_layer(self, slot, gpu, params, pose, moving):
        def make(old):
            return render_sky_map(self.kit, gpu, params.direction, params.map_size, fit_points=pose.sky_points,
                                  reuse=old, only=[not m for m in moving])

        return self.cache.get(f"{slot}_static", make, params, fit=pose.key[1], moving=tuple(moving))

    def invalidate_sky(self) -> None:
        """Draw the occlusion map again at the next use (and what is made from it)."""
        self.cache.forget("sky")

    @current
    def ring(self, params, sky) -> tuple[np.ndarray, list]:
        """(ring offsets (k, 2) int32 texels, §6 packed ring textures or [] where the ring
        is not packed: packed_ring off, no ring samples, or a blocker rim)."""
        offsets = ring_offsets(params.ring_samples, derive.ring_reach(params, sky.view), sky.view.extent, sky.size)

        def make(old):
            release_value(old)
            packed = params.packed_ring and params.ring_samples > 0 and params.rim == "fixed"
            return pack_ring(self.kit, sky, offsets) if packed else []

        return offsets, self.cache.get("ring", make, params, offsets=offsets.tobytes())

    @current
    def surface(self, scene, params, control=None, pose=None) -> surface.SurfaceInputs:
        """Everything the surface pass reads besides the scene and camera."""
        derive.check_limits(params)
        sky = self.sky_map(scene, params, pose)
        ring, packed = self.ring(params, sky)
        return surface.SurfaceInputs(
            sky=sky, ring=ring, ring_radius=derive.ring_reach(params, sky.view), ring_packed=packed,
            noise=self.noise(params), noise_frequency=derive.noise_frequency(scene, params),
            thickness=derive.thickness(scene, params), control=self.control(control),
            has_control=control is not None, white=self.kit.white, cube=self.cube(params))

    # --- method 1's per-vertex snow (§4.1.1) ------------------------------------------------
    @current
    def vertex_snow(self, scene, params, control=None, pose=None) -> list:
        """Per-vertex snow of every mesh (a list of vertex_snow.VertexSnow), on the GPU or
        from the read-back map (``params.vertex_snow``), limited by slope and support, the
        meshes where ``pose`` puts them; its offsets are on the GPU afterwards."""
        self.control(control)  # checked (and uploaded) before any work
        sky = self.sky_map(scene, params, pose)
        ring, _ = self.ring(params, sky)

        limits = derive.thickness(scene, params) if _limited(params) else None
        key = self.cache.key("vertex_snow", params, offsets=ring.tobytes(), limits=limits)

        def make(old):
            return self._vertex_snow(scene, params, control, pose, sky, ring, key, old)

        snow = self.cache.get("vertex_snow", make, params, offsets=ring.tobytes(), limits=limits)
        held = self.cache.generation["vertex_snow"]
        if self._offsets != held:  # (a snowfall's instant may have put its own there)
            self.gpu_scene(scene, pose).write_offsets([v.offset for v in snow])
            self._offsets = held
        return snow

    def offsets_written(self, what) -> None:
        """Something else (a snowfall's instant) wrote the GPU's offsets: ``what`` names it."""
        self._offsets = what

    def _vertex_snow(self, scene, params, control, pose, sky, ring, key, old) -> list:
        limits = _limited(params)
        models = [None] * len(scene.meshes) if pose is None else pose.transforms
        widths = [None] * len(scene.meshes)
        measured = False  # whether the GPU measured the support widths
        kept = [False] * len(scene.meshes)  # meshes whose snow the map's change cannot reach
        if params.vertex_snow == "gpu":
            inputs = self.surface(scene, params, control, pose)
            measured = limits and params.support == "width"
            subsets = self._reached(scene, params, pose, sky, ring, key, old, measured)
            values = gpu_vertex_snow(self.kit, self.gpu_scene(scene, pose), params, inputs, support=measured,
                                     subsets=subsets)
            if subsets is not None:  # the rest as they were, bit for bit
                made = self._made_snow[1]
                for k, some in enumerate(subsets):
                    if some is not None:
                        kept[k] = len(some) == 0
                        full = made[k].copy()
                        full[some] = values[k]
                        values[k] = full
            self._made_snow = (key, values)
            # (offsets welded once: by ``limited`` below where the depth is limited)
            weld = not (limits and derive.thickness(scene, params) > 0.0)
            snow = [old[k] if kept[k] else from_values(m, v, weld) for k, (m, v) in enumerate(zip(scene.meshes, values))]
            if measured:
                widths = [np.where(v[:, 3] < 0, np.inf, v[:, 3]).astype(np.float64) for v in values]
        else:
            self._made_snow = None
            volume = noise_volume(params.seed, params.noise_size)
            reach, frequency = derive.ring_reach(params, sky.view), derive.noise_frequency(scene, params)
            snow = [vertex_snow(m, sky.data(), params, ring, reach, volume, frequency, control, model)
                    for m, model in zip(scene.meshes, models)]
        if limits:
            # the GPU measured the support widths; the read-back path measures them on the CPU
            data = sky.data() if params.support == "width" and not measured else None
            thickness = derive.thickness(scene, params)
            snow = [v if kept[k] else limited(m, v, thickness, depth_limits(m, params, data, model, w, where=v.snow > 0))
                    for k, (m, v, model, w) in enumerate(zip(scene.meshes, snow, models, widths))]
        return snow

    def _reached(self, scene, params, pose, sky, ring, key, old, support: bool):
        """Per mesh, the vertices whose per-vertex snow the map's last change can reach (None:
        all of them; passes/reach.py), or None where everything is to be done: no per-vertex
        snow made before from the map that was drawn over, or something else changed too."""
        made = self._made_snow
        changed = self._changed.get("sky")
        if old is None or made is None or pose is None or changed is None or changed[1] is None:
            return None
        (fields, (_, control), inputs), (now_fields, (_, now_control), now_inputs) = made[0], key
        if (fields, control, inputs) != (now_fields, now_control, now_inputs) or made[0][1][0] != changed[0]:
            return None
        view, moving = sky.view, tuple(t is not None for t in pose.transforms)
        where = (id(scene), view.matrix.tobytes(), sky.size, moving)
        held = self._texels
        if held is None or held[0] != where:
            held = self._texels = (where, [None if mv else map_texels(view, sky.size, m.positions)
                                           for m, mv in zip(scene.meshes, moving)])
        reach = change_reach(ring, view, sky.size, support)
        return [None if texels is None else reached(texels, changed[1], reach) for texels in held[1]]

    def release(self) -> None:
        """Release every resource (the kit's own are the kit's)."""
        self.cache.release()
        self._moving, self._offsets, self._control_ref = {}, None, None
        self._changed, self._made_snow, self._texels = {}, None, None
