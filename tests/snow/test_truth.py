"""Truth: the exposure measured with rays to the sky, and the three places it corrects."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from snowcover import Camera, Mesh, Renderer, Scene, SnowParams
from snowcover.cli import main
from snowcover.demo import blocker_scene, slope_scene, table_scene
from snowcover.params import hold_depth
from snowcover.geometry.refine import subdivide
from snowcover.snow.truth import cone_directions, figures, reference_exposure, validate

SIZE = (160, 120)
BELOW = dict(elevation=-89.0, azimuth=0.0, fov=50.0)  # the ground seen from under it


@pytest.fixture(scope="module")
def r():
    renderer = Renderer(SIZE)
    yield renderer
    renderer.release()


# --- the reference itself, on scenes whose exposure is known in closed form ----------------------
def test_the_cone_is_even_and_inside_its_angle():
    d = cone_directions((0, 1, 0), 10.0, 256)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    angles = np.degrees(np.arccos(np.clip(d[:, 1], -1, 1)))
    assert angles.max() <= 10.0 + 1e-9 and abs(np.mean(d[:, 0])) < 0.01 and abs(np.mean(d[:, 2])) < 0.01
    assert len(cone_directions((0, 1, 0), 0.0, 64)) == 1


def test_open_ground_sees_the_whole_sky_and_the_ground_under_a_table_none_of_it():
    scene = table_scene()
    pts = np.array([[4.0, 0.0, 4.0], [-4.0, 0.0, 3.0], [0.0, 0.0, 0.0], [0.5, 0.0, -0.5]])
    ref = reference_exposure(scene, pts, np.tile([0.0, 1.0, 0.0], (4, 1)), (0, -1, 0), 10.0, 64)
    np.testing.assert_array_equal(ref, [1.0, 1.0, 0.0, 0.0])


def test_under_an_edge_the_reference_follows_the_cone():
    """A point right below a roof's edge sees half the cone (the edge splits it evenly);
    one the cone's radius inside sees none, one as far outside all of it."""
    h = 2.0
    scene = blocker_scene(h)
    edge = 1.5  # the roof spans x in [-1.5, 1.5]
    spread = 10.0
    reach = h * math.tan(math.radians(spread))
    pts = np.array([[edge, 0.0, 0.0], [edge - reach * 1.05, 0.0, 0.0], [edge + reach * 1.05, 0.0, 0.0]])
    ref = reference_exposure(scene, pts, np.tile([0.0, 1.0, 0.0], (3, 1)), (0, -1, 0), spread, 512)
    assert ref[0] == pytest.approx(0.5, abs=0.03) and ref[1] == 0.0 and ref[2] == 1.0


def test_a_slope_is_open_and_the_snow_direction_tilts_the_cone():
    scene = slope_scene(30.0)
    p = np.array([[0.0, 2.0 + 0.1, 0.0]])  # on the board's upper face at its centre
    n = np.array([[0.0, math.cos(math.radians(30)), math.sin(math.radians(30))]])
    assert reference_exposure(scene, p, n, (0, -1, 0), 10.0)[0] == 1.0
    under = np.array([[0.0, 0.0, 0.0]])
    assert reference_exposure(scene, under, np.array([[0.0, 1.0, 0.0]]), (0, -1, 0), 5.0)[0] == 0.0
    # a wind of 45° towards +x lets the snow under the board from the -x side
    side = np.array([[-2.6, 0.0, 0.0]])
    assert reference_exposure(scene, side, np.array([[0.0, 1.0, 0.0]]), (1, -1, 0), 5.0)[0] == 1.0


def test_validate_gives_the_known_answer_on_open_and_sheltered_ground(r):
    scene = table_scene()
    cam = Camera.orbit(scene, **BELOW)
    v = validate(r, scene, cam, SnowParams(rim="fixed"), rays=32)
    f = v.figures
    assert f["pixels"] > 5000 and f["agreement"] > 0.99
    assert f["open"]["mae"] < 0.01 and f["sheltered"]["mae"] < 0.01
    assert 0.0 < f["rim"]["share"] < 0.2
    open_ = v.region == 0
    np.testing.assert_array_equal(v.reference[open_], 1.0)


def test_validate_gives_the_known_answer_on_a_slope(r):
    """Through the renderer: a board at 30° sees the whole sky (exposure 1) and the snow
    says so on it, while the ground straight under it is sheltered."""
    scene = slope_scene(30.0)
    cam = Camera.orbit(scene, elevation=60.0, azimuth=180.0)
    v = validate(r, scene, cam, SnowParams(rim="fixed"), rays=32)
    frame = r.render(scene, cam, SnowParams(rim="fixed", exposure_noise=0.0, displacement="off"))
    board = np.isfinite(v.reference) & (frame.instance == 1)
    assert board.sum() > 400
    inner = board & (np.abs(frame.position[..., 0]) < 1.2)  # away from the board's side edges
    np.testing.assert_array_equal(v.reference[inner], 1.0)
    assert np.mean(np.abs(v.ours[inner] - 1.0) < 0.01) > 0.99
    under = np.isfinite(v.reference) & (frame.instance == 0) & (np.abs(frame.position[..., 0]) < 0.8) & \
        (np.abs(frame.position[..., 2]) < 0.5)
    assert under.sum() > 50  # the ground under the board's middle, seen past its low edge
    np.testing.assert_array_equal(v.reference[under], 0.0)
    assert np.mean(v.ours[under] < 0.01) > 0.95


def test_validate_measures_the_surface_under_the_snow(r):
    """Snow depth lifts the drawn points off the mesh the rays are cast against; validate
    draws without it, so its figures do not depend on the thickness."""
    scene = table_scene()
    cam = Camera.orbit(scene, elevation=35.0, azimuth=30.0)
    thin = validate(r, scene, cam, SnowParams(displacement="off"), rays=16).figures
    deep = validate(r, scene, cam, SnowParams(thickness=0.5), rays=16).figures
    assert thin == deep


def test_figures_are_computed_as_documented():
    f = figures(np.array([1.0, 1.0, 0.0, 0.5]), np.array([0.9, 1.0, 0.2, 0.25]))
    assert f["mae"] == pytest.approx((0.1 + 0.0 + 0.2 + 0.25) / 4)
    assert f["agreement"] == pytest.approx(0.75)  # 0.5 vs 0.25 disagree on snow / none
    assert f["open"]["share"] == 0.5 and f["open"]["mae"] == pytest.approx(0.05)
    assert f["sheltered"]["bias"] == pytest.approx(0.2) and f["rim"]["mae"] == pytest.approx(0.25)


@pytest.mark.gl
def test_the_command_writes_maps_and_figures(tmp_path, capsys):
    out = tmp_path / "val"
    assert main(["validate", "--size", "96x64", "--rays", "16", "--out", str(out), "--json",
                 str(tmp_path / "f.json")]) == 0
    said = capsys.readouterr().out
    assert "agreement" in said and "rim" in said
    for name in ("error.png", "reference.png", "ours.png", "region.png", "figures.json"):
        assert (out / name).is_file()


# --- rims that follow the blocker ---------------------------------------------------------------
@pytest.mark.parametrize("height", [0.5, 4.0])
def test_the_blocker_rim_is_nearer_the_rays_than_the_fixed_ring(r, height):
    scene = blocker_scene(height)
    cam = Camera.orbit(scene, **BELOW)
    fixed = validate(r, scene, cam, SnowParams(rim="fixed", displacement="off"), rays=48).figures
    blocker = validate(r, scene, cam, SnowParams(rim="blocker", displacement="off"), rays=48).figures
    assert blocker["rim"]["mae"] < 0.8 * fixed["rim"]["mae"]
    assert blocker["open"]["mae"] <= fixed["open"]["mae"] + 1e-3
    assert blocker["sheltered"]["mae"] <= fixed["sheltered"]["mae"] + 1e-3


def test_a_high_roof_has_a_wider_rim_than_a_low_bench(r):
    """The fixed ring gives both the same rim; the blocker rim grows with the height."""
    widths = {}
    for rim in ("fixed", "blocker"):
        for h in (0.5, 4.0):
            scene = blocker_scene(h)
            f = r.render(scene, Camera.orbit(scene, **BELOW), SnowParams(rim=rim, displacement="off",
                                                                        exposure_noise=0.0))
            ground = f.mask & (np.abs(np.nan_to_num(f.position[..., 1], nan=9)) < 1e-3)
            partial = ground & (f.exposure > 0.0) & (f.exposure < 1.0)
            widths[rim, h] = partial.sum()
    assert widths["blocker", 4.0] > 2.5 * widths["blocker", 0.5]
    assert abs(widths["fixed", 4.0] - widths["fixed", 0.5]) < 0.35 * widths["fixed", 0.5]


# --- snow slides off steep faces ---------------------------------------------------------------
def _face(angle_deg: float, size=2.0):
    """A closed board tilted ``angle_deg`` about x, high above a ground, split finely."""
    return subdivide(slope_scene(angle_deg), 0.2)


def _upper_inside(scene, angle_deg: float) -> tuple[int, np.ndarray]:
    """The board's index and its vertices on the upper face, away from its edges (edge
    vertices move with the board's narrow sides, which face the sky differently)."""
    board = [m.name for m in scene.meshes].index("board")
    m = scene.meshes[board]
    a = math.radians(angle_deg)
    up_face = np.array([0.0, math.cos(a), math.sin(a)])
    along = np.array([0.0, -math.sin(a), math.cos(a)])
    rel = m.positions - np.array([0.0, 2.0, 0.0])
    inside = (np.abs(rel[:, 0]) < 1.2) & (np.abs(rel @ along) < 1.2)
    return board, (m.normals @ up_face > 0.99) & inside


def test_a_wall_at_85_degrees_gets_no_snow_and_no_displacement(r):
    scene = _face(85.0)
    params = SnowParams(thickness=0.3, surface="given")  # (per vertex of the mesh as subdivided)
    board, upper = _upper_inside(scene, 85.0)
    vs = r.engine.vertex_snow(scene, params)[board]
    assert upper.sum() > 20
    assert np.all(vs.snow[upper] == 0.0) and np.all(np.linalg.norm(vs.offset[upper], axis=1) == 0.0)
    f = r.render(scene, Camera.orbit(scene, azimuth=0, elevation=10), params)
    up_face = np.array([0.0, math.cos(math.radians(85)), math.sin(math.radians(85))])
    face = f.mask & (f.instance == board) & (f.normal @ up_face > 0.99)
    assert face.sum() > 200 and f.snow[face].max() == 0.0
    paper = r.render(scene, Camera.orbit(scene, azimuth=0, elevation=10), params.replace(slide="paper"))
    assert paper.snow[face].mean() > 0.05  # the paper's noise frosts it


def test_a_30_degree_roof_is_unchanged_at_the_default_thickness(r):
    scene = _face(30.0)
    board = [m.name for m in scene.meshes].index("board")
    for a, b in zip(r.engine.vertex_snow(scene, SnowParams()), r.engine.vertex_snow(scene, SnowParams(slide="paper"))):
        np.testing.assert_array_equal(a.snow, b.snow)
        np.testing.assert_allclose(a.offset, b.offset, atol=1e-7)
    assert r.engine.vertex_snow(scene, SnowParams())[board].snow.max() > 0.8


def test_a_60_degree_face_is_capped_at_its_holding_depth(r):
    scene = _face(60.0)
    board, inside = _upper_inside(scene, 60.0)
    deep = SnowParams(thickness=2.0, support="paper", surface="given")
    vs = r.engine.vertex_snow(scene, deep)[board]
    paper = r.engine.vertex_snow(scene, deep.replace(slide="paper"))[board]
    depth = 2.0 * np.linalg.norm(vs.offset, axis=1)
    upper = inside & (vs.snow > 0.3)
    assert upper.sum() > 20
    hold = float(hold_depth(60.0))
    assert hold == pytest.approx(0.41, abs=0.05)  # SnowSlide: about 0.45 m at 60°
    assert depth[upper].max() <= hold + 1e-4
    assert (2.0 * np.linalg.norm(paper.offset, axis=1))[upper].max() > 2 * hold  # the paper's: not capped


def test_the_fade_is_smooth_across_the_limit(r):
    """f_inc falls from full to nothing over the band below the limit, never jumping."""
    values = []
    for angle in np.arange(70.0, 84.0, 1.0):
        scene = _face(float(angle))
        board, upper = _upper_inside(scene, float(angle))
        vs = r.engine.vertex_snow(scene, SnowParams(inclination_noise=0.0, exposure_noise=0.0, surface="given"))[board]
        values.append(vs.inclination[upper].max())
    values = np.array(values)
    assert values[0] == pytest.approx(math.cos(math.radians(70)), abs=1e-3)
    assert values[-1] == 0.0 and np.all(np.diff(values) <= 1e-6)
    assert np.max(np.abs(np.diff(values))) < 0.1


# --- thin parts carry a thin load -------------------------------------------------------------
def _twig_and_roof():
    """A 2 cm twig (a thin bar) and a 2 m roof, both flat on top, high in the open."""
    twig = trimesh.creation.box(extents=(3.0, 0.02, 0.02))
    twig.apply_translation([0.0, 2.0, -1.0])
    roof = trimesh.creation.box(extents=(2.0, 0.1, 2.0))
    roof.apply_translation([0.0, 2.0, 1.5])
    ground = trimesh.creation.box(extents=(8.0, 0.1, 8.0))
    ground.apply_translation([0.0, -0.05, 0.0])
    meshes = [Mesh(t.vertices, t.faces, name=n) for t, n in ((twig, "twig"), (roof, "roof"), (ground, "ground"))]
    return subdivide(Scene(meshes), 0.1)


def test_a_twig_carries_no_more_than_its_width_and_a_roof_its_full_depth(r):
    scene = _twig_and_roof()
    params = SnowParams(thickness=0.2, map_size=4096, slide="paper")
    vs = r.engine.vertex_snow(scene, params)
    twig, roof = vs[0], vs[1]
    meshes = r.engine.snow_surface(scene, params).meshes  # (the vertices the snow is per vertex of)
    depth = lambda v: 0.2 * np.linalg.norm(v.offset, axis=1)
    top_twig = meshes[0].normals_for_snow[:, 1] > 0.99
    top_roof = meshes[1].normals_for_snow[:, 1] > 0.99
    assert twig.snow[top_twig].min() > 0.8  # it is snowy, just not deep
    assert depth(twig)[top_twig].max() <= 0.02 * 1.5  # about as deep as it is wide (a map texel more)
    inner = top_roof & (np.abs(meshes[1].positions[:, 0]) < 0.8) & (np.abs(meshes[1].positions[:, 2] - 1.5) < 0.8)
    np.testing.assert_allclose(depth(roof)[inner], 0.2 * roof.snow[inner], rtol=1e-5)
    paper = r.engine.vertex_snow(scene, params.replace(support="paper"))[0]
    assert depth(paper)[top_twig].max() > 0.15  # the paper's twig: a roof's load


def test_the_gpu_measures_the_same_support_widths_as_the_cpu(r):
    # the GPU path probes the map in the vertex shader; the read-back path in numpy
    scene = _twig_and_roof()
    params = SnowParams(thickness=0.2, map_size=4096, slide="paper")
    gpu = np.concatenate([v.limit for v in r.engine.vertex_snow(scene, params)])
    cpu = np.concatenate([v.limit for v in r.engine.vertex_snow(scene, params.replace(vertex_snow="readback"))])
    assert np.isfinite(gpu).sum() > 100 and np.isinf(gpu).sum() > 100  # both kinds are there
    same = np.isclose(gpu, cpu, rtol=1e-5) | (np.isinf(gpu) & np.isinf(cpu))  # (float32 widths)
    assert same.mean() > 0.995
    # where float32 and float64 pick different texels, the next probe radius at most
    finite = ~same & np.isfinite(gpu) & np.isfinite(cpu)
    assert np.all(np.maximum(gpu[finite], cpu[finite]) <= 2.0 * np.minimum(gpu[finite], cpu[finite]) + 1e-6)


def test_the_papers_behaviour_is_still_produced_when_selected(r):
    scene = table_scene()
    cam = Camera.orbit(scene)
    a = r.render(scene, cam, SnowParams.paper())
    b = r.render(scene, cam, SnowParams(ring_samples=4, cube_map_normalize=True, shading="forward",
                                        vertex_snow="readback", rim="fixed", slide="paper", support="paper",
                                        exposure_noise_shape="paper", crease_deg=180.0, surface="given"))
    np.testing.assert_array_equal(a.color, b.color)
