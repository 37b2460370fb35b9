"""The paper's benchmark (§5): two 16k-triangle models on a ground, the camera orbiting.

``snowcover bench`` measures frames per second as the median over N frames after a
warm-up, each frame finished (``ctx.finish()``), and the time of each pass: the
occlusion map (only when a variant re-renders it every frame), method 1's per-vertex
snow (ditto), the surface pass and the read-back of the image. Variants run in the same
process and take turns over ``rounds`` rounds per image size, so a machine whose speed
drifts slows them all alike and their ratios are comparable; absolute figures from
another day or machine are not.

The JSON written by ``--json`` is documented in docs/benchmarks.md.
"""

from __future__ import annotations

import math
import os
import platform
import time
from dataclasses import dataclass, field

import numpy as np

from .camera import Camera
from .params import PAPER_SETUP, SnowParams
from .scene import Mesh, Scene

#: Triangles of the generated stand-in for the Stanford bunny (the paper used 16k).
STANDIN_TRIANGLES = 16_000
#: Stand-in size (world units) and the gap between the two copies, as the bunny's.
MODEL_HEIGHT_M = 0.155
#: Ground: cells per side (so the snow can show where the models shelter it).
GROUND_CELLS = 96
#: Warm-up frames before timing (program compilation, first uploads).
WARMUP_FRAMES = 3
#: Rounds in which every variant is visited in turn (see time_variants).
ROUNDS = 3
#: Degrees the camera moves round the scene between two timed frames.
ORBIT_STEP_DEG = 7.0
DEFAULT_SIZES = ((600, 600), (900, 900), (1920, 1080))


def standin_mesh(triangles: int = STANDIN_TRIANGLES) -> Mesh:
    """A closed, lumpy, bunny-sized blob of about ``triangles`` triangles, with overhangs
    (so it shelters the ground and itself), made in code."""
    import trimesh

    rings = max(8, int(round(math.sqrt(triangles / 8.0))))  # a uv sphere has about 8 rings² triangles
    sphere = trimesh.creation.uv_sphere(radius=1.0, count=[rings, 2 * rings])
    v = sphere.vertices.copy()
    lon = np.arctan2(v[:, 2], v[:, 0])
    lat = np.arcsin(np.clip(v[:, 1], -1.0, 1.0))
    bump = 1.0 + 0.18 * np.sin(3 * lon) * np.cos(2 * lat) + 0.1 * np.sin(5 * lat + lon)
    v *= bump[:, None]
    scale = MODEL_HEIGHT_M / (v[:, 1].max() - v[:, 1].min())
    v = v * scale
    v[:, 1] -= v[:, 1].min()
    return Mesh(v, sphere.faces, colors=(0.72, 0.66, 0.58, 1.0), name="standin")


def bench_scene(model: Mesh) -> Scene:
    """Two copies of ``model`` side by side on a square ground, as in the paper's fig. 7."""
    lo, hi = model.bounds
    width = hi[0] - lo[0]
    centre = (lo + hi) / 2.0
    def placed(dx, name):
        shift = np.float32([dx - centre[0], -lo[1], -centre[2]])
        return Mesh(model.positions + shift, model.faces, model.normals, model.colors, name=name)

    a, b = placed(-0.6 * width, "model_a"), placed(0.6 * width, "model_b")
    side = 3.5 * width
    t = np.linspace(-side / 2, side / 2, GROUND_CELLS + 1)
    x, z = np.meshgrid(t, t)
    pos = np.stack([x, np.zeros_like(x), z], -1).reshape(-1, 3)
    n = GROUND_CELLS + 1
    i = np.arange(GROUND_CELLS)
    q = (i[:, None] * n + i[None, :]).ravel()
    faces = np.concatenate([np.stack([q, q + n, q + 1], 1), np.stack([q + 1, q + n, q + n + 1], 1)])
    ground = Mesh(pos, faces, normals=np.tile([0.0, 1.0, 0.0], (len(pos), 1)),
                  colors=(0.35, 0.42, 0.28, 1.0), name="ground")
    return Scene([a, b, ground], source="<bench>")


@dataclass
class Variant:
    """One configuration to time. ``snow`` False is the floor: plain Phong, no snow."""

    name: str
    params: SnowParams
    snow: bool = True
    sky_every_frame: bool = False
    moving: bool = False   # a snowfall in which one model moves every frame
    melting: bool = False  # that snowfall with a warm, sunny [melt] whose sun moves every step


#: The ``moving`` variant: the second model slides this many model widths across the
#: ground over MOVING_FRAMES frames (a step of the snowfall each), under a snowfall of
#: MOVING_RATE_M_PER_H, full cover after MOVING_COVER_H.
MOVING_SLIDE_WIDTHS, MOVING_FRAMES, MOVING_RATE_M_PER_H, MOVING_COVER_H = 1.0, 1000, 0.002, 0.5
#: The ``melt`` variant's weather: air °C and shortwave W/m² that melt, and a sun that starts
#: at this azimuth and elevation (degrees) and turns MELT_SUN_DEG_PER_STEP of azimuth a step:
#: the sun's 15°/h at steps of 72 s (a 2 h timeline's default step). Its map is drawn again
#: every step all the same, for the model that slides.
MELT_AIR_C, MELT_SHORTWAVE_W_M2, MELT_SUN_AZIMUTH_DEG, MELT_SUN_ELEVATION_DEG = 3.0, 500.0, 120.0, 30.0
MELT_SUN_DEG_PER_STEP = 0.3


def variants(full: SnowParams) -> list[Variant]:
    """The default full effect, the floor, and one change each from the full effect."""
    v = [Variant("full", full), Variant("plain", full.replace(displacement="off"), snow=False)]
    for k in (4, 8, 16):
        v.append(Variant(f"ring{k + 1}", full.replace(ring_samples=k)))
    v.append(Variant("paper", full.replace(**PAPER_SETUP)))
    v.append(Variant("packed_ring", full.replace(packed_ring=not full.packed_ring)))
    v.append(Variant("cube_map", full.replace(cube_map_normalize=not full.cube_map_normalize)))
    v.append(Variant("noise_lookups", full.replace(noise_lookups=3 - full.noise_lookups)))
    other = "forward" if full.shading == "deferred" else "deferred"
    v.append(Variant(other, full.replace(shading=other)))
    v.append(Variant("method2", full.replace(displacement="method2")))
    v.append(Variant("no_displacement", full.replace(displacement="off")))
    v.append(Variant("vertex_snow_readback", full.replace(vertex_snow="readback"), sky_every_frame=True))
    v.append(Variant("sky_every_frame", full, sky_every_frame=True))
    v.append(Variant("rim_fixed" if full.rim == "blocker" else "rim_blocker",
                     full.replace(rim="fixed" if full.rim == "blocker" else "blocker")))
    v.append(Variant("truth_off", full.replace(rim="fixed", slide="paper", support="paper")))
    v.append(Variant("moving", full, moving=True))
    v.append(Variant("melt", full, moving=True, melting=True))
    return v


def _moving_snowfall(scene, params, melting: bool = False):
    """A snowfall over the bench scene whose second model slides a little every step (with
    ``melting``, in the melt variant's weather, melting)."""
    from .snowfall.fall import Snowfall
    from .snowfall.timeline import Timeline

    lo, hi = scene.meshes[1].bounds
    slide = MOVING_SLIDE_WIDTHS * float(hi[0] - lo[0])
    timeline = {
        "duration_h": float(MOVING_FRAMES), "rate_m_per_h": MOVING_RATE_M_PER_H, "cover_h": MOVING_COVER_H,
        "step_h": 1.0,
        "move": [{"mesh": scene.meshes[1].name, "keys": [{"t_h": 0.0, "translate": [0, 0, 0]},
                                                          {"t_h": float(MOVING_FRAMES), "translate": [0, 0, slide]}]}]}
    if melting:
        turned = MELT_SUN_AZIMUTH_DEG + MELT_SUN_DEG_PER_STEP * MOVING_FRAMES
        keys = [{"t_h": 0.0, "sun_azimuth_deg": MELT_SUN_AZIMUTH_DEG},
                {"t_h": float(MOVING_FRAMES), "sun_azimuth_deg": turned}]
        for k in keys:
            k.update(air_c=MELT_AIR_C, shortwave_w_m2=MELT_SHORTWAVE_W_M2, sun_elevation_deg=MELT_SUN_ELEVATION_DEG)
        timeline.update(weather={"keys": keys}, melt={})
    return Snowfall(scene, Timeline.from_dict(timeline), params)


@dataclass
class Result:
    size: tuple
    variant: str
    fps: float
    ms: dict = field(default_factory=dict)
    frames: int = 0
    triangles: int = 0

    def to_json(self) -> dict:
        return {"size": f"{self.size[0]}x{self.size[1]}", "variant": self.variant, "fps": self.fps,
                "ms": self.ms, "frames": self.frames, "triangles": self.triangles}


def _timed(fn, ctx) -> float:
    t = time.perf_counter()
    fn()
    ctx.finish()
    return (time.perf_counter() - t) * 1000.0


def _frames(renderer, scene, variant: Variant, first: int, frames: int, passes: dict):
    """Time ``frames`` orbiting frames of ``variant`` (from orbit step ``first``) after a
    warm-up, appending each pass's milliseconds to ``passes``. The frames are drawn as an
    application would; every other one is drawn once more with ``Renderer.clock`` on
    (the GPU finished between passes), only for the split of deferred shading's geometry
    and resolve passes, so that split's extra synchronisation is not in the fps."""
    ctx = renderer.ctx
    aspect = renderer.size[0] / renderer.size[1]
    for i in range(first - WARMUP_FRAMES, first + frames):
        cam = Camera.orbit(scene, azimuth=30.0 + ORBIT_STEP_DEG * i, elevation=25.0, aspect=aspect)
        sky = vs = 0.0
        instant = None
        if variant.moving:  # one step: the map and every vertex's snow made again, accumulated
            fall = passes.setdefault("_snowfall", [_moving_snowfall(scene, variant.params, variant.melting)])[0]
            sky = _timed(lambda: fall.step(renderer.engine, 1.0), ctx)
            instant = fall.instant()
        if variant.sky_every_frame:
            renderer.engine.invalidate_sky()
            sky = _timed(lambda: renderer.engine.sky_map(scene, variant.params), ctx)
            if variant.snow and variant.params.displacement == "method1":
                vs = _timed(lambda: renderer.engine.vertex_snow(scene, variant.params), ctx)
        def draw():
            renderer.draw(scene, cam, variant.params, write_aovs=False, snow=variant.snow, instant=instant)

        surf = _timed(draw, ctx)
        read = _timed(renderer.read_image, ctx)
        if i >= first:
            for k, v in (("sky", sky), ("vertex_snow", vs), ("surface", surf), ("readback", read),
                         ("frame", sky + vs + surf + read)):
                passes.setdefault(k, []).append(v)
            if (i - first) % 2 == 0:
                renderer.clock.on = True
                try:
                    draw()
                finally:
                    renderer.clock.on = False
                for k in ("geometry", "resolve"):  # deferred shading's two passes
                    if k in renderer.clock.ms:
                        passes.setdefault(k, []).append(renderer.clock.ms[k])


def _result(renderer, scene, variant: Variant, passes: dict) -> Result:
    ms = {k: float(np.median(v)) for k, v in passes.items() if v and not k.startswith("_")}
    return Result(renderer.size, variant.name, 1000.0 / ms["frame"], ms, len(passes["frame"]),
                  scene.triangle_count)


def time_variant(renderer, scene, variant: Variant, frames: int) -> Result:
    """Median per-pass milliseconds and fps of ``variant`` over ``frames`` orbiting frames."""
    passes: dict = {}
    _frames(renderer, scene, variant, WARMUP_FRAMES, frames, passes)
    return _result(renderer, scene, variant, passes)


def time_variants(renderer, scene, todo: list, frames: int, rounds: int = 1, step=None) -> list:
    """Time every variant of ``todo`` over ``frames`` frames, split into ``rounds`` rounds
    that visit the variants in turn, so a machine whose speed drifts (a busy neighbour, a
    clock that changes) slows them all alike and their ratios stay fair. ``step()`` is
    called after each round of each variant (progress)."""
    rounds = max(1, min(rounds, frames))
    passes = {v.name: {} for v in todo}
    done = {v.name: 0 for v in todo}
    for r in range(rounds):
        for v in todo:
            n = frames * (r + 1) // rounds - done[v.name]
            _frames(renderer, scene, v, WARMUP_FRAMES + done[v.name], n, passes[v.name])
            done[v.name] += n
            if step is not None:
                step(v)
    return [_result(renderer, scene, v, passes[v.name]) for v in todo]


def environment(renderer) -> dict:
    info = renderer.info
    return {"renderer": info["renderer"], "gl_version": info["gl_version"], "vendor": info["vendor"],
            "cpus": os.cpu_count() or 0, "llvmpipe_threads": os.environ.get("LP_NUM_THREADS"),
            "python": platform.python_version(), "machine": platform.machine()}


def surface_cost(renderer, scene, params: SnowParams) -> dict:
    """What making the snow surface costs, once per snow state and not per frame: its crease
    split (geometry.creases) and its adaptive refinement (snow.adapt), seconds, and the
    triangles before and after."""
    from .geometry.creases import snow_surface

    t0 = time.perf_counter()
    snow_surface(scene, params.crease_deg)
    crease_s = time.perf_counter() - t0
    surface = renderer.engine.snow_surface(scene, params)
    made = renderer.engine.refinement if params.surface == "adaptive" else None
    return {"triangles": scene.triangle_count, "after": surface.triangle_count, "crease_s": crease_s,
            "adapt_s": made.seconds if made is not None else 0.0}


def run(scene, sizes, frames: int, full: SnowParams | None = None, only=None, progress=None,
        rounds: int = ROUNDS) -> dict:
    """Time every variant at every size (variants in turn, ``rounds`` times). Returns the
    JSON-ready report. progress: a bar on stderr (None: only when it is a terminal)."""
    from .progress import bar
    from .renderer import Renderer

    full = full or SnowParams()
    todo = [v for v in variants(full) if only is None or v.name in only]
    renderer = Renderer(sizes[0])
    report = {**environment(renderer), "scene": scene.source, "results": [],
              "snow_surface": surface_cost(renderer, scene, full)}
    rounds = max(1, min(rounds, frames))
    report["rounds"] = rounds
    steps = bar(len(sizes) * len(todo) * rounds, "bench", "run", progress)
    for size in sizes:
        renderer.resize(size)

        def step(v):
            steps.set_postfix_str(f"{size[0]}x{size[1]} {v.name}")
            steps.update()

        for res in time_variants(renderer, scene, todo, frames, rounds, step):
            report["results"].append(res.to_json())
    steps.close()
    renderer.release()
    return report


def table(report: dict) -> str:
    """The report as a plain-text table with the snow/plain ratio per size."""
    lines = [f"renderer: {report['renderer']}  |  OpenGL {report['gl_version']}  |  "
             f"{report['cpus']} CPUs  |  LP_NUM_THREADS={report['llvmpipe_threads'] or '(default)'}  |  "
             f"variants in turn, {report.get('rounds', 1)} rounds",
             f"{'size':>10} {'variant':<22} {'fps':>8} {'frame ms':>9} {'sky':>7} {'vsnow':>7} "
             f"{'surface':>8} {'(geom':>7} {'resolve)':>8} {'read':>7} {'vs full':>8}"]
    by_size: dict = {}
    for r in report["results"]:
        by_size.setdefault(r["size"], []).append(r)
    for size, rows in by_size.items():
        full = next((r for r in rows if r["variant"] == "full"), None)
        plain = next((r for r in rows if r["variant"] == "plain"), None)
        for r in rows:
            m = r["ms"]
            rel = f"{m['frame'] / full['ms']['frame']:.2f}" if full else ""
            geom = f"{m['geometry']:>7.2f} {m['resolve']:>8.2f}" if "geometry" in m else f"{'':>7} {'':>8}"
            lines.append(f"{size:>10} {r['variant']:<22} {r['fps']:>8.1f} {m['frame']:>9.2f} {m['sky']:>7.2f} "
                         f"{m['vertex_snow']:>7.2f} {m['surface']:>8.2f} {geom} {m['readback']:>7.2f} {rel:>8}")
        if full and plain:
            lines.append(f"{size:>10} snow / plain frame time: {full['ms']['frame'] / plain['ms']['frame']:.2f}")
        moving = next((r for r in rows if r["variant"] == "moving"), None)
        melt = next((r for r in rows if r["variant"] == "melt"), None)
        if moving and melt:
            lines.append(f"{size:>10} melt step / snowfall step: {melt['ms']['sky'] / moving['ms']['sky']:.2f}")
    made = report.get("snow_surface")
    if made:
        lines.append(f"the snow surface (once per snow state): creases {made['crease_s'] * 1e3:.0f} ms, adaptive "
                     f"{made['adapt_s'] * 1e3:.0f} ms; {made['triangles']:,} -> {made['after']:,} triangles")
    return "\n".join(lines)
