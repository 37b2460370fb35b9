"""--max-edge refines only where it must: longest-edge bisection, conforming (issue 11, item 3)."""

import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from snowcover import Mesh, Scene
from snowcover.errors import InputError
from snowcover.geometry.refine import refine_mesh
from snowcover.geometry.refine import MAX_SUBDIVIDED_TRIANGLES, subdivide
from snowcover.scene import weld
from snowcover.snow.vertex import weld_offsets
from helpers import SHARED_SCENES

SCENES = SHARED_SCENES
#: Ground of the target scene: a GROUND_M x GROUND_M quad of two triangles, metres.
GROUND_M = 6.0
#: Largest edge asked for in the target scene, metres.
TARGET_EDGE_M = 0.05
#: Uniform 1-to-4 splitting of the ground to TARGET_EDGE_M: its 8.49 m diagonal needs 8
#: halvings (8.49 / 2**8 = 0.033 m), so 2 * 4**8 triangles.
UNIFORM_GROUND_TRIANGLES = 2 * 4 ** 8
#: Generous wall-clock limit for refining the target scene, seconds (it takes ~0.06 s).
TARGET_SECONDS = 2.0


# ---------------------------------------------------------------- meshes made in code

def ground(size=GROUND_M):
    h = size / 2
    return Mesh([[-h, 0, -h], [h, 0, -h], [h, 0, h], [-h, 0, h]], [[0, 2, 1], [0, 3, 2]], name="ground")


def smooth(tm, name):
    return Mesh(tm.vertices, tm.faces, normals=tm.vertex_normals, name=name)


def stretched_sphere():
    """Closed, smooth, edges from ~0.3 to ~1.2 m."""
    s = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    s.apply_scale((3.0, 1.0, 1.0))
    return smooth(s, "stretched")


def spiky_sphere():
    """Closed, smooth, short edges everywhere but around a few spikes."""
    s = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    v = s.vertices.copy()
    v[np.random.default_rng(3).choice(len(v), 12, replace=False)] *= 2.5
    return smooth(trimesh.Trimesh(v, s.faces, process=False), "spiky")


def hard_box(extents=(4.0, 1.0, 1.0), rng=None):
    """A closed box with hard edges: each side has its own 4 vertices with the side's normal
    (24 vertices, as a file with split normals has), optionally random colours and UVs."""
    box = trimesh.creation.box(extents=extents)
    f = np.asarray(box.faces)
    side = np.round(box.face_normals).astype(np.int64) @ [1, 3, 9] + 13  # one id (0..26) per side
    key = f * 100 + side[:, None]
    ukey, inv = np.unique(key.ravel(), return_inverse=True)
    corners = np.asarray(box.vertices)[ukey // 100]
    normals = np.zeros((len(ukey), 3))
    normals[inv] = np.repeat(box.face_normals, 3, axis=0)
    extra = {}
    if rng is not None:
        extra = dict(colors=rng.random((len(ukey), 4)), uvs=rng.random((len(ukey), 2)))
    return Mesh(corners, inv.reshape(-1, 3), normals=normals, name="hard box", **extra)


def turned_hard_box():
    """hard_box turned and moved off the grid: coordinates no longer dyadic, so a midpoint
    computed differently on the two sides of a hard edge would differ in the last bit."""
    m = hard_box()
    turn = trimesh.transformations.random_rotation_matrix(np.random.default_rng(5).random(3))[:3, :3]
    return Mesh(m.positions @ turn.T + (0.1, 1.7, -0.3), m.faces, normals=m.normals @ turn.T, name="turned box")


def target_parts():
    """The issue's scene: a 6 m two-triangle ground, a 15,872-triangle sphere (r 0.3 m) and
    a 15,680-triangle torus, all edges of the two models under TARGET_EDGE_M."""
    s = trimesh.creation.uv_sphere(radius=0.3, count=[64, 64])
    s.apply_translation((-0.8, 0.3, 0.0))
    t = trimesh.creation.torus(major_radius=0.35, minor_radius=0.1, major_sections=112, minor_sections=70)
    t.apply_translation((0.8, 0.1, 0.0))
    return ground(), smooth(s, "sphere"), smooth(t, "torus")


def merge(meshes, name="merged"):
    offsets = np.cumsum([0] + [len(m.positions) for m in meshes])
    return Mesh(np.concatenate([m.positions for m in meshes]),
                np.concatenate([m.faces.astype(np.int64) + o for m, o in zip(meshes, offsets)]),
                normals=np.concatenate([m.normals for m in meshes]), name=name)


# ---------------------------------------------------------------- measures

def edge_lengths(m):
    p = m.positions.astype(np.float64)
    return np.linalg.norm(p[m.faces[:, [1, 2, 0]]] - p[m.faces], axis=-1)


def areas(m):
    p = m.positions.astype(np.float64)
    f = m.faces
    return 0.5 * np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1)


def welded_edges(m):
    """Geometric edges (vertices welded by exact position): (lengths, face counts)."""
    _, group = weld(m.positions)
    g = group[m.faces.astype(np.int64)]
    e = np.sort(np.stack([g, g[:, [1, 2, 0]]], -1).reshape(-1, 2), axis=1)
    e = e[e[:, 0] != e[:, 1]]
    ue, first, counts = np.unique(e, axis=0, return_index=True, return_counts=True)
    rep = np.zeros(group.max() + 1, np.int64)
    rep[group] = np.arange(len(group))
    p = m.positions.astype(np.float64)
    return np.linalg.norm(p[rep[ue[:, 0]]] - p[rep[ue[:, 1]]], axis=1), counts


def length_by_multiplicity(m):
    lengths, counts = welded_edges(m)
    return {int(k): float(lengths[counts == k].sum()) for k in np.unique(counts)}


def welded_watertight(positions, faces):
    """trimesh's watertight test on the surface with vertices welded by exact position."""
    first, group = weld(positions)
    t = trimesh.Trimesh(np.asarray(positions)[first], group[np.asarray(faces, np.int64)], process=False)
    return t.is_watertight and t.is_winding_consistent


def min_angle(m):
    p = m.positions.astype(np.float64)
    tri = p[m.faces]
    ang = []
    for k in range(3):
        u, v = tri[:, (k + 1) % 3] - tri[:, k], tri[:, (k + 2) % 3] - tri[:, k]
        cos = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        ang.append(np.arccos(np.clip(cos, -1, 1)))
    return float(np.min(ang))


CASES = [(ground, 0.7), (ground, 0.05), (stretched_sphere, 0.5), (stretched_sphere, 0.9),
         (spiky_sphere, 0.45), (spiky_sphere, 0.2), (hard_box, 1.5), (hard_box, 0.3),
         (turned_hard_box, 1.5), (turned_hard_box, 0.3)]


# ---------------------------------------------------------------- tests

@pytest.mark.parametrize("make,max_edge", CASES)
def test_no_edge_is_longer_and_the_surface_is_kept(make, max_edge):
    m = make()
    out = refine_mesh(m, max_edge)
    assert edge_lengths(out).max() <= max_edge
    assert out.triangle_count > m.triangle_count
    np.testing.assert_allclose(areas(out).sum(), areas(m).sum(), rtol=1e-6)
    assert np.all(areas(out) > 0)
    np.testing.assert_array_equal(out.bounds, m.bounds)
    # every new vertex lies on the input surface's edges, so the shape is the input's
    np.testing.assert_allclose(np.linalg.norm(out.normals, axis=1), 1.0, atol=1e-6)
    # longest-edge bisection does not make slivers: Rivara's bound, half the smallest angle
    assert min_angle(out) >= 0.5 * min_angle(m) - 1e-9


@pytest.mark.parametrize("make,max_edge", CASES)
def test_no_t_junctions(make, max_edge):
    """Welded edges keep their multiplicity: boundary edges stay on the boundary (same total
    length), interior ones stay shared by exactly two faces; closed stays closed."""
    m = make()
    out = refine_mesh(m, max_edge)
    before, after = length_by_multiplicity(m), length_by_multiplicity(out)
    assert max(before) <= 2 and max(after) <= 2  # these inputs are edge-manifold
    assert set(after) == set(before)
    np.testing.assert_allclose(after.get(1, 0.0), before.get(1, 0.0), rtol=1e-9)
    assert after[2] > before[2]
    if m.closed:  # one index per position: the vertex-index edges pair up too
        assert out.closed
    if 1 not in before:
        assert welded_watertight(out.positions, out.faces)


@pytest.mark.parametrize("make,max_edge", [(hard_box, 1.5), (hard_box, 0.3), (turned_hard_box, 1.5),
                                           (turned_hard_box, 0.3), (stretched_sphere, 0.5), (spiky_sphere, 0.2)])
def test_displaced_snow_does_not_crack(make, max_edge):
    """Vertices at one position move together along their welded normals (as the export
    does): a closed input refined non-uniformly stays a closed, consistently wound solid."""
    m = make()
    out = refine_mesh(m, max_edge)
    assert out.triangle_count > m.triangle_count
    offset = weld_offsets(out.positions, out.normals.astype(np.float64), np.ones(len(out.positions)))
    lifted = out.positions + 0.1 * offset
    assert welded_watertight(lifted, out.faces)
    assert trimesh.Trimesh(*_welded(lifted, out.faces), process=False).volume > \
        trimesh.Trimesh(*_welded(out.positions, out.faces), process=False).volume


def _welded(positions, faces):
    first, group = weld(positions)
    return np.asarray(positions)[first], group[np.asarray(faces, np.int64)]


def test_a_hard_edged_box_keeps_its_hard_edges():
    """Each side keeps its own vertices: every vertex's normal is its side's, and the sides
    of a long edge are split together, at bit-identical positions."""
    m = hard_box()
    out = refine_mesh(m, 1.5)  # the 4 x 1 m sides split, the 1 x 1 m ends do not
    face_n = np.cross(*(out.positions[out.faces[:, k]].astype(np.float64) - out.positions[out.faces[:, 0]]
                        for k in (1, 2)))
    face_n /= np.linalg.norm(face_n, axis=1, keepdims=True)
    for k in range(3):
        np.testing.assert_allclose(out.normals[out.faces[:, k]], face_n, atol=1e-6)
    # no vertex is shared between sides: the hard edges are still split
    side = np.round(face_n).astype(np.int64) @ [1, 3, 9]
    owner = np.full(len(out.positions), 99)
    for k in range(3):
        owner[out.faces[:, k]] = side
    for k in range(3):
        assert np.all(owner[out.faces[:, k]] == side)
    # a midpoint on a long hard edge exists once per side, at the same position
    p = out.positions[len(m.positions):]
    on_rim = (np.abs(np.abs(p[:, 1]) - 0.5) < 1e-7) & (np.abs(np.abs(p[:, 2]) - 0.5) < 1e-7)
    _, count = np.unique(p[on_rim], axis=0, return_counts=True)
    assert len(count) > 0 and np.all(count == 2)
    assert welded_watertight(out.positions, out.faces)


@pytest.mark.parametrize("make,max_edge", CASES)
def test_faces_not_split_stay_bit_identical(make, max_edge):
    m = make()
    out = refine_mesh(m, max_edge)
    n = len(m.positions)
    for name in ("positions", "normals", "colors"):
        np.testing.assert_array_equal(getattr(out, name)[:n], getattr(m, name))
    keep = (edge_lengths(m) <= max_edge).all(axis=1)
    old_only = (out.faces < n).all(axis=1)  # every split face's children use a new vertex
    np.testing.assert_array_equal(out.faces[old_only], m.faces[keep])  # same order and winding


def test_order_of_faces_follows_their_source():
    """Output faces are in the order of the input faces they come from: the faces before a
    kept one cover exactly the input faces before it."""
    m = stretched_sphere()
    out = refine_mesh(m, 0.9)
    keep = np.flatnonzero((edge_lengths(m) <= 0.9).all(axis=1))
    assert 0 < len(keep) < m.triangle_count
    rows = np.flatnonzero((out.faces < len(m.positions)).all(axis=1))
    before_in = np.concatenate([[0.0], np.cumsum(areas(m))])[keep]
    before_out = np.concatenate([[0.0], np.cumsum(areas(out))])[rows]
    np.testing.assert_allclose(before_out, before_in, rtol=1e-6)


def test_split_faces_keep_their_parents_winding():
    for make, max_edge in CASES:
        m = make()
        out = refine_mesh(m, max_edge)
        if m.closed:
            assert out.closed  # outward-wound everywhere, or closed would be False
        # normals of children point the way their vertex normals do
        p = out.positions.astype(np.float64)
        f = out.faces
        fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
        vn = out.normals[f].astype(np.float64).sum(axis=1)
        assert np.all(np.einsum("ij,ij->i", fn, vn) > 0), make.__name__


def test_attributes_are_interpolated_at_midpoints():
    """One round of splits (max edge just under the longest): every new vertex is the mean
    of the two ends of an edge of the input in position, colour and UV, and their normals'
    renormalised mean; an edge at a seam gets one midpoint per side."""
    m = hard_box((2.0, 1.0, 1.0), rng=np.random.default_rng(0))
    out = refine_mesh(m, 2.1)  # only the 2.24 m diagonals of the 2 x 1 m sides split
    n = len(m.positions)
    assert len(out.positions) > n
    f = m.faces.astype(np.int64)
    i, j = f.ravel(), f[:, [1, 2, 0]].ravel()
    want = {}
    for a, b in zip(i, j):
        lo, hi = min(a, b), max(a, b)
        p = (0.5 * (m.positions[lo].astype(np.float64) + m.positions[hi])).astype(np.float32)
        nrm = m.normals[lo].astype(np.float64) + m.normals[hi]
        want.setdefault(p.tobytes(), []).append(np.concatenate([
            (0.5 * (m.colors[lo].astype(np.float64) + m.colors[hi])).astype(np.float32),
            (0.5 * (m.uvs[lo].astype(np.float64) + m.uvs[hi])).astype(np.float32),
            (nrm / np.linalg.norm(nrm)).astype(np.float32)]))
    for v in range(n, len(out.positions)):
        cands = want[out.positions[v].tobytes()]
        got = np.concatenate([out.colors[v], out.uvs[v], out.normals[v]])
        assert any(np.array_equal(got, c) for c in cands), v
    assert out.texture is None and out.name == m.name


def test_a_uv_seam_splits_on_both_sides_with_each_sides_uvs():
    """Two triangles meeting on their long edge, with split vertices there (different UVs):
    the edge is split on both sides, at one position, each midpoint with its side's UV."""
    p = [[0, 0, 0], [2, 0, 2], [2, 0, 0], [0, 0, 0], [2, 0, 2], [0, 0, 2]]
    uv = [[0, 0], [1, 1], [1, 0], [0.5, 0.5], [0.9, 0.9], [0, 1]]
    tex = np.full((2, 2, 4), 255, np.uint8)
    m = Mesh(p, [[0, 1, 2], [3, 5, 4]], uvs=uv, texture=tex, alpha_cutoff=0.5, double_sided=True, name="seam")
    out = refine_mesh(m, 2.5)  # only the 2.83 m diagonal is longer
    assert out.triangle_count == 4 and len(out.positions) == 8
    np.testing.assert_array_equal(out.positions[6], out.positions[7])
    np.testing.assert_array_equal(out.positions[6], [1, 0, 1])
    np.testing.assert_allclose(sorted(map(tuple, out.uvs[6:])), [(0.5, 0.5), (0.7, 0.7)], atol=1e-7)
    assert welded_edges(out)[1].max() == 2  # the seam's halves are each shared by 2 faces
    assert out.texture is tex and out.alpha_cutoff == 0.5 and out.double_sided


def test_the_target_scene_refines_only_the_ground_and_quickly():
    """6 m ground + 16k sphere + 15.7k torus at 5 cm edges, as three meshes and as one: the
    two models keep their triangles, the ground gets half what a uniform 1-to-4 split gives."""
    g, s, t = target_parts()
    assert edge_lengths(s).max() < TARGET_EDGE_M and edge_lengths(t).max() < TARGET_EDGE_M
    start = time.perf_counter()
    scene = subdivide(Scene([g, s, t]), TARGET_EDGE_M)
    one = subdivide(Scene([merge([g, s, t])]), TARGET_EDGE_M).meshes[0]
    assert time.perf_counter() - start < TARGET_SECONDS
    fine_g, fine_s, fine_t = scene.meshes
    assert fine_s is s and fine_t is t  # nothing to split: the same objects
    assert fine_g.triangle_count <= UNIFORM_GROUND_TRIANGLES // 2
    assert edge_lengths(fine_g).max() <= TARGET_EDGE_M
    assert one.triangle_count == fine_g.triangle_count + s.triangle_count + t.triangle_count
    n = len(g.positions)  # the models' faces, still there as they were (shifted by the ground's)
    models = one.faces[(one.faces >= n).all(axis=1) & (one.faces < n + len(s.positions) + len(t.positions)).all(axis=1)]
    np.testing.assert_array_equal(models[-t.triangle_count:], t.faces + n + len(s.positions))


def test_guard_fires_before_allocating_and_names_the_mesh():
    big = ground(1000.0)
    start = time.perf_counter()
    with pytest.raises(InputError) as e:
        subdivide(Scene([big], source="huge.glb"), 0.01)
    assert time.perf_counter() - start < 0.5
    msg = str(e.value)
    assert "huge.glb" in msg and "'ground'" in msg and f"{MAX_SUBDIVIDED_TRIANGLES:,}" in msg
    # a limit the coordinates cannot resolve is one error, not a long loop
    far = Mesh(ground(4.0).positions + np.float32([1e7, 0, 0]), ground().faces, name="far")  # 1 m steps
    start = time.perf_counter()
    with pytest.raises(InputError, match="float32 resolution"):
        subdivide(Scene([far], source="far.glb"), 0.5)
    assert time.perf_counter() - start < 0.5


def test_nothing_to_split_and_bad_limits():
    m = stretched_sphere()
    scene = Scene([m])
    out = subdivide(scene, 10.0)
    assert out is not scene and out.meshes[0] is m
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError):
            subdivide(scene, bad)


@pytest.mark.skipif(not (SCENES / "bunny_stanford_16k.ply").is_file(), reason="../shared/scenes is not there")
def test_the_bunny_refines_without_new_cracks():
    """The 16k Stanford bunny has boundary and non-manifold edges: refined where its edges
    are long, every kind of edge keeps its length (none turns into a crack). Its 87 doubled
    faces are dropped first: a doubled face's new inner edges are rightly shared by 4."""
    from snowcover import load

    m = load(SCENES / "bunny_stanford_16k.ply").meshes[0]
    _, once = np.unique(np.sort(weld(m.positions)[1][m.faces], axis=1), axis=0, return_index=True)
    m = Mesh(m.positions, m.faces[np.sort(once)], normals=m.normals, name="bunny")
    lengths = edge_lengths(m)
    max_edge = float(np.quantile(lengths, 0.9))
    out = refine_mesh(m, max_edge)
    assert edge_lengths(out).max() <= max_edge
    keep = (lengths <= max_edge).all(axis=1)
    assert out.triangle_count < m.triangle_count + 4 * (~keep).sum()
    before, after = length_by_multiplicity(m), length_by_multiplicity(out)
    assert set(before) == set(after) and max(before) > 2
    for k in before:
        if k != 2:
            np.testing.assert_allclose(after[k], before[k], rtol=1e-6)
    assert after[2] > before[2]


@pytest.mark.parametrize("shared", [False, True], ids=["no shared positions", "hard edges shared"])
def test_weld_offsets_are_the_gathered_ones_bit_for_bit(shared):
    """Where no two vertices share a position each is its own group, and weld_offsets skips
    the gathering: the offsets are the same bits as the general way's, which the same groups
    numbered from 1 (group 0 left empty) take."""
    m = hard_box() if shared else trimesh_sphere()
    group = weld(m.positions)[1]
    assert (group.max() + 1 < len(group)) == shared
    rng = np.random.default_rng(11)
    normals = m.normals.astype(np.float64)
    for snow in (rng.random(len(group)), np.where(rng.random(len(group)) < 0.4, 0.0, rng.random(len(group)))):
        np.testing.assert_array_equal(weld_offsets(m.positions, normals, snow, group),
                                      weld_offsets(m.positions, normals, snow, group + 1))


def trimesh_sphere():
    s = trimesh.creation.icosphere(subdivisions=3)
    return Mesh(s.vertices, s.faces, s.vertex_normals)
