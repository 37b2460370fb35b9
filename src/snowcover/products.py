"""The products against the picture, from one camera: what ``validate`` adds to its rays.

The picture's snow is made per pixel; the products' per vertex of the snow surface: the
exported meshes (``export.snowy_meshes``), which ``snowcover lidar`` casts its sweeps at
(``lidar.sweep.Target``). From the validation's camera, a ray from the eye through each
pixel that can hold snow meets those meshes (Embree), and what they say there is set
beside the picture's own f_p and depth at that pixel:

- ``export``: the meshes' per-vertex f_p interpolated over the face it met (the mesh
  rasterized): ``agreement`` (both snowy, f_p >= SNOW_LABEL_THRESHOLD, or both not) and
  ``mae`` of f_p;
- ``lidar``: the label a sweep gives a return there (``lidar.sweep.snow_at``: accumulated
  snow where f_p reaches the same threshold), against the picture's snowy or not:
  ``agreement``. The sweep's target is the export's mesh, so this equals the export's
  agreement unless one of the two paths changes;
- ``depth``: where either says snow, the mean absolute difference of the snow's depth
  (world units; the picture's is ``thickness.npy``) and the picture's mean depth there;
- ``elsewhere``: the share of the pixels whose ray met the products further than
  ELSEWHERE_SHARE of its length from the pixel's point, or met nothing (not compared);
- ``differ``: per mesh, the share of the weight where the export and the picture
  disagree, most first.

Every figure is weighted as snow/truth.py's, by what the slope lets lie
(snow.counted.hold_weight). ``snowcover validate`` adds them to its figures (``products``)
and its report. No GL here beyond the renderer handed in.
"""

from __future__ import annotations

import numpy as np

#: A product's surface met further than this share of the ray's length from the pixel's
#: point is another surface (a silhouette, a skirt), and the pixel is not compared.
ELSEWHERE_SHARE = 0.01
#: Most meshes the report names where the products and the picture differ.
NAMED_MESHES = 3


def products(renderer, scene, camera, params, control=None, instant=None) -> dict:
    """The figures of the module's docstring for ``scene`` drawn by ``renderer`` from
    ``camera`` with ``params`` (its full picture: displacement and exposure noise as asked;
    the inclination's noise off, as the weight is f_inc), ``control`` and a snowfall's
    ``instant`` as a render takes them."""
    from .export import snowy_meshes
    from .lidar.labels import ACCUMULATED_SNOW, SNOW_LABEL_THRESHOLD
    from .lidar.sweep import Target, plane_hits, snow_at
    from .snow.counted import hold_weight, mean

    params = params.replace(inclination_noise=0.0)  # (both sides: the weight is its f_inc)
    frame = renderer.render(scene, camera, params, control=control, instant=instant)
    weight = hold_weight(frame)
    counted = frame.mask & (weight > 0.0)
    target = Target(snowy_meshes(renderer.engine, scene, params, control=control, instant=instant))
    eye = np.asarray(camera.eye, np.float64)
    ray = frame.position[counted].astype(np.float64) - eye
    length = np.linalg.norm(ray, axis=1)
    ray /= np.maximum(length, 1e-30)[:, None]
    tri, _ = target.cast(np.broadcast_to(eye, ray.shape), ray)
    t = np.full(len(ray), np.inf)
    met = tri >= 0
    t[met] = plane_hits(target, eye, ray[met], tri[met])[0]
    near = met & (np.abs(t - length) <= ELSEWHERE_SHARE * length)
    fp, depth, mesh, label = snow_at(target, tri[near], eye + ray[near] * t[near, None])
    w = weight[counted]
    elsewhere = mean(~near, w)
    w = w[near]
    shown = frame.snow[counted][near].astype(np.float64)
    shown_depth = frame.thickness[counted][near].astype(np.float64)
    snowy = shown >= SNOW_LABEL_THRESHOLD
    agree = (fp >= SNOW_LABEL_THRESHOLD) == snowy
    lies = snowy | (fp >= SNOW_LABEL_THRESHOLD)
    total = float(w.sum())
    differ = {target.names[k]: float(w[~agree & (mesh == k)].sum() / total) for k in np.unique(mesh[~agree])}
    return {"pixels": int(near.sum()), "elsewhere": elsewhere,
            "export": {"agreement": mean(agree, w, 1.0), "mae": mean(np.abs(fp - shown), w)},
            "lidar": {"agreement": mean((label == ACCUMULATED_SNOW) == snowy, w, 1.0)},
            "depth": {"mae": mean(np.abs(depth - shown_depth)[lies], w[lies]),
                      "picture_mean": mean(shown_depth[lies], w[lies])},
            "differ": dict(sorted(differ.items(), key=lambda kv: -kv[1]))}


def report_lines(p: dict) -> list[str]:
    """The products' figures (``products``) as ``snowcover validate`` prints them (a
    splat's: its exported Gaussians against the picture, splat.truth.export_agreement)."""
    if "splat" in p:
        s = p["splat"]
        return [f"  the product from this camera: the snowy splat's per-Gaussian snow agrees with the picture on "
                f"{s['agreement']:.1%} of the {s['shown']:,} Gaussians it shows (f_p mean abs difference "
                f"{s['mae']:.4f})"]
    depth = p["depth"]
    lines = [f"  the products from this camera ({p['pixels']:,} pixels; {p['elsewhere']:.1%} met another surface, "
             "not compared):",
             f"    the export's per-vertex snow agrees with the picture on {p['export']['agreement']:.1%} "
             f"(f_p mean abs difference {p['export']['mae']:.4f}); the LiDAR labels on "
             f"{p['lidar']['agreement']:.1%}",
             f"    snow depth where snow lies: mean abs difference {depth['mae']:.3g} world units "
             f"(the picture's mean {depth['picture_mean']:.3g})"]
    differ = list(p["differ"].items())
    if not differ:
        lines.append("    where they differ: nowhere")
    else:
        named = ", ".join(f"{name!r} {share:.1%}" for name, share in differ[:NAMED_MESHES])
        more = f" and {len(differ) - NAMED_MESHES} more" if len(differ) > NAMED_MESHES else ""
        lines.append(f"    where they differ (share of the weight): {named}{more}")
    return lines
