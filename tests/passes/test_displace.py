"""Snow with thickness: method 1 and 2 of the paper, subdivision, the per-vertex snow.
(The mesh export: test_export.py.)"""

import numpy as np
import pytest
import trimesh

from helpers import THICK, paper_thickness
from snowcover import Camera, Mesh, Scene
from snowcover.snow import derive
from snowcover.demo import TABLE_HALF_SIZE_M, slope_scene, table_scene
from snowcover.geometry.refine import subdivide
from helpers import SHARED_SCENES

#: The paper's thickness (§3.3) everywhere: its fixed ring, its f_inc, every part the same
#: depth (test_truth.py has the snow that slides and the depth a twig can carry).
SnowParams = paper_thickness


def test_subdivide_splits_long_edges_and_keeps_attributes():
    s = table_scene()
    fine = subdivide(s, 0.3)
    for m in fine.meshes:
        e = m.positions[m.faces[:, [1, 2, 0]]] - m.positions[m.faces]
        assert np.linalg.norm(e, axis=-1).max() <= 0.3 + 1e-6
        np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(fine.bounds, s.bounds)
    assert fine.triangle_count > 10 * s.triangle_count
    # colours and UVs are interpolated with the position: a gradient stays a gradient
    quad = Mesh([[0, 0, 0], [4, 0, 0], [4, 0, 4], [0, 0, 4]], [[0, 2, 1], [0, 3, 2]],
                colors=[[0, 0, 0, 1], [1, 0, 0, 1], [1, 0, 0, 1], [0, 0, 0, 1]],
                uvs=[[0, 0], [1, 0], [1, 1], [0, 1]], texture=np.full((2, 2, 4), 255, np.uint8))
    split = subdivide(Scene([quad]), 0.5).meshes[0]
    x, z = split.positions[:, 0], split.positions[:, 2]
    np.testing.assert_allclose(split.colors[:, 0], x / 4.0, atol=1e-6)  # red grows with x
    np.testing.assert_allclose(split.uvs, np.stack([x, z], 1) / 4.0, atol=1e-6)


def test_vertices_under_the_table_stay_and_open_ground_rises_by_the_thickness(renderer, fine_tables):
    params = SnowParams(thickness=THICK)
    snow = renderer.engine.vertex_snow(fine_tables, params)
    ground, vs = fine_tables.meshes[0], snow[0]
    cheb = np.abs(ground.positions[:, [0, 2]]).max(axis=1)
    radius = derive.ring_radius(params, renderer.engine.sky_map(fine_tables, params).view)
    under = cheb < TABLE_HALF_SIZE_M - radius - 0.05
    far = cheb > TABLE_HALF_SIZE_M + radius + 0.05
    assert under.sum() > 20 and far.sum() > 500
    assert np.all(vs.offset[under] == 0.0) and np.all(vs.snow[under] == 0.0)
    np.testing.assert_allclose(vs.offset[far], np.tile([0.0, 1.0, 0.0], (far.sum(), 1)), atol=1e-6)
    # the table top's upper face rises by the thickness too; its sides stay, each side of the
    # rim by its own depth (a skirt closes the step between them)
    top = renderer.engine.snow_surface(fine_tables, params).meshes[1]
    rim = top.positions[:, 1] > 1.099
    upper = rim & (top.normals_for_snow[:, 1] > 0.99)
    assert upper.sum() >= 4 and (rim & ~upper).sum() >= 8
    np.testing.assert_allclose(np.linalg.norm(snow[1].offset[upper], axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(snow[1].offset[rim & ~upper], 0.0, atol=1e-6)
    skirts = top.skirts.astype(np.int64)
    assert np.all(rim[skirts], axis=1).sum() >= 8  # along the rim, between its sides' copies


def test_displacement_is_along_the_normal_and_proportional_to_snow(renderer):
    ball = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    ball.apply_translation((0, 1.5, 0))
    ground = trimesh.creation.box((8, 0.1, 8))
    scene = Scene([Mesh(ball.vertices, ball.faces, normals=ball.vertex_normals),
                   Mesh(*_flat(ground))])
    vs = renderer.engine.vertex_snow(scene, SnowParams(thickness=THICK))[0]
    n = scene.meshes[0].normals
    np.testing.assert_allclose(vs.offset, vs.snow[:, None] * n, atol=1e-5)
    assert vs.snow.max() > 0.9 and np.all(vs.snow[n[:, 1] < 0] == 0.0)
    # snow = exposure * inclination at the vertices too
    np.testing.assert_allclose(vs.snow, np.clip(vs.exposure * vs.inclination, 0, 1), atol=1e-6)


def test_vertex_snow_matches_the_fragment_snow(renderer):
    """The CPU pre-processing and the fragment shader agree on open slopes."""
    scene = subdivide(slope_scene(30.0), 0.5)
    params = SnowParams(thickness=0.0, slope_bias="normal")
    renderer.resize((200, 150))
    f = renderer.render(scene, Camera.orbit(scene, elevation=60, aspect=200 / 150), params)
    vs = renderer.engine.vertex_snow(scene, params)[1]
    board = scene.meshes[1]
    up = board.normals[:, 1] > 0.8
    assert np.median(vs.snow[up]) > 0.8
    seen = f.mask & (f.normal[..., 1] > 0.8) & (f.position[..., 1] > 0.5)
    assert abs(np.median(f.snow[seen]) - np.median(vs.snow[up])) < 0.05


def test_methods_agree_where_nothing_is_sheltered(renderer, fine_tables):
    renderer.resize((160, 120))
    cam = Camera.orbit(fine_tables, elevation=35, aspect=160 / 120)
    one = renderer.render(fine_tables, cam, SnowParams(thickness=THICK, displacement="method1"))
    two = renderer.render(fine_tables, cam, SnowParams(thickness=THICK, displacement="method2"))
    cheb = np.abs(one.position[..., [0, 2]]).max(axis=-1)
    open_ground = one.mask & two.mask & (np.nan_to_num(cheb, nan=0) > 2.0)
    assert open_ground.sum() > 3000
    assert np.abs(one.color[open_ground] - two.color[open_ground]).mean() < 0.01


def test_method2_shows_as_much_snow_as_method1_at_occlusion_rims(renderer, fine_tables):
    """§3.3's C = f_p C_s + (1 - f_p) C_n holds for method 2 too: its layer is the snow,
    blended with alpha f_p, so where f_inc > 1 at a rim (0 < f_e < 1) it shows f_p and not
    f_e. With a layer too thin to move anything, the two methods give the same picture, in
    the float image and in the 8-bit one (which clamps each layer before blending)."""
    renderer.resize((160, 120))
    cam = Camera.orbit(fine_tables, elevation=35, azimuth=20, aspect=160 / 120)
    thin = 1e-4  # world units: nothing moves by a pixel
    one = renderer.render(fine_tables, cam, SnowParams(thickness=thin, displacement="method1", shading="forward"))
    two = renderer.render(fine_tables, cam, SnowParams(thickness=thin, displacement="method2"))
    rim = one.mask & (one.exposure > 0.2) & (one.exposure < 0.8) & (one.inclination > 1.1) & (one.snow < 0.99)
    assert rim.sum() > 30
    diff = np.abs(one.color - two.color).max(axis=-1)
    assert diff[rim].max() < 0.02, diff[rim].max()  # (it was 0.07 on average: f_e C_s, not f_p C_s)
    assert np.mean(diff[one.mask] > 0.02) < 0.002  # a pixel or two where the layer z-fights
    for params, frame in ((SnowParams(thickness=thin, displacement="method2"), two),
                          (SnowParams(thickness=thin, displacement="method2", inclination_noise=1.0), None)):
        frame = frame or renderer.render(fine_tables, cam, params)
        levels = np.abs(renderer.image(fine_tables, cam, params).astype(int) - frame.image().astype(int)).max(axis=-1)
        # (a rim pixel whose layer is partly snowy and glitters past 1 is clamped before the
        # blend; the centred noise leaves more of them partly snowy than the paper's did)
        assert np.mean(levels > 2) < 0.0025 and levels.max() <= 24, (np.mean(levels > 2), levels.max())


def test_method2_floats_snow_over_sheltered_ground_and_method1_does_not(renderer, fine_tables):
    """§4.1.2's artefact: method 2's layer is raised by f_inc alone, so at a sheltered
    edge it hangs over ground that has no snow. Method 1 never shows snow where the
    visible surface has f_e = 0."""
    renderer.resize((200, 150))
    cam = Camera((2.6, 0.9, 1.6), (0.4, 0.1, 0.2), fov=50.0, near=0.05, far=30.0)
    one = renderer.render(fine_tables, cam, SnowParams(thickness=0.3, displacement="method1"))
    two = renderer.render(fine_tables, cam, SnowParams(thickness=0.3, displacement="method2"))

    def sheltered_ground(f):
        return f.mask & (f.exposure == 0.0) & (np.abs(f.position[..., 1]) < 1e-3) & (f.normal[..., 1] > 0.99)

    def snowy(f):  # the ground is green (blue channel < 0.1); snow is white
        return f.color[..., 2] > 0.3

    s1, s2 = sheltered_ground(one), sheltered_ground(two)
    assert s1.sum() > 500 and s2.sum() > 500
    assert not np.any(snowy(one) & s1)
    assert np.sum(snowy(two) & s2) > 100


def test_thickness_aov(renderer, fine_tables):
    renderer.resize((160, 120))
    f = renderer.render(fine_tables, Camera.orbit(fine_tables, elevation=50, aspect=160 / 120),
                        SnowParams(thickness=THICK))
    # the lifted top (the skirt that closes its step to the sides lies below it)
    top = f.mask & (f.position[..., 1] > 1.1 + THICK - 1e-5) & (f.normal[..., 1] > 0.999)
    assert top.sum() > 50
    np.testing.assert_allclose(f.thickness[top], THICK, atol=1e-4)
    assert np.all(f.thickness[~f.mask] == 0.0) and f.thickness.max() <= THICK + 1e-5


def test_vertex_snow_is_cached_with_the_occlusion_map(renderer, fine_tables):
    renderer.engine.vertex_snow(fine_tables, SnowParams())
    n = renderer.stats["vertex_snow"]
    renderer.engine.vertex_snow(fine_tables, SnowParams(thickness=1.0, diffuse_distortion=1.0))
    assert renderer.stats["vertex_snow"] == n
    renderer.engine.vertex_snow(fine_tables, SnowParams(seed=9))
    assert renderer.stats["vertex_snow"] == n + 1


def _flat(tm):
    tm = tm.copy()
    tm.unmerge_vertices()
    return tm.vertices, tm.faces


SCENES = SHARED_SCENES


def two_bunnies_on_a_ground():
    """The peer's test: a ground plane and two 16k-triangle objects (Blender Real Snow puts
    snow under them; we must not)."""
    from snowcover import load

    bunny = load(SCENES / "bunny_stanford_16k.ply").meshes[0]
    lo, hi = bunny.bounds
    ground = trimesh.creation.box((0.5, 0.005, 0.3))
    ground.apply_translation((0.03, lo[1] + 0.004 - 0.0025, 0.0))
    g = subdivide(Scene([Mesh(*_flat(ground))]), 0.004).meshes[0]
    other = Mesh(bunny.positions + np.float32([0.16, 0, 0]), bunny.faces, bunny.normals)
    return Scene([bunny, other, g])


@pytest.mark.skipif(not SCENES.is_dir(), reason="../shared/scenes is not there")
@pytest.mark.parametrize("method", ["method1", "method2"])
def test_bunnies_render_with_either_method_without_nan(renderer, method):
    scene = two_bunnies_on_a_ground()
    renderer.resize((160, 120))
    f = renderer.render(scene, Camera.orbit(scene, aspect=160 / 120), SnowParams(displacement=method))
    for a in (f.color, f.snow, f.exposure, f.inclination, f.thickness):
        assert np.all(np.isfinite(a))
    assert f.snow.max() > 0.9


@pytest.mark.skipif(not SCENES.is_dir(), reason="../shared/scenes is not there")
@pytest.mark.parametrize("source", ["readback", "gpu"])
def test_no_snow_where_the_sky_is_hidden_under_the_bunnies(renderer, source):
    scene = two_bunnies_on_a_ground()
    params = SnowParams(vertex_snow=source)
    snow = renderer.engine.vertex_snow(scene, params)
    sky = renderer.engine.sky_map(scene, params).data()
    ground, vs = renderer.engine.snow_surface(scene, params).meshes[2], snow[2]  # (what the snow is per vertex of)
    top = ground.positions[:, 1] > ground.positions[:, 1].max() - 1e-6
    # ground vertices whose sky view, all ring samples included, is blocked by a bunny
    from snowcover.snow.skydata import sky_coordinates
    from snowcover.snow.vertex import exposure_share

    ring = renderer.engine.surface_inputs(scene, params).ring
    radius = derive.ring_radius(params, renderer.engine.sky_map(scene, params).view)
    share = exposure_share(sky, sky_coordinates(sky, ground.positions), ground.normals, ring, params, radius)
    hidden = top & (share == 0.0)
    if source == "gpu":  # the GPU's float rounding may flip a comparison on the rim
        hidden &= ~_near_open(ground.positions, top & ~hidden, radius)
    assert hidden.sum() > 100
    assert np.all(vs.snow[hidden] == 0.0) and np.all(vs.offset[hidden] == 0.0)
    assert np.mean(vs.snow[top & (share == 1.0)] > 0.9) > 0.99


def _near_open(positions, open_, distance):
    """Vertices within ``distance`` (horizontally) of an ``open_`` vertex."""
    from scipy.spatial import cKDTree

    tree = cKDTree(positions[open_][:, [0, 2]])
    d, _ = tree.query(positions[:, [0, 2]], k=1)
    return d < distance


@pytest.mark.parametrize("lookups", [1, 2])
def test_gpu_and_readback_vertex_snow_agree(renderer, lookups):
    scene = subdivide(table_scene(), 0.2)
    # a control map that is bare in its north-west quarter (row 0 = world -z, column 0 = -x)
    control = np.ones((32, 32), np.float32)
    control[:16, :16] = 0.0
    for ctl in (None, control):
        gpu = renderer.engine.vertex_snow(scene, SnowParams(vertex_snow="gpu", noise_lookups=lookups), ctl)
        cpu = renderer.engine.vertex_snow(scene, SnowParams(vertex_snow="readback", noise_lookups=lookups), ctl)
        for a, b in zip(gpu, cpu):
            for name in ("exposure", "inclination", "snow"):
                diff = np.abs(getattr(a, name) - getattr(b, name))
                assert np.mean(diff < 5e-3) > 0.995, name
    ground = scene.meshes[-1] if scene.meshes[-1].name == "ground" else max(scene.meshes, key=lambda m: np.ptp(m.positions[:, 0]))
    i = scene.meshes.index(ground)
    x, z = ground.positions[:, 0], ground.positions[:, 2]
    lo, hi = ground.bounds
    north_west = (x < lo[0] + 0.4 * (hi[0] - lo[0])) & (z < lo[2] + 0.4 * (hi[2] - lo[2]))
    south_east = (x > lo[0] + 0.6 * (hi[0] - lo[0])) & (z > lo[2] + 0.6 * (hi[2] - lo[2]))
    assert north_west.sum() > 10 and south_east.sum() > 10
    assert np.all(cpu[i].exposure[north_west] == 0.0) and cpu[i].exposure[south_east].mean() > 0.9


def test_per_vertex_snow_follows_every_parameter_it_depends_on(renderer):
    """The cached per-vertex snow is made again when a parameter it uses changes, and each
    bias or noise moves f_e the way it should: without it, less of a 50° slope is open."""
    scene = subdivide(slope_scene(50), 0.25)
    board = [m.name for m in scene.meshes].index("board")
    up = np.array([0.0, np.cos(np.radians(50)), np.sin(np.radians(50))])
    # the board's thin sides, where a kink lies within the ring radius: the biases act there
    side = np.abs(scene.meshes[board].normals @ up) < 0.5
    assert side.sum() > 100
    for vertex_snow in ("gpu", "readback"):
        # (the paper's noise only adds; the centred one is held by test_shelter.py)
        base = SnowParams(vertex_snow=vertex_snow, map_size=512, exposure_noise_shape="paper")
        exposure = lambda p: np.concatenate([v.exposure for v in renderer.engine.vertex_snow(scene, p)])
        sides = lambda p: renderer.engine.vertex_snow(scene, p)[board].exposure[side]
        first, first_sides = exposure(base), sides(base)
        for change in (dict(exposure_noise=0.0), dict(depth_bias=0.0), dict(curvature_bias=0.0)):
            again = exposure(base.replace(**change))
            assert np.all(again <= first + 1e-6), (vertex_snow, change)
            assert sides(base.replace(**change)).mean() < first_sides.mean() - 0.005, (vertex_snow, change)


def test_method2_layer_rises_by_f_inc_so_walls_do_not_swell(renderer):
    """§4.1.2: the layer is displaced by f_inc alone. A box's walls (f_inc = 0) stay where
    they are, so beside the box, seen level from the side, nothing new appears; its top's
    layer does rise above it."""
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    box.unmerge_vertices()  # a vertex per face corner: flat faces, hard edges
    scene = Scene([Mesh(np.asarray(box.vertices) + (0.0, 1.0, 0.0), np.asarray(box.faces), name="box")])
    renderer.resize((160, 120))
    cam = Camera(eye=(0.0, 1.0, 6.0), target=(0.0, 1.0, 0.0), fov=30.0, near=0.1, far=30.0)
    thick = 0.3
    bare = renderer.render(scene, cam, SnowParams(displacement="off", map_size=512))
    two = renderer.render(scene, cam, SnowParams(displacement="method2", thickness=thick, map_size=512))
    changed = np.abs(two.color - bare.color).max(axis=-1) > 1e-3
    rows = np.nonzero(bare.mask.any(axis=1))[0]
    top_row, bottom_row = rows.min(), rows.max()
    beside = ~bare.mask
    beside[: top_row + 1] = False  # above the box's top edge the risen layer may show
    assert changed[: top_row].any()  # it does: the top's layer stands above the box
    assert not changed[beside].any(), np.argwhere(changed & beside)[:5]
