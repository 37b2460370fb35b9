"""The export: the snowy mesh written as GLB, PLY or OBJ with the snow amount, the displaced
surface's normals, its colours and its up axis; the snow-only layer, a closed solid; the
export at an instant of a snowfall. (Baking into textures: test_export_bake.py; what Blender
and the glTF validator make of the files: test_clients.py.)"""

import numpy as np
import pytest
import trimesh

from helpers import RATE, THICK, paper_thickness, run
from helpers import blender_obj as _blender_obj, quiet_toml as _quiet_toml, street_files as _street_files
from helpers import three_objects as _three_objects
from snowcover import Mesh, Scene, demo_scene
from snowcover.cli import main
from snowcover.demo import slope_scene, table_scene
from snowcover.export import export, snow_layer
from snowcover.geometry.refine import subdivide

#: The paper's thickness (§3.3) everywhere: its fixed ring, its f_inc, every part the same
#: depth (test_truth.py has the snow that slides and the depth a twig can carry).
SnowParams = paper_thickness


# --- the snowy mesh in each format ---------------------------------------------------------------
def _written(engine, scene, params):
    """The meshes an export of ``scene`` writes (snowy_meshes, each corner facing its face)."""
    from snowcover.export import face_facing_normals, snowy_meshes

    return [face_facing_normals(m) for m in snowy_meshes(engine, scene, params)]


@pytest.mark.parametrize("ext", ["glb", "ply"])
def test_export_round_trips_with_the_snow_attribute(renderer, fine_tables, tmp_path, ext):
    path = tmp_path / f"snowy.{ext}"
    export(renderer, fine_tables, path, SnowParams(thickness=THICK))
    loaded = trimesh.load(path, process=False, force="mesh")
    made = _written(renderer, fine_tables, SnowParams(thickness=THICK))
    count = sum(len(m.positions) for m in made)  # (the surface's vertices, and the skirts' own)
    assert len(loaded.vertices) == count >= fine_tables.vertex_count
    assert np.all(np.isfinite(loaded.vertices))
    if ext == "glb":
        snow = loaded.vertex_attributes["_snow"]
    else:
        snow = loaded.metadata["_ply_raw"]["vertex"]["data"]["snow"]
    snow = np.asarray(snow).ravel()
    assert len(snow) == count and 0.0 <= snow.min() and snow.max() <= 1.0
    assert snow.max() > 0.9 and snow.min() == 0.0
    # snowy vertices are white-ish, bare ones keep the ground's colour
    if ext == "glb":  # each mesh its material and COLOR_0, so read them mesh by mesh
        scene = trimesh.load(path, process=False, force="scene")
        colours = np.concatenate([_colours(g) for g in scene.geometry.values()])[:, :3].astype(int)
        snow = np.concatenate([np.asarray(g.vertex_attributes["_snow"]).ravel() for g in scene.geometry.values()])
    else:
        colours = _colours(loaded)[:, :3].astype(int)
    assert colours[snow > 0.99].min() > 200
    ys = loaded.vertices[:, 1]
    assert ys.max() == pytest.approx(1.1 + THICK, abs=1e-4)


@pytest.mark.parametrize("ext", ["glb", "ply"])
def test_exported_colours_come_back_as_they_went_in(renderer, fine_tables, tmp_path, ext):
    """glTF colours are linear, PLY's sRGB bytes: either way a bare vertex keeps its colour."""
    from snowcover import load

    path = tmp_path / f"c.{ext}"
    export(renderer, fine_tables, path, SnowParams(thickness=THICK))
    back = load(path)
    made = _written(renderer, fine_tables, SnowParams(thickness=THICK))
    surface = renderer.engine.snow_surface(fine_tables, SnowParams(thickness=THICK))
    if ext == "glb":  # one mesh per input mesh, by name
        by_name = {m.name: m for m in back.meshes}
        colours = np.concatenate([by_name[m.name].colors[:len(s.positions)] for m, s in zip(made, surface.meshes)])
    else:
        colours = np.concatenate([m.colors for m in back.meshes])
        colours = np.concatenate([c[:len(s.positions)] for c, s in zip(
            np.split(colours, np.cumsum([len(m.positions) for m in made])[:-1]), surface.meshes)])
    snow = np.concatenate([m.snow[:len(s.positions)] for m, s in zip(made, surface.meshes)])
    want = np.concatenate([m.colors for m in surface.meshes])
    bare = snow == 0.0
    assert bare.sum() > 50
    np.testing.assert_allclose(colours[bare, :3], want[bare, :3], atol=0.012)


def test_export_obj_writes_colours(renderer, fine_tables, tmp_path):
    path = tmp_path / "snowy.obj"
    export(renderer, fine_tables, path, SnowParams(thickness=THICK))
    loaded = trimesh.load(path, process=False, force="mesh")
    made = _written(renderer, fine_tables, SnowParams(thickness=THICK))
    assert np.all(np.isfinite(loaded.vertices)) and len(loaded.faces) == sum(len(m.faces) for m in made)
    assert len(loaded.faces) > fine_tables.triangle_count  # (the table top's skirts close its step)
    # the colours are in the file (OBJ's "v x y z r g b"), snowy white and bare ground green
    rows = [line.split() for line in path.read_text().splitlines() if line.startswith("v ")]
    assert len(rows) == len(loaded.vertices) and all(len(r) == 7 for r in rows)
    rgb = np.array([[float(c) for c in r[4:7]] for r in rows])
    snow = np.concatenate([m.snow for m in made])
    assert rgb[snow > 0.99].min() > 0.8
    assert rgb[snow == 0.0, 1].mean() > rgb[snow == 0.0, 2].mean() + 0.1  # green ground


@pytest.mark.parametrize("ext", ["glb", "ply", "obj"])
def test_export_writes_the_displaced_surfaces_normals_and_double_sidedness(renderer, fine_tables, tmp_path, ext):
    """Normals so smooth models stay smooth in other tools, from the displaced faces (a
    table top's rim tilts outward where its snow thins); two-sided meshes say so in glTF."""
    import json
    import struct

    from snowcover.scene import vertex_normals

    card = Mesh([[-1, 2, -1], [1, 2, -1], [1, 2, 1], [-1, 2, 1]], [[0, 2, 1], [0, 3, 2]],
                double_sided=True, name="card")
    scene = Scene([*fine_tables.meshes, card])
    path = tmp_path / f"snowy.{ext}"
    export(renderer, scene, path, SnowParams(thickness=THICK))
    loaded = trimesh.load(path, process=False, force="mesh")
    raw = path.read_bytes()
    if ext == "obj":  # the normals are in the file, not computed on load
        assert sum(line.startswith("vn ") for line in path.read_text().splitlines()) == len(loaded.vertices)
    elif ext == "ply":
        assert b"property float nx" in raw[:1000]
    else:
        doc = json.loads(raw[20:20 + struct.unpack("<I", raw[12:16])[0]])
        assert all("NORMAL" in p["attributes"] for m in doc["meshes"] for p in m["primitives"])
    expected = vertex_normals(loaded.vertices.astype(np.float32), loaded.faces.astype(np.uint32))
    assert np.mean(np.sum(loaded.vertex_normals * expected, axis=1) > 0.999) > 0.99
    flat = vertex_normals(np.asarray(fine_tables.meshes[0].positions), fine_tables.meshes[0].faces)
    assert not np.allclose(loaded.vertex_normals[: len(flat)], flat, atol=1e-3)  # the displaced ones
    if ext == "glb":
        sided = {m["name"]: doc["materials"][m["primitives"][0]["material"]].get("doubleSided", False)
                 if "material" in m["primitives"][0] else False for m in doc["meshes"]}
        assert sided["card"] is True and not any(v for k, v in sided.items() if k != "card")


def test_exported_normals_stay_smooth_across_a_uv_seam_and_hard_at_an_edge(renderer, tmp_path):
    """A sphere cut along a UV seam (vertices doubled there, same normals) exports one normal
    per seam point; a box's split corners keep one normal per face."""
    from snowcover.export import snowy_meshes

    sphere = trimesh.creation.icosphere(3)
    v, f, n = np.asarray(sphere.vertices), np.asarray(sphere.faces), np.asarray(sphere.vertex_normals)
    east = v[f].mean(axis=1)[:, 0] > 0  # the east half's faces get their own copies of its vertices
    f = f.copy()
    f[east] += len(v)
    s = Mesh(np.concatenate([v, v]) + (0, 1.5, 0), f, normals=np.concatenate([n, n]), name="sphere")
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    box.unmerge_vertices()
    b = Mesh(np.asarray(box.vertices) + (3, 0.5, 0), np.asarray(box.faces), name="box")
    scene = Scene([s, b])
    sphere_out, box_out = snowy_meshes(renderer, scene, SnowParams(thickness=0.05, map_size=512))
    from snowcover.scene import weld

    _, at = weld(s.positions)
    used = np.zeros(len(s.positions), bool)
    used[s.faces.ravel()] = True
    seam = used & (np.bincount(at[used], minlength=at.max() + 1)[at] > 1)  # points two used vertices hold
    assert seam.sum() > 10
    for g in np.unique(at[seam]):
        same = np.nonzero(at == g)[0]
        if np.allclose(s.normals[same], s.normals[same[0]], atol=1e-6):
            np.testing.assert_allclose(sphere_out.normals[same], np.repeat(sphere_out.normals[same[:1]], len(same), 0),
                                       atol=1e-6)
    _, corner = weld(b.positions)
    for g in np.unique(corner):
        same = np.nonzero(corner == g)[0]
        assert len(same) >= 3
        # the three faces' normals stay apart: one per face direction
        assert np.min(np.abs(box_out.normals[same] @ box_out.normals[same].T)[~np.eye(len(same), dtype=bool)]) < 0.5


@pytest.mark.gl
def test_export_keeps_a_z_up_file_z_up(tmp_path, capsys):
    src = tmp_path / "zup.ply"
    box = trimesh.creation.box((1.0, 2.0, 3.0))  # tallest along z
    box.export(src)
    out = tmp_path / "out.ply"
    assert main(["export", str(src), "-o", str(out), "--up", "z"]) == 0
    back = trimesh.load(out, process=False)
    ext = back.bounds[1] - back.bounds[0]
    assert ext[2] > 3.0 and ext[1] < 2.5  # z is still the tall axis (plus the snow on top)
    # and +z is still up: the snow lies on the top face, whose corners alone moved, upwards
    # (the file has no normals, so the box is flat-shaded: each corner is split three ways,
    # and each side's copy moves by its own snow: the top's alone, a skirt closing the step)
    out_v = np.asarray(back.vertices)[:24]  # (the box's copies; the skirts' corners follow them)
    source = np.argmin(np.linalg.norm(out_v[:, None, :2] - np.asarray(box.vertices)[None, :, :2], axis=-1)
                       + 10 * np.abs(out_v[:, None, 2:] - np.asarray(box.vertices)[None, :, 2:])[..., 0], axis=1)
    moved = out_v - np.asarray(box.vertices)[source]
    top = np.asarray(box.vertices)[source, 2] > 1.4
    lifted = top & (moved[:, 2] > 1e-3)
    assert top.sum() == 12 and lifted.sum() == 4  # the top face's copies of its corners
    np.testing.assert_allclose(moved[lifted, :2], 0.0, atol=1e-6)  # straight up: the top is flat
    np.testing.assert_allclose(moved[~lifted], 0.0, atol=1e-6)
    assert len(back.faces) > 12  # and the step they rose by is closed by the skirts along the rim
    assert trimesh.Trimesh(back.vertices, back.faces).is_watertight  # (merged by position)


@pytest.mark.gl
def test_obj_objects_export_as_their_own_meshes(tmp_path):
    from snowcover.cli import main

    src = _blender_obj(tmp_path / "scene.obj", _three_objects())
    out = tmp_path / "snowy.glb"
    assert main(["export", str(src), "-o", str(out)]) == 0
    back = trimesh.load(out, force="scene", process=False)
    assert len(back.geometry) == 3
    assert sorted(back.geometry) == ["Ground", "Monkey", "Sphere"]


# --- the snow-only layer -------------------------------------------------------------------------
@pytest.mark.parametrize("make", [lambda: subdivide(table_scene(), 0.2), lambda: subdivide(slope_scene(35), 0.25),
                                  demo_scene])
def test_snow_only_is_a_closed_solid(renderer, make):
    scene = make()
    params = SnowParams(thickness=THICK)
    snow = renderer.engine.vertex_snow(scene, params)
    solids = 0
    for m, vs in zip(renderer.engine.snow_surface(scene, params).meshes, snow):
        layer = snow_layer(m, vs, THICK, params.snow_color, m.name)
        if layer is None:
            continue
        t = trimesh.Trimesh(layer.positions, layer.faces, process=False)
        if not _edge_manifold(m):
            continue
        assert t.is_watertight and t.is_winding_consistent, m.name
        assert t.volume > 0, m.name
        solids += 1
    assert solids >= 2


@pytest.mark.gl
def test_export_cli_snow_only_and_errors(tmp_path, capsys):
    src = tmp_path / "tables.ply"
    s = subdivide(table_scene(), 0.25)
    trimesh.util.concatenate([trimesh.Trimesh(m.positions, m.faces, process=False) for m in s.meshes]).export(src)
    out = tmp_path / "layer.glb"
    assert main(["export", str(src), "-o", str(out), "--snow-only"]) == 0
    t = trimesh.load(out, force="mesh")
    assert t.is_watertight
    assert main(["export", str(src), "-o", str(tmp_path / "x.stl")]) == 2
    assert "unsupported output type" in capsys.readouterr().err
    assert main(["export", str(src), "-o", str(tmp_path / "y.glb"), "--max-edge", "0"]) == 2
    assert not (tmp_path / "y.glb").exists()
    capsys.readouterr()
    for setting, cause in (('displacement = "off"', "displacement is off"), ("thickness = 0", "thickness is 0")):
        (tmp_path / "flat.toml").write_text(setting + "\n")
        assert main(["export", str(src), "-o", str(tmp_path / "z.glb"), "--snow-only",
                     "--params", str(tmp_path / "flat.toml")]) == 2
        err = capsys.readouterr().err
        assert "z.glb" in err and cause in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "z.glb").exists()


@pytest.mark.gl
def test_snow_only_says_when_the_solid_is_not_closed(capsys, tmp_path):
    """A scan-like flaw: a triangle stored twice, so its edges have three or four faces; the
    layer cannot be closed there, and the export says so (and still writes it)."""
    x = np.linspace(-2, 2, 9)
    gx, gz = np.meshgrid(x, x, indexing="ij")
    v = np.column_stack([gx.ravel(), np.zeros(gx.size), gz.ravel()])
    i = (np.arange(8)[:, None] * 9 + np.arange(8)[None, :]).ravel()
    faces = np.concatenate([np.stack([i, i + 1, i + 9], 1), np.stack([i + 1, i + 10, i + 9], 1)])
    faces = np.concatenate([faces, faces[20:21]])
    scene = tmp_path / "scan.ply"
    trimesh.Trimesh(v, faces, process=False).export(scene)
    rc, out, err = run(capsys, "export", scene, "-o", tmp_path / "layer.glb", "--snow-only")
    assert rc == 0 and (tmp_path / "layer.glb").is_file()
    # the doubled triangle's three edges, on the layer's top and on its bottom
    assert "snow layer of mesh 'scan_snow' is not a closed solid: 6 open edges" in err
    box = tmp_path / "box.ply"
    trimesh.creation.box().subdivide().subdivide().export(box)
    rc, out, err = run(capsys, "export", box, "-o", tmp_path / "closed.glb", "--snow-only")
    assert rc == 0 and "not a closed solid" not in err


# --- at an instant of a snowfall -----------------------------------------------------------------
@pytest.mark.gl
def test_export_at_an_instant_puts_the_box_under_the_roof_with_its_snow(street, tmp_path):
    scene, tl = street
    src, timeline = _street_files(scene, tl, tmp_path)
    out = tmp_path / "snowy.glb"
    assert main(["export", str(src), "--timeline", str(timeline), "--at", "2.0", "-o", str(out),
                 "--params", _quiet_toml(tmp_path)]) == 0
    back = trimesh.load(out, force="scene", process=False)
    box = back.geometry["box"]
    lo, hi = box.bounds
    assert (lo[0] + hi[0]) / 2 == pytest.approx(3.0, abs=0.05)  # where the timeline put it
    # its top raised by r x 1 h: the snow it carried in, though under the roof the support
    # probe sees the roof and not the box (the room it had while the snow fell is kept)
    assert hi[1] - 1.0 == pytest.approx(RATE * 1.0, rel=0.15)
    snow = np.asarray(box.vertex_attributes["_snow"])
    assert snow.max() == pytest.approx(1.0)


# --- helpers -------------------------------------------------------------------------------------
def _edge_manifold(mesh) -> bool:
    _, inv = np.unique(mesh.positions, axis=0, return_inverse=True)
    f = inv.ravel()[mesh.faces]
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)[1].max() <= 2


def _colours(loaded) -> np.ndarray:
    """(n, 4) uint8 vertex colours of an export read back by trimesh: COLOR_0 beside a
    glTF material; a PLY's red, green, blue, alpha (trimesh takes its s, t, which carry the
    snow for Blender, for uvs and keeps the colours only in the raw data)."""
    visual = loaded.visual
    if hasattr(visual, "vertex_colors"):
        return np.asarray(visual.vertex_colors)
    if "color" in visual.vertex_attributes:
        return np.asarray(visual.vertex_attributes["color"])
    raw = loaded.metadata["_ply_raw"]["vertex"]["data"]
    return np.stack([np.asarray(raw[c]).ravel() for c in ("red", "green", "blue", "alpha")], axis=1)
