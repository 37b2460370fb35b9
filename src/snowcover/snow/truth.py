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
a render multiplies f_e. The figures count the pixels whose surface can hold snow, each
weighted by the share its slope lets lie (``counted.hold_weight``: the inclination term f_inc
without its noise, cos of the slope faded to 0 at ``slide_limit_deg``), so a flat floor
counts fully, a 60° roof half and a wall nothing (a building seen from outside is mostly
wall, which the cone's rays half see):

- ``agreement``: share of pixels where both say snow, or both say none (exposure >=
  SNOW_EXPOSURE);
- ``mae``: mean absolute error of f_e;
- by region of the reference: ``open`` (every ray escapes), ``sheltered`` (none does) and
  ``rim`` (some do): each region's share of the pixels and its mean absolute error;
- ``shelter_share``: share of pixels whose reference is under SHELTER_EXPOSURE, and
  ``sheltered_shown_snowy``: the share of those the method makes snowy;
- ``seen``: ``agreement``, ``mae`` and ``sheltered_shown_snowy`` of the f_e with the
  noise (``exposure_noise`` as asked);
- ``cut_short_rays``: rays stopped after rays.MAX_CUTOUT_CROSSINGS cut-out texels (blocked).

``snowcover validate`` adds the products' figures (snowcover.products: the exported meshes'
snow and the LiDAR's labels against the picture from the same camera).

No GL here beyond the renderer handed in.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParamError
from .counted import COUNTED_BY, hold_weight, mean
from .rays import RAY_OFFSET_RADII, Sky, cone_directions

#: Exposure at or above which a pixel counts as snowy (for the agreement figure).
SNOW_EXPOSURE = 0.5
#: Reference exposure (share of rays escaping) under which a pixel counts as sheltered for
#: the "sheltered shown snowy" figure: less than a quarter of the snow reaches it.
SHELTER_EXPOSURE = 0.25
#: Rays per pixel when none is asked: the cone sampled by a Fibonacci spiral.
DEFAULT_RAYS = 64
#: Most rays cast in one call to the engine (memory: about 100 bytes a ray).
RAY_BATCH = 2_000_000
REGIONS = ("open", "sheltered", "rim")
#: A region's bias (ours - reference exposure) smaller than this in size is printed as none:
#: half the last digit the report shows (4 decimals).
BIAS_SHOWN = 5e-5
#: region.png's colours (8-bit sRGB) in the order of REGIONS, then the pixels not counted,
#: each with what its key says.
REGION_KEY = (("open: every ray escapes", (235, 235, 245)), ("sheltered: none does", (40, 40, 60)),
              ("rim: some do", (230, 150, 40)), ("not counted (facing down, background)", (90, 90, 90)))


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


def figures(reference: np.ndarray, ours: np.ndarray, weights: np.ndarray | None = None) -> dict:
    """The figures of the module's docstring for matching (k,) exposures, each pixel
    weighted by ``weights`` (k,) (hold_weight; None: each counts one)."""
    ref, got = np.asarray(reference, np.float64), np.asarray(ours, np.float64)
    w = None if weights is None else np.asarray(weights, np.float64)
    err = np.abs(got - ref)
    region = np.where(ref >= 1.0 - 1e-9, 0, np.where(ref <= 1e-9, 1, 2))
    out = {"pixels": int(len(ref)), "agreement": mean((ref >= SNOW_EXPOSURE) == (got >= SNOW_EXPOSURE), w, 1.0),
           "mae": mean(err, w)}
    for i, name in enumerate(REGIONS):
        sel = region == i
        ws = None if w is None else w[sel]
        out[name] = {"share": mean(sel, w), "mae": mean(err[sel], ws), "bias": mean((got - ref)[sel], ws)}
    rest = region != 2
    out["outside_rim_mae"] = mean(err[rest], None if w is None else w[rest])
    shelter = ref < SHELTER_EXPOSURE
    out["shelter_share"] = mean(shelter, w)
    out["sheltered_shown_snowy"] = mean(got[shelter] >= SNOW_EXPOSURE, None if w is None else w[shelter])
    return out


def seen_figures(reference: np.ndarray, seen: np.ndarray, exposure_noise: float, weights=None) -> dict:
    """The picture a user sees, its f_e with the noise, against the reference (k,) each:
    ``agreement``, ``mae`` and ``sheltered_shown_snowy`` (the share of the pixels with a
    reference under SHELTER_EXPOSURE that show f_e >= SNOW_EXPOSURE), as ``figures``."""
    f = figures(reference, seen, weights)
    return {"exposure_noise": float(exposure_noise), "agreement": f["agreement"], "mae": f["mae"],
            "sheltered_shown_snowy": f["sheltered_shown_snowy"]}


def validate(renderer, scene, camera, params, rays: int = DEFAULT_RAYS, control=None,
             instant=None, against=None, control_view=None) -> Validation:
    """Measure ``renderer``'s exposure of ``scene`` from ``camera`` (a capability that
    draws pictures takes its renderer first, as one that draws none takes an engine)
    against rays to the sky through the cone of ``params.fall_spread_deg``. ``control``:
    (h, w) array in [0, 1] over the occlusion map, multiplying both exposures, as in a
    render. ``against``: the Scene the rays are cast on (None: ``scene``; a splat's:
    splat.truth.discs); ``control_view``: the camera.SkyView the control map lies over
    (None: the scene's, as sky_view fits it; a splat's is fitted without its floaters).
    ``instant``: a snowfall's moment (``Snowfall.instant()``): the meshes are measured
    where its pose puts them, the snow falling along its direction. Returns a
    :class:`Validation`."""
    from .derive import sky_view

    if rays < 1:
        raise ParamError(f"rays must be at least 1, not {rays}")
    # the exposure of the surface itself, as the rays see it: no noise, and no snow depth
    # lifting the drawn points off the mesh the rays are cast against (f_e does not change)
    quiet = params.replace(exposure_noise=0.0, inclination_noise=0.0, displacement="off")
    frame = renderer.render(scene, camera, quiet, control=control, instant=instant)
    pose = None if instant is None else instant.pose
    direction = quiet.direction if instant is None else tuple(instant.direction)
    up = -np.asarray(direction, dtype=np.float64)
    weight = hold_weight(frame)
    counted = frame.mask & (weight > 0.0)
    ref = np.full(frame.mask.shape, np.nan, np.float32)
    ours = np.full(frame.mask.shape, np.nan, np.float32)
    region = np.full(frame.mask.shape, -1, np.int8)
    points = frame.position[counted]
    against = scene if against is None else against
    engine = Sky(against, None if pose is None else pose.transforms)
    r = reference_exposure(against, points, frame.normal[counted], direction, quiet.fall_spread_deg, rays,
                           intersector=engine)
    if control is not None:  # as the render: f_e times the map where the point lies in it
        view = control_view or sky_view(scene, quiet.replace(direction=direction), pose)
        r = r * control_at(control, view, points)
    ref[counted], ours[counted] = r, frame.exposure[counted]
    region[counted] = np.where(r >= 1.0 - 1e-9, 0, np.where(r <= 1e-9, 1, 2))
    figs = figures(r, frame.exposure[counted], weight[counted])
    # the picture a user sees: the same surface (no displacement), the noise as asked
    shown = renderer.render(scene, camera, params.replace(displacement="off"), control=control,
                            instant=instant).exposure
    seen = np.full(frame.mask.shape, np.nan, np.float32)
    seen[counted] = shown[counted]
    figs["seen"] = seen_figures(r, shown[counted], params.exposure_noise, weight[counted])
    figs["cut_short_rays"] = engine.cut_short
    figs["counted_by"] = COUNTED_BY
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
    lines = [f"{source}: {f['pixels']:,} pixels that can hold snow, {f['rays_per_pixel']} rays each through a "
             f"{f['fall_spread_deg']:g}° cone; rim = {f['rim_mode']}{what}",
             f"  every figure {f.get('counted_by', COUNTED_BY)}",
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
