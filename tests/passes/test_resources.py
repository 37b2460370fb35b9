"""Cache keys derived from what each resource reads (gl/resources.py, params ``reads``).

Every SnowParams field that declares a resource remakes it when it changes; every field
that declares neither it nor what it is made from keeps it. No key is kept by hand, so a
field added with the wrong declaration fails here.
"""

from dataclasses import fields

import numpy as np
import pytest

from snowcover import Mesh, Scene, SnowParams
from snowcover.params import RESOURCES

#: Made after (gl.resources.RESOURCES' ``after``, as params fields see it).
UPSTREAM = {"sky": (), "ring": ("sky",), "noise": (), "cube": (), "vertex_snow": ("sky", "surface"),
            "surface": ("sky",)}


def _scene() -> Scene:
    ground = Mesh(np.array([[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2]], np.float32),
                  np.array([[0, 2, 1], [0, 3, 2]], np.int32))
    lo, hi = -0.5, 0.5
    box = np.array([[x, y, z] for x in (lo, hi) for y in (0.8, 1.0) for z in (lo, hi)], np.float32)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int32)
    return Scene([ground, Mesh(box, faces)])


#: Base parameters under which each resource is in use (the ring packed, the cube map on).
BASE = {"sky": {}, "ring": {"packed_ring": True, "rim": "fixed", "ring_samples": 4},
        "noise": {}, "cube": {"cube_map_normalize": True}, "vertex_snow": {}, "surface": {}}


def _other(name: str, value):
    """A valid value of field ``name`` other than ``value``."""
    f = {f.name: f for f in fields(SnowParams)}[name]
    lo, hi = f.metadata["range"]
    choices = f.metadata["choices"]
    if name == "direction":
        return (0.2, -1.0, 0.1)
    if choices is not None:
        return next(c for c in choices if c != value)
    if isinstance(f.default, bool):
        return not value
    if isinstance(f.default, tuple):
        return tuple(min(c + 0.05, hi) if hi is not None and c + 0.05 <= hi else c - 0.05 for c in value)
    if value is None:
        return 0.25 if hi is None or hi >= 0.25 else hi
    if isinstance(value, int):
        return next(v for v in (value + 4, value + 1, value - 1) if (hi is None or v <= hi) and (lo is None or v >= lo))
    step = 0.1 * (hi - lo) if (lo is not None and hi is not None) else 0.5
    return value + step if hi is None or value + step <= hi else value - step


def _use(renderer, scene, name, params):
    """Ask for resource ``name`` under ``params``; how many times it has been made."""
    engine = renderer.engine
    if name == "sky":
        engine.sky_map(scene, params)
    elif name in ("ring", "noise", "cube"):
        engine.surface_inputs(scene, params)
    elif name == "surface":
        engine.snow_surface(scene, params)
    else:
        engine.vertex_snow(scene, params)
    return engine.cache.made[name]


def _content(renderer, scene, name, params) -> list:
    """What resource ``name`` holds under ``params``, as arrays (to compare a kept one with
    one made afresh)."""
    engine = renderer.engine
    if name == "sky":
        return [engine.sky_map(scene, params).read()]
    if name == "ring":
        return [np.frombuffer(t.read(), np.float32) for t in engine.surface_inputs(scene, params).ring_packed]
    if name == "noise":
        return [np.frombuffer(engine.surface_inputs(scene, params).noise.read(), np.uint8)]
    if name == "cube":
        cube = engine.surface_inputs(scene, params).cube
        return [] if cube is None else [np.frombuffer(cube.read(face), np.uint8) for face in range(6)]
    if name == "surface":
        return [a for m in engine.snow_surface(scene, params).meshes
                for a in (m.positions, m.faces, m.normals_for_snow) + (() if m.skirts is None else (m.skirts,))]
    out = []
    for v in engine.vertex_snow(scene, params):
        out += [v.exposure, v.inclination, v.snow, v.offset] + ([] if v.limit is None else [v.limit])
    return out


def _small(**changes) -> SnowParams:
    return SnowParams(map_size=256, **changes)


@pytest.mark.parametrize("name", RESOURCES)
def test_every_declared_field_remakes_its_resource(renderer, name):
    scene = _scene()
    declared = SnowParams.fields_read_by(name)
    assert declared, f"{name} reads no field"
    base = _small(**BASE[name])
    for field in declared:
        if name == "surface" and field == "surface":
            continue  # (given: no refinement to make; test_adapt.py checks it)
        before = _use(renderer, scene, name, base)
        changed = base.replace(**{field: _other(field, getattr(base, field))})
        assert _use(renderer, scene, name, changed) == before + 1, f"{field} did not remake {name}"
        assert _use(renderer, scene, name, changed) == before + 1, f"{name} was not kept for {field}"


@pytest.mark.parametrize("name", RESOURCES)
def test_every_undeclared_field_keeps_it(renderer, name):
    scene = _scene()
    reads = set(SnowParams.fields_read_by(name))
    for up in UPSTREAM[name]:
        reads |= set(SnowParams.fields_read_by(up))
    # the thickness enters the per-vertex snow as the limits' depth, only where they are on
    base = _small(**BASE[name], **({"slide": "paper", "support": "paper"} if name == "vertex_snow" else {}))
    undeclared = [f.name for f in fields(SnowParams) if f.name not in reads]
    assert "snow_color" in undeclared and "background" in undeclared
    for field in undeclared:
        before = _use(renderer, scene, name, base)
        changed = base.replace(**{field: _other(field, getattr(base, field))})
        assert _use(renderer, scene, name, changed) == before, f"{field} remade {name}"
        # and rightly so: made afresh under the changed field, it holds the same
        kept = _content(renderer, scene, name, changed)
        renderer.engine.cache.forget(name)
        fresh = _content(renderer, scene, name, changed)
        assert len(kept) == len(fresh) and all(np.array_equal(a, b) for a, b in zip(kept, fresh)), (
            f"{name} depends on {field}, which does not declare it")


def test_the_thickness_remakes_vertex_snow_only_where_the_limits_compare_with_it(renderer):
    scene = _scene()
    for limited, expect in ((True, 1), (False, 0)):
        base = _small(**({} if limited else {"slide": "paper", "support": "paper"}))
        before = _use(renderer, scene, "vertex_snow", base)
        assert _use(renderer, scene, "vertex_snow", base.replace(thickness=0.3)) == before + expect


def test_a_field_naming_an_unknown_resource_is_refused():
    with pytest.raises(ValueError, match="unknown resource"):
        SnowParams.fields_read_by("shadow")


def test_a_rebuild_that_fails_leaves_nothing_released_in_the_cache(renderer, monkeypatch):
    """Interrupted while it uploads scene B (Ctrl-C in a notebook), the renderer draws scene
    A again afresh: the upload of A it had released first is not handed out again (it drew
    one flat colour)."""
    from snowcover import Camera, demo_scene
    import snowcover.engine as engine_module

    a, b = _scene(), demo_scene()
    camera = Camera.orbit(a, azimuth=30)
    want = renderer.image(a, camera, _small())
    real = engine_module.GpuScene

    def interrupted(ctx, scene):
        raise KeyboardInterrupt

    monkeypatch.setattr(engine_module, "GpuScene", interrupted)
    with pytest.raises(KeyboardInterrupt):
        renderer.image(b, camera, _small())
    monkeypatch.setattr(engine_module, "GpuScene", real)
    again = renderer.image(a, camera, _small())
    assert again.std() > 5 and np.array_equal(again, want)


def test_a_sky_map_skipping_closed_meshes_faces_turned_away_has_the_same_texels(renderer):
    """The sky pass culls the back faces of closed meshes (they lie behind their front faces
    from any direction): the map is the one drawn with every face."""
    from snowcover.bench import bench_scene, standin_mesh
    from snowcover.passes.sky import render_sky_map

    scene = bench_scene(standin_mesh(4000))
    gpu = renderer.engine.gpu_scene(scene)
    assert [m.closed for m in gpu.meshes] == [True, True, False]
    for direction in ((0.0, -1.0, 0.0), (0.3, -0.8, 0.5), (-0.7, -0.2, 0.1)):
        culled = render_sky_map(renderer.kit, gpu, direction, 512).read()
        kept = [m.closed for m in gpu.meshes]
        try:
            for m in gpu.meshes:
                m.closed = False
            every_face = render_sky_map(renderer.kit, gpu, direction, 512).read()
        finally:
            for m, c in zip(gpu.meshes, kept):
                m.closed = c
        np.testing.assert_array_equal(culled, every_face)
