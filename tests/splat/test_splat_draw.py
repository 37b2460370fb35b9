"""The splat pass: a Gaussian's footprint as EWA splatting projects it, the median surface
(where the accumulated opacity reaches 1/2), view-dependent colour, the core-GL way beside
the fetching one, and the snowy picture against the clean twin."""

from __future__ import annotations

import numpy as np
import pytest

from snowcover.camera import Camera
from snowcover.params import SnowParams
from snowcover.splat.gaussians import SH_C0, Gaussians, SplatScene
from snowcover.srgb import linear_to_srgb

pytestmark = pytest.mark.gl
BLACK = SnowParams(background=(0.0, 0.0, 0.0))
SIZE = (128, 96)


@pytest.fixture(scope="module")
def r():
    from snowcover.renderer import Renderer

    with Renderer(SIZE) as renderer:
        yield renderer


def white(means, scales, opacity=1.0, rotations=None, sh=None):
    n = len(means)
    rot = np.tile([1.0, 0, 0, 0], (n, 1)) if rotations is None else rotations
    dc = np.full((n, 1, 3), 0.5 / SH_C0) if sh is None else sh
    return SplatScene(Gaussians(np.asarray(means, float), np.asarray(scales, float), rot, np.full(n, opacity), dc))


def looking_down_z(distance, fov=40.0):
    return Camera((0.0, 0.0, distance), (0.0, 0.0, 0.0), fov, up=(0.0, 1.0, 0.0), near=0.01, far=100.0)


def alpha(frame):
    """What each pixel took of a white splat over black: its accumulated opacity."""
    return linear_to_srgb(frame.color[..., 0])


def test_a_gaussians_footprint_is_its_projected_sigma(r):
    sigma, d, fov = 0.05, 4.0, 40.0
    scene = white([[0, 0, 0]], [[sigma, 3 * sigma, 1e-3]])  # 3x longer along y
    frame = r.render(scene, looking_down_z(d, fov), BLACK, snow=False)
    a = alpha(frame)
    h, w = a.shape
    focal = (h / 2) / np.tan(np.radians(fov) / 2)
    expect = np.hypot(focal * sigma / d, np.sqrt(0.3))  # plus the low-pass, pixels
    row, col = a[h // 2 - 1: h // 2 + 1].mean(axis=0), a[:, w // 2 - 1: w // 2 + 1].mean(axis=1)
    x = np.arange(w) + 0.5 - w / 2
    y = np.arange(h) + 0.5 - h / 2
    fit = lambda v, t: np.sqrt(np.sum(v * t * t) / np.sum(v))  # noqa: E731 (the profile's sigma)
    assert fit(row, x) == pytest.approx(expect, rel=0.1)
    assert fit(col, y) == pytest.approx(np.hypot(focal * 3 * sigma / d, np.sqrt(0.3)), rel=0.1)
    # the brightest pixel's centre is half a pixel off the mean both ways; the peak is capped at 0.99
    sx, sy = expect, np.hypot(focal * 3 * sigma / d, np.sqrt(0.3))
    assert a.max() == pytest.approx(0.99 * np.exp(-0.5 * (0.25 / sx ** 2 + 0.25 / sy ** 2)), abs=0.01)


def planes(front_opacity):
    """Two square sheets of flat Gaussians facing +z: in front at z = 1, behind at z = 0."""
    xs = np.linspace(-1.5, 1.5, 31)
    grid = np.array([(x, y) for x in xs for y in xs])
    means = np.concatenate([np.c_[grid, np.ones(len(grid))], np.c_[grid, np.zeros(len(grid))]])
    scales = np.tile([0.08, 0.08, 0.002], (len(means), 1))
    op = np.r_[np.full(len(grid), front_opacity), np.full(len(grid), 0.95)]
    g = Gaussians(means, scales, np.tile([1.0, 0, 0, 0], (len(means), 1)), op, np.full((len(means), 1, 3), 0.0))
    return SplatScene(g)


@pytest.mark.parametrize("front, depth", [(0.08, 5.0), (0.8, 4.0)])
def test_the_surface_seen_is_where_the_opacity_reaches_a_half(r, front, depth):
    """A faint sheet in front (its overlapping Gaussians reach about 1/3) lets the one behind
    be the surface; an opaque one is it."""
    frame = r.render(planes(front), looking_down_z(5.0), SnowParams(), snow=False)
    c = frame.mask[30:66, 40:88]
    assert c.all()
    np.testing.assert_allclose(np.median(frame.depth[30:66, 40:88]), depth, atol=0.02)
    np.testing.assert_allclose(np.median(frame.position[30:66, 40:88, 2]), 5.0 - depth, atol=0.02)
    n = frame.normal[30:66, 40:88].reshape(-1, 3)
    assert np.median(n[:, 2]) > 0.99  # the thin axis, turned to the camera


def test_the_core_gl_way_blends_the_same_picture(r, monkeypatch):
    from snowcover.passes import splat as splat_pass

    scene = planes(0.8)
    fetched = r.render(scene, looking_down_z(5.0), SnowParams(), snow=False)
    monkeypatch.setattr(splat_pass, "has_fetch", lambda ctx: False)  # (draw.py and sky.py ask it)
    blended = r.render(scene, looking_down_z(5.0), SnowParams(), snow=False)
    assert np.abs(blended.color - fetched.color).max() < 2e-3  # the same "under" sums, by blending
    assert np.array_equal(blended.mask, fetched.mask)
    # the opacity-weighted mean depth lies between the sheets, nearer the opaque front one
    d = np.median(blended.depth[30:66, 40:88])
    assert 4.0 < d < 4.4


def test_view_dependent_colour_follows_the_first_band(r):
    """A degree-1 coefficient on the y basis (-0.4886 y): brighter seen from +y than -y."""
    sh = np.zeros((1, 4, 3))
    sh[0, 0] = 0.0  # grey 0.5
    sh[0, 1] = 0.5  # the -y basis function's coefficient
    scene = white([[0, 0, 0]], [[0.3, 0.3, 0.3]], sh=sh)
    above = Camera((0, 4, 0.001), (0, 0, 0), 30.0, near=0.01, far=100.0)
    below = Camera((0, -4, 0.001), (0, 0, 0), 30.0, near=0.01, far=100.0)
    c = [linear_to_srgb(r.render(scene, cam, BLACK, snow=False).color[48, 64]) / 0.99 for cam in (above, below)]
    # from above the view runs along -y: 0.5 + 0.4886 x 0.5; from below 0.5 - 0.4886 x 0.5
    np.testing.assert_allclose(c[0], 0.5 + 0.48860251 * 0.5, atol=0.02)
    np.testing.assert_allclose(c[1], 0.5 - 0.48860251 * 0.5, atol=0.02)


def test_nothing_behind_the_camera_is_drawn(r):
    scene = white([[0, 0, 6.0], [0, 0, 0]], [[0.5, 0.5, 0.5], [0.05, 0.05, 0.05]])
    frame = r.render(scene, looking_down_z(5.0), BLACK, snow=False)
    assert alpha(frame)[:20].max() < 0.01  # the big one behind the eye leaves no trace
    assert alpha(frame).max() > 0.5


def test_snowy_and_clean_pictures_and_the_same_seed(r):
    from snowcover.demo.shapes import table_scene
    from snowcover.splat import splat_from_scene

    splat = splat_from_scene(table_scene(), 0.15, seed=2)
    cam = Camera.orbit(splat, 30.0, 40.0)
    clean = r.render(splat, cam, SnowParams(), snow=False)
    snowy = r.render(splat, cam, SnowParams(seed=3))
    again = r.render(splat, cam, SnowParams(seed=3))
    assert not clean.snow.any() and snowy.snow[snowy.mask].mean() > 0.5
    assert np.array_equal(snowy.color, again.color)
    assert np.array_equal(r.image(splat, cam, SnowParams(seed=3)), snowy.image())  # the picture alone, the same
    # snow whitens the open ground: the snowy picture is brighter where it says snow
    where = snowy.mask & clean.mask & (snowy.snow > 0.8)
    assert snowy.color[where].mean() > clean.color[where].mean() + 0.2
    assert str(r.gl_error()) == "GL_NO_ERROR"


def test_floaters_in_front_hide_no_snow_from_the_mask(r):
    """Faint floaters between the camera and the open ground: the picture's coverage there
    stays the ground's (the snow's terms are weighed over the surfaces' Gaussians)."""
    from snowcover.demo.shapes import table_scene
    from snowcover.splat import splat_from_scene

    splat = splat_from_scene(table_scene(), 0.12, seed=2, floaters=0.08)
    f = r.render(splat, Camera.orbit(splat, 30.0, 50.0), SnowParams())
    x, z = f.position[..., 0], f.position[..., 2]
    open_ = f.mask & ((np.abs(x) > 1.6) | (np.abs(z) > 1.6)) & (f.position[..., 1] < 0.3)
    assert open_.sum() > 1000
    assert np.mean(f.snow[open_] >= 0.5) > 0.99


def test_a_turned_gaussian_turns_its_footprint(r):
    """The quaternion's rotation reaches the footprint: the long axis turned 90 degrees
    about the view's axis lies along x instead of y."""
    sigma, d = 0.05, 4.0
    q = np.array([[np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]])  # 90 degrees about z
    scene = white([[0, 0, 0]], [[sigma, 3 * sigma, 1e-3]], rotations=q)
    a = alpha(r.render(scene, looking_down_z(d), BLACK, snow=False))
    h, w = a.shape
    row, col = a[h // 2 - 1: h // 2 + 1].mean(axis=0), a[:, w // 2 - 1: w // 2 + 1].mean(axis=1)
    x, y = np.arange(w) + 0.5 - w / 2, np.arange(h) + 0.5 - h / 2
    fit = lambda v, t: np.sqrt(np.sum(v * t * t) / np.sum(v))  # noqa: E731
    assert fit(row, x) > 2.5 * fit(col, y)  # now long along x


@pytest.mark.parametrize("degree, k, direction, basis", [
    (2, 4, (1, 1, 0), 1.09254843 * 0.5),             # x y
    (3, 10, (1, 1, 1), 2.89061144 / 3 ** 1.5),       # x y z
])
def test_higher_bands_follow_the_view(r, degree, k, direction, basis):
    """One coefficient of a higher band, seen along ``direction`` (from the eye to the
    Gaussian): its basis function's value there adds to the colour."""
    sh = np.zeros((1, (degree + 1) ** 2, 3))
    sh[0, k] = 0.3
    scene = white([[0, 0, 0]], [[0.3, 0.3, 0.3]], sh=sh)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    eye = -4.0 * d  # the view runs along +d
    up = (0.0, 0.0, 1.0) if abs(d[2]) < 0.9 else (0.0, 1.0, 0.0)
    cam = Camera(tuple(eye), (0.0, 0.0, 0.0), 30.0, up=up, near=0.01, far=100.0)
    c = linear_to_srgb(r.render(scene, cam, BLACK, snow=False).color[48, 64]) / 0.99
    np.testing.assert_allclose(c, 0.5 + basis * 0.3, atol=0.02)
