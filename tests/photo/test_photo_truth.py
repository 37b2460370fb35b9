"""Truth for snow on photographs (issue 22 item 5): made RGB-D whose answer is known.

Scenes built here (a table on four legs, a roof on posts, boards at 30° and 60°, a roof the
camera does not see) are ray cast into RGB-D photographs with trimesh on Embree, which
knows nothing of the renderer: z along the optical axis in OpenCV camera axes, the colour
from the faces' colours. The photo path (``shot.make`` with the true up, drawn by its
PhotoCamera, its seams filled by ``composite.fill_seams`` as the photo command does) is
then held against

- rays: the paper's f_p with a ray-cast f_e, cos θ × the share of rays through the fall
  cone that leave the full scene from the ray caster's hit point (``validate``'s rays);
- the mesh path: the original scene drawn by a PhotoCamera at the same pose and size.

Agreement is the share of the counted pixels (depth, true normal within UP_FACING_DEG of
up) where both say snow or both say none (coverage >= SNOWY). It is measured as
``validate`` measures f_e: no noise and no displacement (QUIET), so the drawn points lie
on the surface the rays start from; the default look is measured too and printed.

Figures are printed (``pytest -s``) for the issue's closing note.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import trimesh
from scipy import ndimage

pytest.importorskip("embreex", reason="the RGB-D truth is ray cast on Embree (the 'truth' extra; make installs it)")

from helpers import cv_look_at
from snowcover import SnowParams
from snowcover.photo import shot as photo_shot
from snowcover.photo.camera import PhotoCamera
from snowcover.photo.composite import DEFAULT_MASK_THRESHOLD, fill_seams, snowy_photo
from snowcover.geometry.refine import subdivide
from snowcover.renderer import Renderer
from snowcover.scene import Mesh, Scene
from snowcover.srgb import linear_to_srgb, to_uint8
from snowcover.snow.truth import reference_exposure

W, H = 160, 120            # image size, pixels
F = 120.0                  # focal length, pixels (a 67° horizontal field of view)
K = np.array([[F, 0.0, (W - 1) / 2], [0.0, F, (H - 1) / 2], [0.0, 0.0, 1.0]])
UP = np.array([0.0, 1.0, 0.0])           # world up (snowcover's y), unit
#: Pixels counted: the true face normal within this many degrees of up (the 30° board is
#: in, the 60° one is out: its coverage, cos 60° = 0.5, sits on the snow threshold).
UP_FACING_DEG = 45.0
UP_FACING_COS = math.cos(math.radians(UP_FACING_DEG))
SNOWY = DEFAULT_MASK_THRESHOLD           # coverage at or above which a pixel is snow, [0, 1]
MIN_AGREEMENT = 0.95                     # share of counted pixels, [0, 1]
#: Mean |coverage difference| photo path vs mesh path over the counted pixels, at most.
MAX_COVERAGE_MAE = 0.05
#: Share of the counted pixels the photo path may leave undrawn (mask False, snow 0) once
#: its seams are filled (composite.fill_seams, as the photo command does): pixels no kept
#: cell of the depth mesh reaches, a surface one pixel wide.
MAX_UNDRAWN = 0.005
RAYS = 64                                # rays a pixel through the fall cone (validate's default)
MAX_EDGE_M = 0.25                        # the scenes' triangles split to this edge, metres
SNOW_DEPTH_M = 0.05                      # full-coverage snow depth, metres (a light fall)
#: The method's exposure and inclination without noise or displacement, as validate
#: measures f_e: the points drawn are the points the rays start from.
QUIET = SnowParams(thickness=SNOW_DEPTH_M, exposure_noise=0.0, inclination_noise=0.0, displacement="off")
LOOK = SnowParams(thickness=SNOW_DEPTH_M)  # the default look (noise, method 1's displacement)
#: Coverage below which a pixel holds "no" snow, and above which it is "full" ([0, 1]).
BARE, FULL = 0.05, 0.95
#: How close a board's median coverage comes to cos of its slope, and the photo path's to
#: the mesh path's (coverage, [0, 1]); how close the slope seen in the photo's normals
#: comes to the board's (degrees).
COS_TOLERANCE, SLOPE_TOLERANCE_DEG = 0.03, 2.0
#: Ground this far in from the table top's edge is past its rim, metres (the blocker rim
#: reaches 0.72 m × tan 10° × 0.75, about 0.1 m, under it); ground this far out from it is open.
UNDER_MARGIN_M, OPEN_MARGIN_M = 0.25, 1.0
#: A photo-path pixel's world point lies this near the ray caster's hit (99th percentile), metres.
PIXEL_POINT_TOLERANCE_M = 0.01
#: Shares of the image (pixels) the counted pixels, and the unseen roof's sheltered ones, exceed.
MIN_COUNTED_SHARE, MIN_SHELTERED_SHARE = 0.3, 0.1
#: Pixels this many from a part's outline (its own or another's in front) are "inside" it
#: for the property checks: clear of silhouettes and of the photo mesh's cut cells.
INSIDE_PX = 3
#: Light the made photos are shaded by (towards it, world) and the ambient share, so the
#: faces differ in colour as in a photograph; unitless.
LIGHT, AMBIENT = np.array([0.3, 0.9, 0.3]) / np.linalg.norm([0.3, 0.9, 0.3]), 0.55
CHECKER_M, CHECKER_DARK = 0.5, 0.25      # the ground's checker: squares (m), the dark ones' dimming (share)
GROUND_COLOUR = (0.30, 0.42, 0.26, 1.0)  # linear RGBA

# --- the scenes ---------------------------------------------------------------------------


def part(tm: trimesh.Trimesh, colour, name: str) -> Mesh:
    """A flat-shaded snowcover Mesh of ``tm`` (each face its own corners and normal)."""
    v = tm.vertices[tm.faces].reshape(-1, 3)
    return Mesh(v, np.arange(len(v)).reshape(-1, 3), normals=np.repeat(tm.face_normals, 3, axis=0),
                colors=colour, name=name)


def box(extents, centre, tilt_deg: float = 0.0) -> trimesh.Trimesh:
    """A box of ``extents`` (m), turned ``tilt_deg`` about +x (its top to face +z), at ``centre``."""
    b = trimesh.creation.box(extents=extents)
    b.apply_transform(trimesh.transformations.rotation_matrix(math.radians(tilt_deg), [1, 0, 0]))
    b.apply_translation(centre)
    return b


def ground(size_m: float = 8.0) -> Mesh:
    """A square of ``size_m`` at y = 0, facing up."""
    s = size_m / 2
    return part(trimesh.Trimesh([[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]], [[0, 2, 1], [0, 3, 2]]),
                GROUND_COLOUR, "ground")


#: table: top TOP_M (x, y, z extents) whose underside is TABLE_M up, legs LEG_M square.
TOP_M, TABLE_M, LEG_M = (1.6, 0.06, 1.2), 0.72, 0.06
#: roof: ROOF_M square, ROOF_THICK_M thick, its underside ROOF_UP_M up on POST_M square posts.
ROOF_M, ROOF_THICK_M, ROOF_UP_M, POST_M = 2.0, 0.08, 2.2, 0.08
BOARD_M, BOARD_THICK_M = 1.2, 0.04       # the sloping boards: side and thickness, metres
#: the unseen roof: UNSEEN_M square, UNSEEN_THICK_M thick, its underside UNSEEN_UP_M up,
#: above the camera's frame.
UNSEEN_M, UNSEEN_THICK_M, UNSEEN_UP_M = 3.0, 0.1, 3.0


def table_scene() -> Scene:
    tx, ty, tz = TOP_M
    top = box(TOP_M, (0, TABLE_M + ty / 2, 0))
    legs = [box((LEG_M, TABLE_M, LEG_M), (sx * (tx - LEG_M) / 2, TABLE_M / 2, sz * (tz - LEG_M) / 2))
            for sx in (-1, 1) for sz in (-1, 1)]
    return Scene([ground(), part(top, (0.55, 0.33, 0.18, 1), "top"),
                  part(trimesh.util.concatenate(legs), (0.25, 0.16, 0.08, 1), "legs")], source="<table>")


def roof_scene() -> Scene:
    roof = box((ROOF_M, ROOF_THICK_M, ROOF_M), (0, ROOF_UP_M + ROOF_THICK_M / 2, 0))
    at = (ROOF_M - POST_M) / 2
    posts = [box((POST_M, ROOF_UP_M, POST_M), (sx * at, ROOF_UP_M / 2, sz * at)) for sx in (-1, 1) for sz in (-1, 1)]
    return Scene([ground(10.0), part(roof, (0.6, 0.18, 0.12, 1), "roof"),
                  part(trimesh.util.concatenate(posts), (0.3, 0.3, 0.3, 1), "posts")], source="<roof>")


def board(angle_deg: float, x: float) -> trimesh.Trimesh:
    """A board leaning ``angle_deg`` towards the camera (+z), its lower edge on the ground."""
    a = math.radians(angle_deg)
    lift = BOARD_M / 2 * math.sin(a) + BOARD_THICK_M / 2 * math.cos(a)
    return box((BOARD_M, BOARD_THICK_M, BOARD_M), (x, lift, 0.0), angle_deg)


def slopes_scene() -> Scene:
    return Scene([ground(), part(board(30.0, -0.8), (0.15, 0.25, 0.6, 1), "board30"),
                  part(board(60.0, 0.8), (0.6, 0.45, 0.15, 1), "board60")], source="<slopes>")


def unseen_roof_scene() -> Scene:
    roof = box((UNSEEN_M, UNSEEN_THICK_M, UNSEEN_M), (0, UNSEEN_UP_M + UNSEEN_THICK_M / 2, 0))
    return Scene([ground(), part(roof, (0.6, 0.18, 0.12, 1), "roof")], source="<unseen roof>")


#: name -> (scene maker, eye, target): world metres, y up; each camera sees its occluders,
#: except "unseen", whose roof is above the frame.
VIEWS = {"table": (table_scene, (0.0, 1.5, 2.8), (0.0, 0.3, 0.0)),
         "roof": (roof_scene, (0.0, 3.0, 3.8), (0.0, 0.8, 0.0)),
         "slopes": (slopes_scene, (0.0, 1.7, 2.8), (0.0, 0.3, 0.0)),
         "unseen": (unseen_roof_scene, (0.0, 1.2, 2.6), (0.0, 0.0, 0.0))}

# --- the made photograph -----------------------------------------------------------------


def look_at(eye, target) -> np.ndarray:
    """(4, 4) camera-to-world in OpenCV camera axes, y-up world."""
    return cv_look_at(eye, target, UP)


@dataclass
class RGBD:
    """A ray-cast photograph. depth (H, W) float64 z along the optical axis, m, NaN where
    nothing is hit; image (H, W, 3) uint8 sRGB; point (H, W, 3) world hit, NaN where none;
    normal (H, W, 3) the face's world unit normal, 0 where none; part (H, W) int the mesh
    index hit, -1 where none."""

    depth: np.ndarray
    image: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    part: np.ndarray


def ray_cast(scene: Scene, pose: np.ndarray, k: np.ndarray = K, size=(W, H)) -> RGBD:
    """The photo of ``scene`` by a pinhole camera ``k`` (3, 3) px at ``pose``, ``size`` (w, h)
    pixels: one ray through each pixel centre on Embree (trimesh's RayMeshIntersector),
    first hits only."""
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    w, h = size
    everything = trimesh.util.concatenate([trimesh.Trimesh(m.positions, m.faces, process=False) for m in scene.meshes])
    owner = np.concatenate([np.full(len(m.faces), i) for i, m in enumerate(scene.meshes)])
    rows, cols = np.mgrid[0:h, 0:w]
    rays = np.stack([(cols - k[0, 2]) / k[0, 0], (rows - k[1, 2]) / k[1, 1], np.ones((h, w))], -1)
    rays = rays.reshape(-1, 3) @ pose[:3, :3].T
    eye = pose[:3, 3]
    loc, ray, tri = RayMeshIntersector(everything).intersects_location(np.tile(eye, (len(rays), 1)), rays,
                                                                       multiple_hits=False)
    depth, point = np.full(h * w, np.nan), np.full((h * w, 3), np.nan)
    normal, which = np.zeros((h * w, 3)), np.full(h * w, -1)
    depth[ray], point[ray] = (loc - eye) @ pose[:3, 2], loc
    normal[ray], which[ray] = everything.face_normals[tri], owner[tri]
    base = np.array([m.colors[0, :3] for m in scene.meshes], np.float64)[which[ray]]
    checker = (np.floor(loc[:, 0] / CHECKER_M) + np.floor(loc[:, 2] / CHECKER_M)) % 2
    base *= np.where(which[ray] == 0, 1.0 - CHECKER_DARK * checker, 1.0)[:, None]
    colour = np.zeros((h * w, 3))
    colour[ray] = base * (AMBIENT + (1 - AMBIENT) * np.clip(normal[ray] @ LIGHT, 0, 1))[:, None]
    image = to_uint8(linear_to_srgb(colour.reshape(h, w, 3)))
    return RGBD(depth.reshape(h, w), image, point.reshape(h, w, 3), normal.reshape(h, w, 3), which.reshape(h, w))


@dataclass
class Case:
    """One made scene, photographed and drawn: scene (subdivided), pose (4, 4), rgbd, shot,
    photo / mesh: frames of the photo path and of the mesh path, truth (H, W) the rays'
    coverage (NaN off the counted pixels), counted (H, W) bool."""

    scene: Scene
    pose: np.ndarray
    rgbd: RGBD
    shot: photo_shot.Shot
    photo: object
    mesh: object
    truth: np.ndarray
    counted: np.ndarray


def make_case(renderer, name: str, params=QUIET) -> Case:
    maker, eye, target = VIEWS[name]
    scene = subdivide(maker(), MAX_EDGE_M)
    pose = look_at(eye, target)
    rgbd = ray_cast(scene, pose)
    up_camera = pose[:3, :3].T @ UP
    shot = photo_shot.make(rgbd.image, rgbd.depth, K, up=up_camera)
    photo = fill_seams(renderer.render(shot.scene, shot.camera, params), shot.depth, shot.stride)
    mesh = renderer.render(scene, PhotoCamera.from_pose(K, (W, H), pose), params)
    counted = np.isfinite(rgbd.depth) & (rgbd.normal @ UP > UP_FACING_COS)
    share = reference_exposure(scene, rgbd.point[counted], rgbd.normal[counted], params.direction,
                               params.fall_spread_deg, RAYS)
    truth = np.full((H, W), np.nan)
    truth[counted] = share * (rgbd.normal[counted] @ UP)   # f_p = f_e · f_inc, no noise
    return Case(scene, pose, rgbd, shot, photo, mesh, truth, counted)


def agreement(a: np.ndarray, b: np.ndarray, where: np.ndarray) -> float:
    """Share of the ``where`` pixels on which coverages ``a`` and ``b`` agree on snow / none."""
    return float(np.mean((a[where] >= SNOWY) == (b[where] >= SNOWY)))


def inside(rgbd: RGBD, index: int) -> np.ndarray:
    """(H, W) bool: pixels of part ``index`` at least INSIDE_PX from its outline in the photo."""
    return ndimage.binary_erosion(rgbd.part == index, iterations=INSIDE_PX)


@pytest.fixture(scope="module")
def renderer():
    r = Renderer((W, H))
    yield r
    r.release()


@pytest.fixture(scope="module")
def cases(renderer):
    """Every view, QUIET."""
    return {name: make_case(renderer, name) for name in VIEWS}


@pytest.fixture(scope="module")
def looks(renderer):
    """The views with both answers, in the default look (LOOK)."""
    return {name: make_case(renderer, name, LOOK) for name in ("table", "roof", "slopes")}


# --- agreement ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["table", "roof", "slopes"])
def test_photo_path_agrees_with_rays_and_with_the_mesh_path(cases, looks, name):
    c = cases[name]
    n = c.counted
    assert n.sum() > MIN_COUNTED_SHARE * W * H    # the ground, tops and boards fill the view
    rays, mesh = agreement(c.photo.snow, c.truth, n), agreement(c.photo.snow, c.mesh.snow, n)
    error = float(np.mean(np.abs(c.photo.snow[n] - c.mesh.snow[n])))
    undrawn = float(np.mean(~c.photo.mask[n]))
    look = looks[name]
    print(f"\n{name}: {n.sum()} counted pixels ({undrawn:.2%} undrawn): photo path vs rays {rays:.1%}, "
          f"vs mesh path {mesh:.1%} (coverage MAE {error:.3f}); mesh path vs rays "
          f"{agreement(c.mesh.snow, c.truth, n):.1%}; default look: photo path vs rays "
          f"{agreement(look.photo.snow, c.truth, n):.1%}, vs mesh path "
          f"{agreement(look.photo.snow, look.mesh.snow, n):.1%}"
          f" ({np.mean(~look.photo.mask[n]):.2%} undrawn)")
    assert rays >= MIN_AGREEMENT and mesh >= MIN_AGREEMENT
    assert agreement(look.photo.snow, c.truth, n) >= MIN_AGREEMENT   # the noise roughens the rim, no more
    assert error < MAX_COVERAGE_MAE and undrawn < MAX_UNDRAWN
    if name != "slopes":  # the scene holds both answers, so a path that said "snow" everywhere fails
        assert 0.05 < np.mean(c.truth[n] >= SNOWY) < 0.95


def test_ground_under_the_table_top_has_no_snow(cases):
    c = cases["table"]
    x, z = c.rgbd.point[..., 0], c.rgbd.point[..., 2]
    under = (inside(c.rgbd, 0) & (np.abs(x) < TOP_M[0] / 2 - UNDER_MARGIN_M)
             & (np.abs(z) < TOP_M[2] / 2 - UNDER_MARGIN_M))
    assert under.sum() > 200                       # the camera sees under the table
    assert np.all(c.truth[under] == 0.0)           # no ray gets through the top
    assert c.photo.snow[under].max() < BARE and c.mesh.snow[under].max() < BARE
    # and the open ground round it is snowy in the photo path
    open_ground = inside(c.rgbd, 0) & (np.abs(x) > TOP_M[0] / 2 + OPEN_MARGIN_M)
    assert open_ground.sum() > 200 and np.median(c.photo.snow[open_ground]) > FULL
    # the table top itself is snowy: it is seen, and up-facing
    assert np.median(c.photo.snow[inside(c.rgbd, 1)]) > FULL


@pytest.mark.parametrize("index, angle", [(1, 30.0), (2, 60.0)])
def test_a_boards_coverage_is_the_cosine_of_its_slope(cases, index, angle):
    c = cases["slopes"]
    on = inside(c.rgbd, index) & (c.rgbd.normal @ UP > BARE)    # its top face, not its edges
    assert on.sum() > 100
    photo, mesh = np.median(c.photo.snow[on]), np.median(c.mesh.snow[on])
    cos = math.cos(math.radians(angle))
    print(f"\n{angle:g}° board: photo path {photo:.3f}, mesh path {mesh:.3f}, cos {cos:.3f}")
    assert abs(photo - mesh) < COS_TOLERANCE and abs(photo - cos) < COS_TOLERANCE
    # the photo's own normals: the slope within a few degrees, from the depth alone
    seen = np.degrees(np.arccos(np.clip(c.photo.normal[on] @ UP, -1, 1)))
    assert abs(np.median(seen) - angle) < SLOPE_TOLERANCE_DEG


def test_where_no_snow_falls_the_photo_is_unchanged(looks):
    c = looks["table"]                             # the default look: noise, displacement
    out = snowy_photo(c.photo, c.rgbd.image)
    bare = c.photo.snow == 0.0
    assert (bare & np.isfinite(c.rgbd.depth)).sum() > 200 and (~bare).sum() > 1000   # under the table, and round it
    assert out.tobytes() != c.rgbd.image.tobytes()
    assert np.array_equal(out[bare], c.rgbd.image[bare])
    assert np.mean(np.any(out[c.photo.snow >= SNOWY] != c.rgbd.image[c.photo.snow >= SNOWY], axis=1)) > 0.99


def test_the_camera_frame_is_the_photos_pixel_grid(cases):
    """Pixel (r, c) of the photo path is photo pixel (r, c): its world point, turned back to
    the scene's world by the pose, is the ray caster's hit (where the mesh is drawn)."""
    c = cases["table"]
    drawn = c.photo.mask & np.isfinite(c.rgbd.depth) & inside(c.rgbd, 0)
    cam = c.photo.position[drawn].astype(np.float64) @ c.shot.rotation      # photo world -> camera axes
    world = cam @ c.pose[:3, :3].T + c.pose[:3, 3]
    assert np.percentile(np.linalg.norm(world - c.rgbd.point[drawn], axis=1), 99) < PIXEL_POINT_TOLERANCE_M


# --- the single view's limit ----------------------------------------------------------------

def test_an_occluder_the_camera_does_not_see_blocks_no_snow_in_the_photo(cases):
    """The documented limit: the photo holds only what the camera saw. A roof above the
    frame shelters the ground under it (rays, mesh path), but not in the photo path."""
    c = cases["unseen"]
    assert not np.any(c.rgbd.part == 1)            # the roof is not in the photo
    sheltered = c.counted & (c.truth == 0.0) & inside(c.rgbd, 0)
    assert sheltered.sum() > MIN_SHELTERED_SHARE * W * H
    photo_snowy = np.mean(c.photo.snow[sheltered] >= SNOWY)
    mesh_snowy = np.mean(c.mesh.snow[sheltered] >= SNOWY)
    print(f"\nunseen roof: {sheltered.sum()} sheltered pixels; snowy in the photo path {photo_snowy:.1%}, "
          f"in the mesh path {mesh_snowy:.1%}; agreement with rays: photo path "
          f"{agreement(c.photo.snow, c.truth, c.counted):.1%}, mesh path "
          f"{agreement(c.mesh.snow, c.truth, c.counted):.1%}")
    assert photo_snowy > FULL and mesh_snowy < BARE
    assert agreement(c.mesh.snow, c.truth, c.counted) >= MIN_AGREEMENT
