"""Depth -> mesh (photo/rgbd.py) and up from the ground (photo/gravity.py), against RGB-D
made here by an independent ray caster (trimesh + Embree) from scenes whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.csgraph
import trimesh

from snowcover.errors import InputError, ParamError

pytest.importorskip("embreex", reason="the RGB-D truth is ray cast on Embree (the 'truth' extra; make installs it)")
pytest.importorskip("skimage", reason="RANSAC is scikit-image's (the 'photo' extra)")

from snowcover.photo.gravity import estimate_up
from snowcover.photo.rgbd import MAX_DEPTH_JUMP, backproject, depth_mesh, depth_mesh_pixels

W, H = 160, 120          # image size, pixels
F = 120.0                # focal length, pixels
K = np.array([[F, 0.0, (W - 1) / 2], [0.0, F, (H - 1) / 2], [0.0, 0.0, 1.0]])
BOX_TOP = 0.6            # height of the box's top face above the floor, metres


def camera_to_world(pitch_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    """(3, 3) rotation whose columns are the OpenCV camera axes (right, down, forward) in a
    y-up world, the camera looking along world -z, pitched down and rolled."""
    p, q = np.radians(pitch_deg), np.radians(roll_deg)
    forward = np.array([0.0, -np.sin(p), -np.cos(p)])
    right = np.array([1.0, 0.0, 0.0])
    down = np.cross(forward, right)
    c, s = np.cos(q), np.sin(q)     # roll about the forward axis
    right, down = c * right + s * down, -s * right + c * down
    return np.stack([right, down, forward], axis=1)


def ray_cast_depth(scene: trimesh.Trimesh, rot: np.ndarray, eye) -> tuple[np.ndarray, np.ndarray]:
    """Independent RGB-D truth: z-depth (H, W) (NaN where nothing is hit) and the world
    hit points (H, W, 3), by rays through each pixel centre (trimesh's ray module: Embree
    where embreex is installed, its own ray-triangle test otherwise)."""
    rows, cols = np.mgrid[0:H, 0:W]
    d_cam = np.stack([(cols - K[0, 2]) / F, (rows - K[1, 2]) / F, np.ones((H, W))], -1).reshape(-1, 3)
    d_world = d_cam @ rot.T
    origins = np.tile(np.asarray(eye, float), (len(d_world), 1))
    loc, ray, _ = scene.ray.intersects_location(origins, d_world, multiple_hits=False)
    depth = np.full(H * W, np.nan)
    depth[ray] = (loc - eye) @ rot[:, 2]       # z along the optical axis
    world = np.full((H * W, 3), np.nan)
    world[ray] = loc
    return depth.reshape(H, W), world.reshape(H, W, 3)


def floor(size=60.0):
    f = trimesh.creation.box(extents=(size, 0.1, size))
    f.apply_translation((0, -0.05, 0))
    return f


def box_on_floor():
    """A box as wide as the view, its top BOX_TOP above the floor, with floor behind it."""
    b = trimesh.creation.box(extents=(40.0, BOX_TOP, 1.0))
    b.apply_translation((0, BOX_TOP / 2, -4.0))
    return trimesh.util.concatenate([floor(), b])


EYE = np.array([0.0, 1.5, 0.0])


@pytest.fixture(scope="module")
def box_rgbd():
    rot = camera_to_world(20.0)
    depth, world = ray_cast_depth(box_on_floor(), rot, EYE)
    return depth, world, rot


def face_depths(mesh):
    return mesh.positions[mesh.faces][:, :, 2].astype(np.float64)   # (m, 3)


def pieces(mesh) -> int:
    f = mesh.faces.astype(np.int64)
    n = len(mesh.positions)
    a = scipy.sparse.coo_matrix((np.ones(2 * len(f)), (np.r_[f[:, 0], f[:, 1]], np.r_[f[:, 1], f[:, 2]])),
                                shape=(n, n))
    return scipy.sparse.csgraph.connected_components(a, directed=False)[0]


# --- geometry -------------------------------------------------------------------------------------

def test_vertices_are_the_ray_casters_hits_and_uvs_the_pixel_centres(box_rgbd):
    depth, world, rot = box_rgbd
    mesh, pixel = depth_mesh_pixels(depth, K)
    hits_cam = (world.reshape(-1, 3)[pixel] - EYE) @ rot       # world -> camera axes
    assert np.allclose(mesh.positions, hits_cam, atol=1e-4)
    r, c = np.divmod(pixel, W)
    assert np.allclose(mesh.uvs[:, 0], (c + 0.5) / W) and np.allclose(mesh.uvs[:, 1], 1 - (r + 0.5) / H)
    assert np.allclose(backproject(depth, K).reshape(-1, 3)[pixel], mesh.positions, atol=1e-5)


def test_no_triangle_bridges_the_box_silhouette(box_rgbd):
    depth, world, _ = box_rgbd
    mesh, pixel = depth_mesh_pixels(depth, K, model="grid")
    z = face_depths(mesh)
    for i, j in ((0, 1), (1, 2), (0, 2)):
        assert np.all(np.abs(z[:, i] - z[:, j]) <= MAX_DEPTH_JUMP * np.minimum(z[:, i], z[:, j]) + 1e-9)
    assert pieces(mesh) >= 2          # box + floor in front, and the floor behind the box
    height = world.reshape(-1, 3)[pixel][:, 1][mesh.faces]      # (m, 3) world y of each corner
    on_top = np.isclose(height, BOX_TOP, atol=1e-4)
    on_floor = np.isclose(height, 0.0, atol=1e-4)
    assert on_top.any() and on_floor.any()
    assert not np.any(on_top.any(1) & on_floor.any(1)), "a triangle joins the box's top to the floor"
    # the check above can fail: with no cut, the sheet over the silhouette is there
    loose = depth_mesh_pixels(depth, K, max_jump=100.0)
    h2 = world.reshape(-1, 3)[loose[1]][:, 1][loose[0].faces]
    assert np.any(np.isclose(h2, BOX_TOP, atol=1e-4).any(1) & np.isclose(h2, 0.0, atol=1e-4).any(1))
    assert pieces(loose[0]) == 1


def test_nan_holes_leave_holes():
    depth, _ = ray_cast_depth(floor(), camera_to_world(35.0), EYE)
    assert not np.isnan(depth[H // 2:]).any()
    rows, cols = np.mgrid[0:H, 0:W]
    hole = (rows - 90) ** 2 + (cols - 80) ** 2 < 15 ** 2
    depth[hole] = np.nan
    depth[100, 20] = 0.0            # 0 and inf mean no data too
    depth[105, 140] = np.inf
    full, _ = depth_mesh_pixels(np.where(hole, 5.0, depth), K, max_jump=1e9)
    mesh, pixel = depth_mesh_pixels(depth, K)
    r, c = np.divmod(pixel, W)
    assert not hole[r, c].any()
    assert not {(100, 20), (105, 140)} & set(zip(r.tolist(), c.tolist()))
    assert np.isfinite(mesh.positions).all()
    # faces only join grid neighbours, so none spans the hole
    fr, fc = r[mesh.faces], c[mesh.faces]
    assert (np.ptp(fr, axis=1) <= 1).all() and (np.ptp(fc, axis=1) <= 1).all()
    # exactly the cells whose four corners have data are kept, two triangles each
    valid = np.isfinite(depth) & (depth > 0)
    cells = valid[:-1, :-1] & valid[1:, :-1] & valid[:-1, 1:] & valid[1:, 1:]
    assert len(mesh.faces) == 2 * cells.sum() < len(full.faces)


def test_stride_two_gives_a_quarter_of_the_vertices():
    # steep enough that no floor cell is cut at either stride (the limit is per grid step,
    # so near the horizon a coarser grid cuts sooner; that case is the next test's)
    depth, _ = ray_cast_depth(floor(), camera_to_world(60.0), EYE)
    m1 = depth_mesh(depth, K)
    m2, pixel = depth_mesh_pixels(depth, K, stride=2)
    assert len(m1.positions) == H * W and len(m2.positions) == (H // 2) * (W // 2)
    r, c = np.divmod(pixel, W)
    assert (r % 2 == 0).all() and (c % 2 == 0).all()
    assert 0.23 < len(m2.faces) / len(m1.faces) < 0.27


def test_a_coarser_grid_cuts_a_grazing_floor_sooner_in_the_grid_model():
    """Near the horizon a floor's depth step per grid step grows with the stride; in the
    grid model (the way before) cells over the limit go, and the faces kept all stay within it."""
    depth, _ = ray_cast_depth(floor(), camera_to_world(35.0), EYE)
    m1, m2 = depth_mesh(depth, K, model="grid"), depth_mesh(depth, K, stride=2, model="grid")
    assert len(m1.positions) == H * W
    assert len(m2.positions) < (H // 2) * (W // 2)
    z = face_depths(m2)
    assert (z.max(1) - z.min(1) <= MAX_DEPTH_JUMP * z.min(1) + 1e-9).all()


@pytest.mark.parametrize("stride", [1, 3])
def test_normals_face_the_camera(box_rgbd, stride):
    depth = box_rgbd[0]
    mesh = depth_mesh(depth, K, stride=stride)
    p = mesh.positions.astype(np.float64)
    tri = p[mesh.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(np.einsum("ij,ij->i", n, tri.mean(1)) < 0)
    assert np.all(np.einsum("ij,ij->i", mesh.normals.astype(np.float64), p) < 0)


# --- up -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("pitch, roll", [(0.0, 0.0), (25.0, 0.0), (15.0, -12.0), (40.0, 8.0)])
def test_floor_gives_back_its_up(pitch, roll):
    rot = camera_to_world(pitch, roll)
    depth, _ = ray_cast_depth(box_on_floor(), rot, EYE)
    rng = np.random.default_rng(7)
    depth = depth * (1 + 0.003 * rng.standard_normal(depth.shape))    # 0.3 % depth noise
    up, share, angle = estimate_up(backproject(depth, K), seed=3)
    truth = rot.T @ np.array([0.0, 1.0, 0.0])                          # world up in camera axes
    assert np.degrees(np.arccos(np.clip(up @ truth, -1, 1))) < 1.0
    assert np.isclose(np.linalg.norm(up), 1.0)
    expected_angle = np.degrees(np.arccos(np.clip(truth @ [0, -1, 0], -1, 1)))
    assert abs(angle - expected_angle) < 1.0
    assert 0.3 < share <= 1.0
    assert estimate_up(backproject(depth, K), seed=3)[0].tolist() == up.tolist()   # seeded


def test_up_ignores_the_box_when_the_floor_dominates():
    """The box's front face is a plane too; the floor, larger, wins, and the box's points
    are outliers."""
    rot = camera_to_world(10.0)
    depth, world = ray_cast_depth(box_on_floor(), rot, EYE)
    up, share, _ = estimate_up(backproject(depth, K))
    pts = backproject(depth, K).reshape(-1, 3)
    lower = np.isfinite(pts).all(1) & (pts[:, 1] > 0)
    floor_share = np.isclose(world.reshape(-1, 3)[lower][:, 1], 0.0, atol=1e-4).mean()
    assert floor_share < 0.8                          # the box is in the lower half
    assert abs(share - floor_share) < 0.05
    assert np.degrees(np.arccos(up @ (rot.T @ [0, 1, 0]))) < 0.5


# --- bad input ------------------------------------------------------------------------------------

def test_bad_input_is_one_named_error():
    good = np.full((8, 8), 2.0)
    with pytest.raises(InputError, match=r"^shot\.npy: no grid cell"):
        depth_mesh(np.full((8, 8), np.nan), K, path="shot.npy")
    with pytest.raises(InputError, match=r"^shot\.npy: depth must be one channel"):
        depth_mesh(np.zeros((8, 8, 3)), K, path="shot.npy")
    with pytest.raises(InputError, match="leaves no grid cell"):
        depth_mesh(good, K, stride=8, path="shot.npy")
    with pytest.raises(ParamError, match="fx and fy"):
        depth_mesh(good, np.diag([0.0, 1.0, 1.0]))
    with pytest.raises(ParamError, match="3×3"):
        depth_mesh(good, [1, 2, 3])
    with pytest.raises(ParamError, match="stride"):
        depth_mesh(good, K, stride=0)
    with pytest.raises(ParamError, match="max_jump"):
        depth_mesh(good, K, max_jump=-1)
    sky = np.full((H, W), np.nan)
    sky[: H // 2] = 3.0                               # nothing below the optical axis
    with pytest.raises(InputError, match=r"^shot\.npy: only 0 points below"):
        estimate_up(backproject(sky, K), path="shot.npy")


def test_vertex_normals_are_the_meshs_own(box_rgbd):
    """The grid model's normals summed on the grid are the area-weighted ones
    scene.vertex_normals gives."""
    from snowcover.scene import vertex_normals
    mesh = depth_mesh(box_rgbd[0], K, stride=2, model="grid")
    assert np.allclose(mesh.normals, vertex_normals(mesh.positions, mesh.faces), atol=1e-5)
