"""Truth: the exposure the paper approximates, measured with rays to the sky.

By definition f_e is the share of snow paths from the sky that reach a point. Snow does
not fall perfectly straight: here it falls within a cone of half-angle
``fall_spread_deg`` (a SnowParams field) round the snow direction. For every pixel of a
view, rays are cast from its surface point up through that cone, with a real ray engine
(trimesh's ray module on Embree, through ``embreex``), and the share that escapes the
scene is the reference exposure. A ray is blocked by the opaque meshes and by a cut-out
mesh (a leaf card) only where its coverage reaches the mesh's alpha cutoff: through a
cut-out texel it goes on, as the snow does in the renderer (``Sky``). Against the
reference stands the renderer's f_e without its noise (the method: the noise is a look,
not an estimate), and beside it the f_e with the noise (the picture a user sees), both
drawn without displacement so that the points the rays start from lie on the mesh they
are cast against. A snowfall's instant is measured
where it puts the meshes (the rays are cast at the posed meshes, along its wind), and a
control map multiplies both exposures, each at its point's place in the occlusion map, as
a render multiplies f_e. The figures, over the up-facing pixels (those that can hold snow):

- ``agreement``: share of pixels where both say snow, or both say none (exposure >=
  SNOW_EXPOSURE);
- ``mae``: mean absolute error of f_e;
- by region of the reference: ``open`` (every ray escapes), ``sheltered`` (none does) and
  ``rim`` (some do): each region's share of the pixels and its mean absolute error;
- ``shelter_share``: share of pixels whose reference is under SHELTER_EXPOSURE, and
  ``sheltered_shown_snowy``: the share of those the method makes snowy;
- ``seen``: ``agreement``, ``mae`` and ``sheltered_shown_snowy`` of the f_e with the
  noise (``exposure_noise`` as asked);
- ``cut_short_rays``: rays stopped after MAX_CUTOUT_CROSSINGS cut-out texels (blocked).

No GL here beyond the renderer handed in.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParamError

#: Exposure at or above which a pixel counts as snowy (for the agreement figure).
SNOW_EXPOSURE = 0.5
#: Reference exposure (share of rays escaping) under which a pixel counts as sheltered for
#: the "sheltered shown snowy" figure: less than a quarter of the snow reaches it.
SHELTER_EXPOSURE = 0.25
#: Rays per pixel when none is asked: the cone sampled by a Fibonacci spiral.
DEFAULT_RAYS = 64
#: A ray starts this far above its surface point, along the normal and up, in scene radii,
#: so it does not hit the face it starts on.
RAY_OFFSET_RADII = 2e-5
#: Cosine of the normal against up above which a pixel is "up-facing" (can hold snow).
UP_FACING_COS = 0.0
#: Most rays cast in one call to the engine (memory: about 100 bytes a ray).
RAY_BATCH = 2_000_000
#: Most cut-out texels (a leaf card's transparent part) one ray goes on through; a ray
#: still crossing them after that many counts as blocked (``Sky.cut_short`` counts them).
MAX_CUTOUT_CROSSINGS = 64
REGIONS = ("open", "sheltered", "rim")
#: A region's bias (ours - reference exposure) smaller than this in size is printed as none:
#: half the last digit the report shows (4 decimals).
BIAS_SHOWN = 5e-5
#: region.png's colours (8-bit sRGB) in the order of REGIONS, then the pixels not counted,
#: each with what its key says.
REGION_KEY = (("open: every ray escapes", (235, 235, 245)), ("sheltered: none does", (40, 40, 60)),
              ("rim: some do", (230, 150, 40)), ("not counted (facing down, background)", (90, 90, 90)))


def cone_directions(up, spread_deg: float, count: int) -> np.ndarray:
    """(count, 3) float64 unit directions spread evenly over the cone of half-angle
    ``spread_deg`` round ``up`` (uniform in solid angle: a Fibonacci spiral on the cap);
    one direction, ``up``, when the spread is 0."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    if spread_deg <= 0.0 or count <= 1:
        return up[None, :]
    k = np.arange(count) + 0.5
    cos_max = math.cos(math.radians(spread_deg))
    z = 1.0 - (1.0 - cos_max) * k / count
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    local = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    a = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(up, a)
    x /= np.linalg.norm(x)
    y = np.cross(up, x)
    return local @ np.stack([x, y, up])


def _embree(parts):
    """A trimesh ray intersector (Embree) over the (positions, faces) pairs ``parts``."""
    import trimesh

    from ..extras import require

    RayMeshIntersector = require("validate").RayMeshIntersector
    return RayMeshIntersector(trimesh.util.concatenate([trimesh.Trimesh(p, f, process=False) for p, f in parts]))


class Sky:
    """What blocks a ray to the sky: the opaque meshes, and the cut-out meshes (leaf cards,
    ``Mesh.alpha_cutoff`` set) hit only where their coverage (colour alpha times the
    texture's alpha, bilinear at full resolution with wrapping, as the renderer's cut-out
    test) reaches the cutoff. A ray that meets a cut-out texel goes on from just past it,
    up to MAX_CUTOUT_CROSSINGS times; one still crossing then counts as blocked, and
    ``cut_short`` counts it. No GL here."""

    def __init__(self, scene, transforms=None):
        """``transforms``: per mesh of ``scene`` a (4, 4) rigid object-to-world matrix or
        None (a snowfall's Pose.transforms); None: the meshes as they lie."""
        transforms = transforms or [None] * len(scene.meshes)
        opaque, cards = [], []
        for m, t in zip(scene.meshes, transforms):
            p = np.asarray(m.positions, np.float64)
            if t is not None:
                t = np.asarray(t, np.float64)
                p = p @ t[:3, :3].T + t[:3, 3]
            (opaque if m.alpha_cutoff is None else cards).append((m, p))
        self.opaque = _embree([(p, m.faces) for m, p in opaque]) if opaque else None
        self.cards = _embree([(p, m.faces) for m, p in cards]) if cards else None
        self.step = RAY_OFFSET_RADII * scene.radius  # how far past a cut-out texel a ray goes on
        self.cut_short = 0  # rays stopped after MAX_CUTOUT_CROSSINGS cut-out texels
        if cards:  # per card face: its corners (F, 3, 3), uvs (F, 3, 2), colour alphas (F, 3), mesh
            f = [m.faces.astype(np.int64) for m, _ in cards]
            self._corners = np.concatenate([p[fi] for (_, p), fi in zip(cards, f)])
            self._uv = np.concatenate([(m.uvs if m.uvs is not None and m.texture is not None
                                        else np.zeros((len(p), 2), np.float32))[fi] for (m, p), fi in zip(cards, f)])
            self._alpha = np.concatenate([m.colors[fi, 3] for (m, _), fi in zip(cards, f)]).astype(np.float64)
            self._mesh = np.concatenate([np.full(len(fi), i) for i, fi in enumerate(f)])
            self._cutoff = np.array([m.alpha_cutoff for m, _ in cards], np.float64)
            self._maps = [m.texture[..., 3].astype(np.float32) / 255.0 if m.texture is not None and m.uvs is not None
                          else None for m, _ in cards]

    def blocked(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(k,) bool: whether each ray from ``origins`` (k, 3) along unit ``directions``
        (k, 3), float64 world, meets something before it leaves the scene."""
        k = len(origins)
        out = self.opaque.intersects_any(origins, directions) if self.opaque is not None else np.zeros(k, bool)
        if self.cards is None:
            return out
        ray = np.flatnonzero(~out)  # the order along a ray to the sky does not matter: any solid hit blocks
        o, d = origins[ray], directions[ray]
        for _ in range(MAX_CUTOUT_CROSSINGS + 1):
            tri = self.cards.intersects_first(o, d)
            hit = tri >= 0
            ray, o, d, tri = ray[hit], o[hit], d[hit], tri[hit]
            if not len(ray):
                return out
            t, bary = _barycentric(self._corners[tri], o, d)
            solid = self.coverage(tri, bary) >= self._cutoff[self._mesh[tri]]
            out[ray[solid]] = True
            ray, o, d, t = ray[~solid], o[~solid], d[~solid], t[~solid]
            o = o + (np.maximum(t, 0.0) + self.step)[:, None] * d
        out[ray] = True  # still crossing cut-outs after the bound: counted as blocked
        self.cut_short += len(ray)
        return out

    def coverage(self, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """(k,) float64: the cut-out coverage at barycentric ``bary`` (k, 3) of card faces
        ``tri`` (k,): colour alpha times texture alpha, as ``surface_common.glsl``'s
        ``material()`` and ``sky.glsl`` test it."""
        cover = np.einsum("ij,ij->i", bary, self._alpha[tri])
        uv = np.einsum("ij,ijk->ik", bary, self._uv[tri])
        mesh = self._mesh[tri]
        for i, alpha in enumerate(self._maps):
            sel = mesh == i
            if alpha is not None and sel.any():
                cover[sel] *= texture_alpha(alpha, uv[sel])
        return cover


def _barycentric(corners: np.ndarray, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameter t (k,) and barycentrics (k, 3), clipped to the triangle, where rays
    ``o`` + t ``d`` (k, 3) meet the planes of triangles ``corners`` (k, 3, 3) (Moeller and
    Trumbore, float64)."""
    a, e1, e2 = corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    inv = 1.0 / np.where(np.abs(det) > 0.0, det, 1.0)
    tv = o - a
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = np.einsum("ij,ij->i", d, qv) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    bary = np.clip(np.stack([1.0 - u - v, u, v], axis=1), 0.0, 1.0)  # Embree's hit, a float32 ulp off
    return t, bary / bary.sum(axis=1, keepdims=True)  # one of three summing to 1 is >= 1/3: never 0


def texture_alpha(alpha: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(k,) float64 in [0, 1]: ``alpha`` (h, w) float32, top row first, at texture
    coordinates ``uv`` (k, 2) (OpenGL's: v up), bilinear between texel centres and
    wrapping, as the renderer samples a mesh's texture at level 0."""
    h, w = alpha.shape
    x = np.asarray(uv[:, 0], np.float64) * w - 0.5
    y = (1.0 - np.asarray(uv[:, 1], np.float64)) * h - 0.5  # the image's rows run down, v up
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(np.int64) % w, y0.astype(np.int64) % h
    x1, y1 = (x0 + 1) % w, (y0 + 1) % h
    top = alpha[y0, x0] * (1.0 - fx) + alpha[y0, x1] * fx
    bottom = alpha[y1, x0] * (1.0 - fx) + alpha[y1, x1] * fx
    return top * (1.0 - fy) + bottom * fy


def control_at(control, view, points: np.ndarray) -> np.ndarray:
    """(k,) float64 in [0, 1]: the control map (h, w), stretched over the occlusion map of
    ``view`` (camera.SkyView; row 0 = north, world -z), at world ``points`` (k, 3),
    bilinear as the renderer samples it."""
    from .skydata import sky_coordinates
    from .vertex import sample_control

    return sample_control(control, sky_coordinates(view, points))


def reference_exposure(scene, points: np.ndarray, normals: np.ndarray, direction, spread_deg: float,
                       rays: int = DEFAULT_RAYS, intersector=None) -> np.ndarray:
    """(k,) float64 in [0, 1]: for each surface point (k, 3) with its normal (k, 3), the
    share of rays through the cone round minus ``direction`` that leave the scene, seen
    through cut-outs. ``intersector``: a :class:`Sky` of the scene (made when None)."""
    up = -np.asarray(direction, dtype=np.float64)
    dirs = cone_directions(up, spread_deg, rays)
    engine = intersector or Sky(scene)
    eps = RAY_OFFSET_RADII * scene.radius
    origin = np.asarray(points, dtype=np.float64) + eps * (np.asarray(normals, dtype=np.float64) + up)
    hits = np.zeros(len(origin))
    per = max(1, RAY_BATCH // len(dirs))
    for start in range(0, len(origin), per):
        o = origin[start:start + per]
        many = np.repeat(o, len(dirs), axis=0)
        d = np.tile(dirs, (len(o), 1))
        blocked = engine.blocked(many, d).reshape(len(o), len(dirs))
        hits[start:start + len(o)] = blocked.mean(axis=1)
    return 1.0 - hits


@dataclass
class Validation:
    """The figures (``figures``, JSON-ready) and the per-pixel maps (H, W) float32 of a
    view: ``reference`` and ``ours`` exposure (NaN off the up-facing pixels), ``error``
    ours - reference, ``region`` 0 open, 1 sheltered, 2 rim, -1 not counted; ``seen``
    the exposure a user sees, the noise on (None where not measured)."""

    figures: dict
    reference: np.ndarray = field(repr=False)
    ours: np.ndarray = field(repr=False)
    error: np.ndarray = field(repr=False)
    region: np.ndarray = field(repr=False)
    seen: np.ndarray | None = field(default=None, repr=False)


def figures(reference: np.ndarray, ours: np.ndarray) -> dict:
    """The figures of the module's docstring for matching (k,) exposures."""
    ref, got = np.asarray(reference, np.float64), np.asarray(ours, np.float64)
    err = np.abs(got - ref)
    region = np.where(ref >= 1.0 - 1e-9, 0, np.where(ref <= 1e-9, 1, 2))
    out = {"pixels": int(len(ref)),
           "agreement": float(np.mean((ref >= SNOW_EXPOSURE) == (got >= SNOW_EXPOSURE))) if len(ref) else 1.0,
           "mae": float(err.mean()) if len(ref) else 0.0}
    for i, name in enumerate(REGIONS):
        sel = region == i
        out[name] = {"share": float(sel.mean()) if len(ref) else 0.0,
                     "mae": float(err[sel].mean()) if sel.any() else 0.0,
                     "bias": float((got - ref)[sel].mean()) if sel.any() else 0.0}
    out["outside_rim_mae"] = float(err[region != 2].mean()) if (region != 2).any() else 0.0
    shelter = ref < SHELTER_EXPOSURE
    out["shelter_share"] = float(shelter.mean()) if len(ref) else 0.0
    out["sheltered_shown_snowy"] = float(np.mean(got[shelter] >= SNOW_EXPOSURE)) if shelter.any() else 0.0
    return out


def seen_figures(reference: np.ndarray, seen: np.ndarray, exposure_noise: float) -> dict:
    """The picture a user sees, its f_e with the noise, against the reference (k,) each:
    ``agreement``, ``mae`` and ``sheltered_shown_snowy`` (the share of the pixels with a
    reference under SHELTER_EXPOSURE that show f_e >= SNOW_EXPOSURE), as ``figures``."""
    f = figures(reference, seen)
    return {"exposure_noise": float(exposure_noise), "agreement": f["agreement"], "mae": f["mae"],
            "sheltered_shown_snowy": f["sheltered_shown_snowy"]}


def validate(renderer, scene, camera, params, rays: int = DEFAULT_RAYS, control=None,
             instant=None) -> Validation:
    """Measure ``renderer``'s exposure of ``scene`` from ``camera`` (a capability that
    draws pictures takes its renderer first, as one that draws none takes an engine)
    against rays to the sky through the cone of ``params.fall_spread_deg``. ``control``:
    (h, w) array in [0, 1] over the occlusion map, multiplying both exposures, as in a
    render.
    ``instant``: a snowfall's moment (``Snowfall.instant()``): the meshes are measured
    where its pose puts them, the snow falling along its direction. Returns a
    :class:`Validation`."""
    from .derive import sky_view

    if rays < 1:
        raise ParamError(f"rays must be at least 1, not {rays}")
    # the exposure of the surface itself, as the rays see it: no noise, and no snow depth
    # lifting the drawn points off the mesh the rays are cast against (f_e does not change)
    quiet = params.replace(exposure_noise=0.0, displacement="off")
    frame = renderer.render(scene, camera, quiet, control=control, instant=instant)
    pose = None if instant is None else instant.pose
    direction = quiet.direction if instant is None else tuple(instant.direction)
    up = -np.asarray(direction, dtype=np.float64)
    counted = frame.mask & (np.nan_to_num(frame.normal) @ up > UP_FACING_COS)
    ref = np.full(frame.mask.shape, np.nan, np.float32)
    ours = np.full(frame.mask.shape, np.nan, np.float32)
    region = np.full(frame.mask.shape, -1, np.int8)
    points = frame.position[counted]
    engine = Sky(scene, None if pose is None else pose.transforms)
    r = reference_exposure(scene, points, frame.normal[counted], direction, quiet.fall_spread_deg, rays,
                           intersector=engine)
    if control is not None:  # as the render: f_e times the map where the point lies in it
        r = r * control_at(control, sky_view(scene, quiet.replace(direction=direction), pose), points)
    ref[counted], ours[counted] = r, frame.exposure[counted]
    region[counted] = np.where(r >= 1.0 - 1e-9, 0, np.where(r <= 1e-9, 1, 2))
    figs = figures(r, frame.exposure[counted])
    # the picture a user sees: the same surface (no displacement), the noise as asked
    shown = renderer.render(scene, camera, params.replace(displacement="off"), control=control,
                            instant=instant).exposure
    seen = np.full(frame.mask.shape, np.nan, np.float32)
    seen[counted] = shown[counted]
    figs["seen"] = seen_figures(r, shown[counted], params.exposure_noise)
    figs["cut_short_rays"] = engine.cut_short
    figs.update({"rays_per_pixel": len(cone_directions(up, quiet.fall_spread_deg, rays)),
                 "fall_spread_deg": quiet.fall_spread_deg, "rim_mode": quiet.rim, "size": list(renderer.size)})
    if instant is not None:
        figs["at_h"] = float(instant.elapsed_h)
    if control is not None:
        figs["control"] = True
    return Validation(figs, ref, ours, (ours - ref).astype(np.float32), region, seen)


def report(validation: Validation, source: str) -> list[str]:
    """The figures as the lines ``snowcover validate`` prints, ``source`` naming the scene."""
    f = validation.figures
    what = "".join([f"; at {f['at_h']:g} h of the snowfall" if "at_h" in f else "",
                    "; exposure times the control map" if f.get("control") else ""])
    lines = [f"{source}: {f['pixels']:,} up-facing pixels, {f['rays_per_pixel']} rays each through a "
             f"{f['fall_spread_deg']:g}° cone; rim = {f['rim_mode']}{what}",
             f"  agreement (snow / no snow) {f['agreement']:.1%}   f_e mean abs error {f['mae']:.4f}",
             "  bias = ours - rays' exposure: + is too much snow, - too little"]
    for name in REGIONS:
        r = f[name]
        sign = ("none" if abs(r["bias"]) < BIAS_SHOWN else "too much snow" if r["bias"] > 0 else "too little snow")
        lines.append(f"  {name:9s} {r['share']:6.1%} of pixels   mean abs error {r['mae']:.4f}   "
                     f"bias {r['bias']:+.4f} ({sign})")
    lines.append(f"  outside the rim: mean abs error {f['outside_rim_mae']:.4f}")
    if "seen" in f:
        s = f["seen"]
        lines.append(f"  as seen (exposure noise {s['exposure_noise']:g}): agreement {s['agreement']:.1%}   "
                     f"sheltered (rays < {SHELTER_EXPOSURE:g}: {f['shelter_share']:.1%} of pixels) shown snowy "
                     f"{s['sheltered_shown_snowy']:.1%}, noise off {f['sheltered_shown_snowy']:.1%}")
    return lines


def write(validation: Validation, folder) -> Path:
    """error.png (blue: too little exposure, red: too much, white: right, grey: not
    counted), reference.png, ours.png, seen.png (f_e with the noise), region.png (the
    regions in REGION_KEY's colours, their key drawn below the map) and figures.json into
    ``folder``."""
    from PIL import Image

    from .legend import with_key
    from ..srgb import to_uint8
    from ..outputs import check_folder

    folder, _ = check_folder(folder)
    folder.mkdir(exist_ok=True)
    counted = ~np.isnan(validation.error)
    e = np.clip(np.nan_to_num(validation.error), -1.0, 1.0)
    rgb = np.stack([1.0 - np.maximum(-e, 0.0), 1.0 - np.abs(e), 1.0 - np.maximum(e, 0.0)], axis=-1)
    rgb[~counted] = 0.35
    Image.fromarray(to_uint8(rgb)).save(folder / "error.png")
    for name in ("reference", "ours", "seen"):
        if getattr(validation, name) is not None:
            Image.fromarray(to_uint8(np.nan_to_num(getattr(validation, name), nan=0.0))).save(folder / f"{name}.png")
    palette = np.array([color for _, color in REGION_KEY], np.uint8)
    region = palette[np.where(validation.region < 0, len(REGIONS), validation.region)]
    with_key(region, REGION_KEY).save(folder / "region.png")
    (folder / "figures.json").write_text(json.dumps(validation.figures, indent=1))
    return folder
