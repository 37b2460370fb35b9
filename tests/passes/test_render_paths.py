"""The faster ways to the paper's picture give the same picture: the packed ring, the
normalisation cube map, deferred shading, the 8-bit image path, back-face culling."""

import numpy as np
import trimesh
import pytest

from helpers import paper_surface as P, render
from snowcover import Camera, Mesh, Scene, SnowParams, demo_scene


def test_packed_ring_gives_the_same_exposure(renderer):
    scene = demo_scene()
    a = render(renderer, scene, P(packed_ring=False))
    b = render(renderer, scene, P(packed_ring=True))
    np.testing.assert_array_equal(a.exposure, b.exposure)
    for k in (4, 5, 17):  # partial last blocks
        a = render(renderer, scene, P(ring_samples=k))
        b = render(renderer, scene, P(ring_samples=k, packed_ring=True))
        np.testing.assert_array_equal(a.exposure, b.exposure)


def test_cube_map_normalisation_looks_like_normalize(renderer):
    scene = demo_scene()
    f = render(renderer, scene, P())
    b = render(renderer, scene, P(cube_map_normalize=True, cube_map_size=128)).color
    diff = np.abs(f.color - b).max(axis=-1)[f.mask]  # over the scene, not the background
    # a 128² cube map interpolates directions to about 1e-3: the 99th percentile within
    # 0.01, all but a few pixels within 0.02 (the exceptions sit on exposure rims, where dE
    # tilts the normal steeply from one pixel to the next); and really a different path
    assert np.percentile(diff, 99) < 0.01 and np.mean(diff > 0.02) < 0.002 and diff.max() > 0.0


def test_the_normalisation_cube_map_follows_the_gl_face_layout():
    """§4.3's cube map, checked against the GL specification's face table (sc, tc, ma per
    major axis): looking a direction up the way GL does returns that direction."""
    from snowcover.passes.textures import normalize_cube_faces

    size = 32
    faces = np.frombuffer(normalize_cube_faces(size), np.uint8).reshape(6, size, size, 3)
    rng = np.random.default_rng(4)
    dirs = rng.normal(size=(2000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for rx, ry, rz in dirs:
        axis = int(np.argmax(np.abs([rx, ry, rz])))
        if axis == 0:
            face, sc, tc, ma = (0, -rz, -ry, rx) if rx > 0 else (1, rz, -ry, rx)
        elif axis == 1:
            face, sc, tc, ma = (2, rx, rz, ry) if ry > 0 else (3, rx, -rz, ry)
        else:
            face, sc, tc, ma = (4, rx, -ry, rz) if rz > 0 else (5, -rx, -ry, rz)
        s, t = (sc / abs(ma) + 1) / 2, (tc / abs(ma) + 1) / 2
        texel = faces[face, min(int(t * size), size - 1), min(int(s * size), size - 1)]
        decoded = texel / 255.0 * 2.0 - 1.0
        assert np.dot(decoded, (rx, ry, rz)) > 0.99, (face, (rx, ry, rz), decoded)


def test_the_fast_image_path_matches_the_full_frame(renderer):
    scene = demo_scene()
    renderer.resize((160, 120))
    cam = Camera.orbit(scene, aspect=160 / 120)
    for params in (SnowParams(), P(), SnowParams(shading="forward")):
        full = renderer.render(scene, cam, params).image().astype(int)
        fast = renderer.image(scene, cam, params).astype(int)
        assert fast.shape == full.shape and fast.dtype == np.int64
        assert np.abs(full - fast).max() <= 1  # the GPU's sRGB encoding rounds like ours


@pytest.mark.parametrize("displacement", ["method1", "off"])
def test_deferred_shading_matches_the_forward_pass(renderer, displacement):
    """The same equations, once per pixel instead of once per fragment: equal but for
    rounding, and for dE on the one-pixel seams where a pixel's neighbour is another surface,
    and where f_e changes from pixel to pixel (forward takes d(f_e) over a triangle's quad,
    its helper lanes extended over the triangle's plane; deferred over the screen's). The
    paper's receiver slope is the same plane (deferred keeps the face's normal that the
    derivatives span); only on faces the sky sees edge-on, where no snow lies (f_inc = 0),
    may f_e differ, each way's slope there being rounding."""
    scene = demo_scene()
    renderer.resize((320, 240))
    cam = Camera.orbit(scene, aspect=320 / 240)
    fwd = renderer.render(scene, cam, P(displacement=displacement, shading="forward"))
    dfr = renderer.render(scene, cam, P(displacement=displacement, shading="deferred"))
    assert np.array_equal(fwd.mask, dfr.mask) and fwd.mask.sum() > 15000
    m = fwd.mask
    lies = m & (fwd.inclination > 0)
    assert lies.sum() > 0.5 * m.sum()
    for a, b, where in ((fwd.snow, dfr.snow, m), (fwd.exposure, dfr.exposure, lies),
                        (fwd.inclination, dfr.inclination, m)):
        err = np.abs(a - b)[where]
        assert np.percentile(err, 99.9) < 2e-3 and err.mean() < 1e-4
    np.testing.assert_array_equal(fwd.position, dfr.position)
    np.testing.assert_array_equal(fwd.normal, dfr.normal)
    np.testing.assert_array_equal(fwd.thickness, dfr.thickness)
    colour = np.abs(fwd.color - dfr.color).max(axis=-1)
    # (0.0006 and 0.4 % under the paper's noise, which lifts most rims to f_e = 1; 0.005 and
    # 2.3 % with the centred noise, or none, whose rims keep their gradient)
    assert colour.mean() < 8e-3 and np.mean(colour > 0.02) < 0.04
    # deferred shading skips pixels where nothing was drawn
    np.testing.assert_array_equal(dfr.color[~m], fwd.color[~m])


def test_the_deferred_slope_is_not_taken_across_a_silhouette(renderer):
    """The paper's slope from screen derivatives, which deferred shading stores as the plane
    they span within the triangle, must not run from a box's face to the floor seen past
    its edge (as derivatives taken in the resolve, between pixels, would): an open, flat
    floor, part of one mesh with a box standing well clear of it in front of the camera,
    stays fully exposed right up to the box's silhouette."""
    floor = trimesh.creation.box(extents=(2.0, 0.02, 2.0))
    floor.apply_translation((0.0, -0.01, 0.0))
    post = trimesh.creation.box(extents=(0.3, 1.5, 0.3))
    post.apply_translation((0.0, 0.75, 2.2))    # 1.05 m in front of the floor's edge, on nothing
    both = trimesh.util.concatenate([floor, post])
    scene = Scene([Mesh(np.asarray(both.vertices, np.float32), np.asarray(both.faces, np.uint32), name="one")])
    renderer.resize((240, 180))
    cam = Camera(eye=(0.0, 1.4, 5.0), target=(0.0, 0.3, 0.0))
    params = SnowParams(exposure_noise=0.0, displacement="off")
    assert params.slope_bias == "derivatives" and params.shading == "deferred"
    frame = renderer.render(scene, cam, params)
    top = frame.mask & (np.abs(frame.position[..., 1]) < 1e-4) & (np.abs(frame.position[..., 2]) < 0.9)
    top &= np.abs(frame.position[..., 0]) < 0.9
    post = frame.mask & (frame.position[..., 2] > 2.0)
    near = np.zeros_like(post)  # floor pixels with a pixel of the post beside them
    for axis in (0, 1):
        for shift in (-1, 1):
            near |= np.roll(post, shift, axis=axis)
    edge = top & near
    assert top.sum() > 1000 and edge.sum() > 20
    assert np.all(frame.exposure[top] == 1.0)
    forward = renderer.render(scene, cam, params.replace(shading="forward"))
    assert np.all(forward.exposure[top] == 1.0)


# --- back-face culling ---------------------------------------------------------------------------
def test_back_faces_of_closed_meshes_are_skipped_without_changing_a_pixel(renderer):
    from snowcover.bench import bench_scene, standin_mesh
    from snowcover.gl.meshes import GpuScene
    from snowcover.passes.surface import near_reach

    blob = standin_mesh(4000)
    assert blob.closed
    flipped = Mesh(blob.positions, blob.faces[:, ::-1], -blob.normals)
    assert not flipped.closed  # inward winding: its front faces are the far ones
    opened = Mesh(blob.positions, blob.faces[:-10])
    assert not opened.closed
    culled = bench_scene(blob)
    two_sided = Scene([Mesh(m.positions, m.faces, m.normals, m.colors, double_sided=True, name=m.name)
                       for m in culled.meshes])
    renderer.resize((200, 150))
    for shading in ("deferred", "forward"):
        # (the meshes as given: a double-sided mesh also shades its crease skirts' backs as fronts)
        # (a bunny-sized depth: a quarter metre would bury the stand-in and show its backs)
        params = SnowParams(shading=shading, crease_deg=180.0, thickness=0.015 * culled.radius)
        cam = Camera.orbit(culled, aspect=200 / 150, elevation=20)
        a = renderer.render(culled, cam, params)
        b = renderer.render(two_sided, cam, params)
        np.testing.assert_array_equal(a.color, b.color)
        np.testing.assert_array_equal(a.snow, b.snow)
    # ... and the back faces really are skipped: fewer fragments pass the depth test
    passed = []
    for scene in (culled, two_sided):
        params = SnowParams(displacement="off")
        renderer.engine.sky_map(scene, params)
        query = renderer.ctx.query(samples=True)
        with query:
            renderer.draw(scene, cam, params, write_aovs=False)
        passed.append(query.samples)
    assert passed[0] < passed[1], passed
    gpu = GpuScene(renderer.ctx, culled)
    try:
        blob_gpu, ground_gpu = gpu.meshes[0], gpu.meshes[2]
        margin = near_reach(cam, 200 / 150)
        assert blob_gpu.may_cull(cam.eye, margin) and not ground_gpu.may_cull(cam.eye, margin)
        inside = blob_gpu.bounds.mean(axis=0)
        assert not blob_gpu.may_cull(inside, margin)
        # a moved mesh is asked in its own space: culled from afar, not from where it now is
        shift = np.eye(4)
        shift[:3, 3] = (50.0, 0.0, 0.0)
        gpu.set_pose([shift, None, None])
        assert blob_gpu.may_cull(cam.eye, margin)
        assert not blob_gpu.may_cull(inside + shift[:3, 3], margin)
        assert blob_gpu.may_cull(inside, margin)  # where it stood is outside it now
    finally:
        gpu.release()


def test_no_culling_where_back_faces_can_show(renderer, monkeypatch):
    """Cut-outs, an inward-wound part and a camera inside the snow layer keep back faces."""
    import trimesh

    from snowcover.gl.meshes import GpuMesh, GpuScene
    from snowcover.geometry.refine import subdivide

    box = trimesh.creation.box(extents=(2.0, 1.0, 2.0))
    v, f = np.asarray(box.vertices) + (0.0, 0.5, 0.0), np.asarray(box.faces)
    solid = Mesh(v, f, colors=(0.6, 0.4, 0.3, 1.0), name="box")
    assert solid.closed
    # a small inside-out box next to it: edges pair up, the total volume is positive
    inner = Mesh(np.concatenate([v, v * 0.2 + (3.0, 0.0, 0.0)]), np.concatenate([f, f[:, ::-1] + len(v)]))
    assert not inner.closed
    cutout = Mesh(v, f, uvs=np.zeros((len(v), 2)), texture=np.full((2, 2, 4), 255, np.uint8), alpha_cutoff=0.5)
    gpu = GpuScene(renderer.ctx, Scene([solid, cutout]))
    try:
        assert gpu.meshes[0].closed and not gpu.meshes[1].closed
    finally:
        gpu.release()
    # the eye 0.12 above the box top, inside a 0.2 thick method-1 layer
    ground = Mesh([[-4, 0, -4], [4, 0, -4], [4, 0, 4], [-4, 0, 4]], [[0, 2, 1], [0, 3, 2]], name="ground")
    scene = subdivide(Scene([solid, ground]), 0.1)
    cam = Camera(eye=(0.0, 1.12, 0.9), target=(0.0, 1.12, -1.0), fov=60.0, near=0.01, far=50.0)
    renderer.resize((160, 120))
    for shading in ("forward", "deferred"):
        params = SnowParams(shading=shading, map_size=512, thickness=0.2)
        a = renderer.render(scene, cam, params)
        with monkeypatch.context() as m:  # the reference: culling never allowed
            m.setattr(GpuMesh, "may_cull", lambda self, eye, margin: False)
            b = renderer.render(scene, cam, params)
        np.testing.assert_array_equal(a.mask, b.mask)
        np.testing.assert_array_equal(a.color, b.color)


def test_culling_ignores_the_hosts_winding_and_state_survives_an_error(renderer, monkeypatch):
    from snowcover.bench import bench_scene, standin_mesh
    from snowcover.passes import surface

    scene = bench_scene(standin_mesh(2000))
    renderer.resize((96, 72))
    cam = Camera.orbit(scene, aspect=96 / 72, elevation=30)
    ref = renderer.render(scene, cam, SnowParams(map_size=512))
    renderer.ctx.front_face = "cw"  # as a host sharing its context might leave it
    try:
        np.testing.assert_array_equal(renderer.render(scene, cam, SnowParams(map_size=512)).color, ref.color)
    finally:
        renderer.ctx.front_face = "ccw"
    real = surface.resolve

    def interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(surface, "resolve", interrupted)
    with pytest.raises(KeyboardInterrupt):
        renderer.render(scene, cam, SnowParams(map_size=512))
    monkeypatch.setattr(surface, "resolve", real)
    after = renderer.render(scene, cam, SnowParams(map_size=512))  # depth test and mask restored
    np.testing.assert_array_equal(after.mask, ref.mask)
    np.testing.assert_array_equal(after.color, ref.color)
