"""Properties of the rendered snow on scenes where a wrong answer fails: the paper's §3-§4.1
on the surface itself (helpers.paper_surface: its fixed ring, its f_inc, no displacement).
(The faster paths to the same picture: test_render_paths.py.)"""

import math

import numpy as np
import pytest

from helpers import paper_surface as P, render
from snowcover import Camera, Mesh, Scene, SnowParams, demo_scene
from snowcover.snow import derive
from snowcover.demo import TABLE_HALF_SIZE_M, TABLE_UNDERSIDE_M, slope_scene
from snowcover.snow.noise import noise_volume, octave_noise, scalar_noise


def ground_from_below(renderer, scene, params):
    """The ground seen from underneath: every ground point shows, the table hidden behind."""
    f = render(renderer, scene, params, size=(200, 200), elevation=-89.5, azimuth=0.0, fov=50)
    ground = f.mask & (np.abs(f.position[..., 1]) < 1e-3)
    xz = np.abs(f.position[..., [0, 2]])
    return f, ground, np.max(np.nan_to_num(xz, nan=np.inf), axis=-1)


@pytest.mark.parametrize("shading", ["deferred", "forward"])
def test_open_flat_ground_is_fully_exposed(renderer, tables, shading):
    for params in (P(shading=shading), P(shading=shading, packed_ring=True),
                   P(shading=shading, slope_bias="normal")):
        f, ground, cheb = ground_from_below(renderer, tables, params)
        radius = derive.ring_radius(params, renderer.engine.sky_map(tables, params).view)
        far = ground & (cheb > TABLE_HALF_SIZE_M + radius + 0.1)
        assert far.sum() > 5000
        assert np.all(f.exposure[far] == 1.0), params


@pytest.mark.parametrize("shading", ["deferred", "forward"])
@pytest.mark.parametrize("ring_radius,map_size", [(0.15, 2048), (0.35, 2048), (0.35, 1024)])
def test_ground_under_table_is_bare_but_for_a_rim_as_wide_as_the_ring(renderer, tables, ring_radius,
                                                                      map_size, shading):
    params = P(ring_radius=ring_radius, map_size=map_size, shading=shading)
    f, ground, cheb = ground_from_below(renderer, tables, params)
    margin = 0.06  # map texels and pixel footprint, metres
    inner = ground & (cheb < TABLE_HALF_SIZE_M - ring_radius - margin)
    assert inner.sum() > 200
    assert np.all(f.exposure[inner] == 0.0)
    assert np.all(f.snow[inner] == 0.0)
    rim = ground & (cheb > TABLE_HALF_SIZE_M - ring_radius + margin) & (cheb < TABLE_HALF_SIZE_M - margin)
    assert rim.sum() > 50
    assert np.mean(f.exposure[rim] > 0.0) > 0.9  # the ring reaches out from under the table
    # the innermost snow under the table is about one ring radius in from the edge
    exposed_under = ground & (cheb < TABLE_HALF_SIZE_M) & (f.exposure > 0)
    depth_in = TABLE_HALF_SIZE_M - cheb[exposed_under].min()
    assert abs(depth_in - ring_radius) < 0.1


def test_table_top_is_exposed_and_snowed(renderer, tables):
    f = render(renderer, tables, elevation=60)
    top = f.mask & (np.abs(f.position[..., 1] - (TABLE_UNDERSIDE_M + 0.1)) < 1e-3)
    assert top.sum() > 100
    assert np.median(f.snow[top]) > 0.95


@pytest.mark.parametrize("shading", ["deferred", "forward"])
@pytest.mark.parametrize("angle", [0.0, 30.0, 60.0, 80.0])
def test_inclination_follows_cos_theta_plus_noise(renderer, angle, shading):
    scene = slope_scene(angle)
    f = render(renderer, scene, P(shading=shading), elevation=70, size=(200, 150))
    a = math.radians(angle)
    top_normal = np.array([0.0, math.cos(a), math.sin(a)])
    on_top = f.mask & (f.normal @ top_normal > 0.999) & (f.position[..., 1] > 0.5)
    assert on_top.sum() > 200
    inc = f.inclination[on_top]
    noise = P().inclination_noise
    assert inc.min() >= math.cos(a) - 1e-3
    assert inc.max() <= math.cos(a) + noise + 1e-3
    assert inc.max() - inc.min() > 0.05  # the noise is there


def test_faces_looking_down_get_no_snow(renderer):
    box = Scene([Mesh(*_box_arrays((0, 2, 0), 1.0))])
    f = render(renderer, box, elevation=-60)
    down = f.mask & (f.normal[..., 1] < -0.99)
    assert down.sum() > 500
    assert np.all(f.inclination[down] == 0.0) and np.all(f.snow[down] == 0.0)


@pytest.mark.parametrize("shading", ["deferred", "forward"])
def test_snow_is_exposure_times_inclination(renderer, shading):
    f = render(renderer, demo_scene(), P(shading=shading))
    expected = np.clip(f.exposure * f.inclination, 0.0, 1.0)
    np.testing.assert_allclose(f.snow, expected, atol=1e-6)
    assert f.snow.max() > 0.9 and f.snow[f.mask].min() == 0.0
    assert not np.isnan(f.snow).any() and not np.isnan(f.color).any()


def test_same_seed_same_pixels_other_seed_differs(renderer):
    scene = demo_scene()
    a = render(renderer, scene, P(seed=7)).image()
    b = render(renderer, scene, P(seed=7)).image()
    c = render(renderer, scene, P(seed=8)).image()
    assert np.array_equal(a, b)
    assert np.mean(a != c) > 0.05


def test_gpu_noise_matches_the_cpu_mirror(renderer, tables):
    tile = 3.0
    params = P(noise_tile=tile, seed=3)
    f = render(renderer, tables, params, elevation=80)
    ground = f.mask & (np.abs(f.position[..., 1]) < 1e-3) & (f.normal[..., 1] > 0.999)
    p = f.position[ground].astype(np.float64) / tile
    cpu = 1.0 + params.inclination_noise * scalar_noise(octave_noise(noise_volume(3, params.noise_size), p, 3))
    err = np.abs(f.inclination[ground] - cpu)
    assert ground.sum() > 1000
    assert np.percentile(err, 99) < 0.01


def test_control_map_presses_snow_away(renderer, tables):
    control = np.ones((64, 64), np.float32)
    control[:32] = 0.0  # top rows = north = world -z
    f0, ground, _ = ground_from_below(renderer, tables, P())
    f1 = renderer.render(tables, Camera.orbit(tables, aspect=1.0, elevation=-89.5, azimuth=0.0, fov=50),
                         P(), control=control)
    z = f1.position[..., 2]
    north = ground & (z < -0.3)
    south = ground & (z > 0.3)
    assert np.all(f1.exposure[north] == 0.0)
    np.testing.assert_array_equal(f1.exposure[south], f0.exposure[south])


def test_tilted_snow_reaches_under_one_side_of_the_table(renderer, tables):
    params = P(direction=(1.0, -1.0, 0.0))  # 45 degrees, blowing towards +x
    f, ground, cheb = ground_from_below(renderer, tables, params)
    x = f.position[..., 0]
    under = ground & (np.abs(f.position[..., 2]) < 0.6)
    windward = under & (x > -0.9) & (x < -0.3)
    lee = under & (x > 0.3) & (x < 0.9)
    assert np.mean(f.exposure[windward]) > 0.9
    assert np.all(f.exposure[lee] == 0.0)


def test_texture_colour_shows_where_there_is_no_snow(renderer):
    # a vertical wall (no snow: f_inc = 0) with a red texture on a white-coloured mesh
    tex = np.zeros((8, 8, 4), np.uint8)
    tex[..., 0], tex[..., 3] = 255, 255
    pos = np.array([[-1, 0, 0], [1, 0, 0], [1, 2, 0], [-1, 2, 0]], np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    wall = Mesh(pos, [[0, 1, 2], [0, 2, 3]], normals=np.tile([0, 0, 1], (4, 1)), uvs=uv, texture=tex)
    f = render(renderer, Scene([wall]), azimuth=0.0, elevation=0.0)
    c = f.color[f.mask]
    assert f.mask.sum() > 1000 and np.all(f.snow[f.mask] == 0.0)
    assert np.all(c[:, 0] > 4 * c[:, 1]) and np.all(c[:, 0] > 4 * c[:, 2])


def test_top_image_row_comes_first(renderer, tables):
    f = render(renderer, tables, elevation=5.0, distance=4.0)
    assert not f.mask[0].any()          # sky above
    assert f.mask[-1].mean() > 0.9      # ground below


def test_occlusion_map_is_cached_until_its_inputs_change(renderer):
    scene = slope_scene(20.0)
    render(renderer, scene)
    before = renderer.stats["sky"]
    render(renderer, scene, P(diffuse_distortion=1.0, seed=5))
    render(renderer, scene, P(exposure_noise=0.1), azimuth=90)
    assert renderer.stats["sky"] == before
    render(renderer, scene, P(direction=(0.2, -1.0, 0.0)))
    assert renderer.stats["sky"] == before + 1
    render(renderer, scene, P(direction=(0.2, -1.0, 0.0), map_size=512))
    assert renderer.stats["sky"] == before + 2


def _box_arrays(center, half):
    import trimesh

    b = trimesh.creation.box((2 * half,) * 3)
    b.apply_translation(center)
    b = b.copy()
    b.unmerge_vertices()  # flat normals per face
    return b.vertices, b.faces


def test_one_noise_lookup_drives_exposure_and_inclination_alike(renderer, tables):
    """The paper's one noise vector (noise_lookups = 1): f_e = share + 0.5 n and
    f_inc = 1 + 0.4 n on flat ground carry the same n, so the share recovered from them is
    a whole number of ninths; with a second lookup it is not. f_inc is the same either way."""
    def fitted_share(lookups):
        f = render(renderer, tables, P(noise_lookups=lookups, seed=5, exposure_noise_shape="paper"),
                   elevation=-89.5, azimuth=0.0, fov=50, size=(200, 200))
        rim = f.mask & (np.abs(f.position[..., 1]) < 1e-3) & (f.exposure > 0) & (f.exposure < 0.99)
        assert rim.sum() > 50
        n = (f.inclination[rim] - 1.0) / P().inclination_noise
        k = (f.exposure[rim] - P().exposure_noise * n) * 9
        return f, np.mean(np.abs(k - np.round(k)) < 0.02)

    one, whole_one = fitted_share(1)
    two, whole_two = fitted_share(2)
    np.testing.assert_array_equal(one.inclination, two.inclination)
    assert whole_one > 0.95 and whole_two < 0.5, (whole_one, whole_two)


@pytest.mark.gl
def test_the_automatic_ring_radius_needs_only_the_scene(tables):
    from snowcover import Renderer
    from snowcover.errors import ParamError
    from snowcover.params import AUTO_RING_RADIUS_FRACTION

    fresh = Renderer((32, 24))
    try:
        # resolved without a GPU, from the scene's bounds: the map the renderer makes agrees
        r = derive.ring_radius(SnowParams(), derive.sky_view(tables, SnowParams()))
        # the docs' 1.2 % of the map's extent (docs/how-it-works.md): the 10 m ground plus the map's small margin
        assert 0.012 * 10.0 <= r <= 0.012 * 10.0 * 1.06
        assert r == pytest.approx(AUTO_RING_RADIUS_FRACTION * max(fresh.engine.sky_map(tables, SnowParams()).view.extent))
        assert derive.ring_radius(SnowParams(ring_radius=0.3), derive.sky_view(tables, SnowParams())) == 0.3
        with pytest.raises(ParamError, match="out of range"):
            derive.check_image_size((0, 24))
    finally:
        fresh.release()


@pytest.mark.parametrize("shading", ["deferred", "forward"])
def test_each_shading_parameter_reaches_the_picture_as_it_should(renderer, tables, shading):
    """Every fragment-stage parameter moves the picture the way its definition says."""
    base = P(shading=shading, map_size=512)
    slope = slope_scene(40)
    look = dict(elevation=70, size=(200, 150))

    # inclination_noise: 0 leaves exactly cos θ (§3.1); 1 spreads f_inc past the default 0.4
    f = render(renderer, slope, base.replace(inclination_noise=0.0), **look)
    up = f.mask & (f.inclination > 0)
    np.testing.assert_allclose(f.inclination[up], f.normal[up] @ np.array([0.0, 1.0, 0.0]), atol=1e-4)
    wide = render(renderer, slope, base.replace(inclination_noise=1.0), **look)
    flat = wide.mask & (wide.normal[..., 1] > 0.999)
    assert np.ptp(wide.inclination[flat]) > np.ptp(render(renderer, slope, base, **look).inclination[flat]) * 2

    # noise_octaves: the octaves' sum, scaled back to [0, 1], spreads less than one octave
    # (the octaves are independent, so their variances add with weights 1/4, 1/16, ...)
    def spread_of_noise(params):
        g = render(renderer, slope, params, **look)
        return np.std(g.inclination[g.mask & (g.normal[..., 1] > 0.999)])
    assert spread_of_noise(base) < 0.9 * spread_of_noise(base.replace(noise_octaves=1))

    # snow_specular: the glitter only ever adds light, and shows towards where the sun's
    # reflection goes (azimuth 132°, low)
    snowy = lambda g: g.mask & (g.snow > 0.9)
    mirror = dict(elevation=20, azimuth=132, size=(200, 150))
    lit, matte = (render(renderer, tables, base.replace(snow_specular=k), **mirror) for k in (0.35, 0.0))
    s = snowy(lit)
    assert np.all(lit.color[s] >= matte.color[s] - 1e-6) and np.max(lit.color[s] - matte.color[s]) > 0.05
    lit = render(renderer, tables, base, **look)

    # diffuse_distortion: α = 0 gives an undistorted normal, so flat snow is evenly lit
    def spread(alpha):
        g = render(renderer, tables, base.replace(diffuse_distortion=alpha, snow_specular=0.0,
                                                   exposure_gradient=0.0), **look)
        on = snowy(g) & (g.normal[..., 1] > 0.999)
        return g.color[on].std()
    assert spread(0.0) < 1e-3 < spread(0.4)

    # the specular normal takes the second lookup's noise vector with noise_lookups = 2: with
    # f_e's noise off, the two settings differ by the glitter alone
    quiet = base.replace(exposure_noise=0.0)
    one, two = (render(renderer, tables, quiet.replace(noise_lookups=k), **mirror) for k in (1, 2))
    assert np.max(np.abs(one.color - two.color)[snowy(one)]) > 0.02
    one, two = (render(renderer, tables, quiet.replace(noise_lookups=k, snow_specular=0.0), **mirror) for k in (1, 2))
    np.testing.assert_allclose(one.color, two.color, atol=1e-6)

    # exposure_gradient: dE tilts the normal where f_e changes across the screen, so the rim
    # of the shelter under the table shades differently with and without it
    flat_de = render(renderer, tables, base.replace(exposure_gradient=0.0), **look)
    rim = lit.mask & (lit.exposure > 0.1) & (lit.exposure < 0.9)
    assert np.max(np.abs(lit.color - flat_de.color)[rim]) > 0.02
