"""Helpers shared by several test files (the shared fixtures are in conftest.py): running the
command line, the paper's set-ups, files written and read back, snow in time, data sets."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np
import trimesh

import snowcover
from snowcover import Camera, Mesh, Scene, cli
from snowcover.demo import table_scene
from snowcover.geometry.refine import subdivide
from snowcover.snowfall.timeline import Timeline

# --- where things are ----------------------------------------------------------------------------
#: The repository, the tests' folder, the bad-input corpus, the golden images, and the shared
#: real meshes beside the checkout (tests that use them skip, by name, where they are absent).
TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
DATA = TESTS / "data"
GOLDEN = TESTS / "golden"
SHARED_SCENES = ROOT.parent / "shared" / "scenes"


# --- the command line --------------------------------------------------------------------------
CLI_SIZE = ("--size", "64x48")


def run(capsys, *argv):
    """Run the CLI in-process -> (exit status, stdout, stderr)."""
    rc = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def run_subprocess(*argv, env=None, cwd=None):
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "snowcover.cli", *map(str, argv)], capture_output=True,
                          text=True, env=full_env, cwd=cwd, timeout=120)


def assert_user_error(rc, err, output: Path, *needles):
    """Exit 2, one 'snowcover: error:' line naming every needle, no traceback, nothing written."""
    assert rc == cli.EXIT_USER_ERROR, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("snowcover: error:"), err
    for needle in needles:
        assert str(needle) in lines[0], (needle, err)
    assert not output.exists()
    folder = output.parent
    if folder.is_dir():
        stray = [p.name for p in folder.iterdir() if p.name.startswith(".")]
        assert not stray, f"temporary files left behind: {stray}"


# --- the paper's set-ups -----------------------------------------------------------------------
#: The paper's thickness (§3.3) everywhere: its fixed ring, its f_inc, every part the same
#: depth (test_truth.py has the snow that slides and the depth a twig can carry).
paper_thickness = partial(snowcover.SnowParams, rim="fixed", slide="paper", support="paper")
THICK = 0.2

#: §3-§4.1 on the surface itself, the paper's way: its fixed ring and its f_inc (test_truth.py
#: has the rim that follows the blocker and the snow that slides), and no displacement
#: (test_displace.py has it).
paper_surface = partial(snowcover.SnowParams, displacement="off", rim="fixed", slide="paper")
RENDER_SIZE = (160, 120)


def render(renderer, scene, params=None, size=RENDER_SIZE, control=None, **orbit):
    renderer.resize(size)
    cam = Camera.orbit(scene, aspect=size[0] / size[1], **orbit)
    return renderer.render(scene, cam, params or paper_surface(), control=control)


# --- scene files, written and read back -------------------------------------------------------
def box(extents=(1.0, 2.0, 3.0)):
    return trimesh.creation.box(extents=extents)


def write_file(path: Path, data: bytes | None) -> Path:
    """``data`` written to ``path``; a folder made there where ``data`` is None."""
    if data is None:
        path.mkdir()
    else:
        path.write_bytes(data)
    return path


def blender_obj(path: Path, parts: dict, material: str | None = "Material", statement: str = "o"):
    """An OBJ laid out as Blender writes one: a statement per object, global 1-based
    indices, normals and UVs per corner, one shared material."""
    lines = ["# made like Blender's OBJ exporter", "mtllib scene.mtl" if material else ""]
    (path.parent / "scene.mtl").write_text(f"newmtl {material}\nKd 0.8 0.8 0.8\n" if material else "")
    base = 0
    for name, mesh in parts.items():
        lines.append(f"{statement} {name}")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
        lines += [f"vn {x:.4f} {y:.4f} {z:.4f}" for x, y, z in mesh.vertex_normals]
        lines += [f"vt {u:.4f} {v:.4f}" for u, v in mesh.vertices[:, [0, 2]] * 0.1]
        lines += ["s 1"] + ([f"usemtl {material}"] if material else [])
        lines += ["f " + " ".join(f"{i}/{i}/{i}" for i in face + base + 1) for face in mesh.faces]
        base += len(mesh.vertices)
    path.write_text("\n".join(lines) + "\n")
    return path


def three_objects():
    ground = trimesh.Trimesh([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    sphere.apply_translation([0, 0.5, 0])
    monkey = trimesh.creation.capsule(height=0.5, radius=0.3)
    monkey.apply_translation([1.5, 0.6, 0])
    return {"Ground": ground, "Sphere": sphere, "Monkey": monkey}


def glb_json(path) -> dict:
    """The JSON chunk of a GLB file."""
    raw = Path(path).read_bytes()
    return json.loads(raw[20:20 + struct.unpack("<I", raw[12:16])[0]])


def baked_texture(glb: Path, mesh: str) -> Path:
    """The PNG of ``mesh``'s base-colour texture in a GLB, extracted to a file."""
    doc = glb_json(glb)
    raw = glb.read_bytes()
    blob = raw[20 + struct.unpack("<I", raw[12:16])[0] + 8:]
    m = next(x for x in doc["meshes"] if x["name"] == mesh)
    mat = doc["materials"][m["primitives"][0]["material"]]
    image = doc["images"][doc["textures"][mat["pbrMetallicRoughness"]["baseColorTexture"]["index"]]["source"]]
    view = doc["bufferViews"][image["bufferView"]]
    path = glb.with_name(f"{mesh}.png")
    path.write_bytes(blob[view.get("byteOffset", 0): view.get("byteOffset", 0) + view["byteLength"]])
    return path


def textured_scene(side=64):
    """A ground with a 'logo' texture (a red disc on white) and a table over it."""
    img = np.full((side, side, 4), 255, np.uint8)
    yy, xx = np.mgrid[:side, :side]
    img[(xx - side * 0.3) ** 2 + (yy - side * 0.6) ** 2 < (side * 0.15) ** 2] = [200, 20, 20, 255]
    g = 4.0
    ground = Mesh([[-g, 0, -g], [g, 0, -g], [g, 0, g], [-g, 0, g]], [[0, 2, 1], [0, 3, 2]],
                  uvs=[[0, 1], [1, 1], [1, 0], [0, 0]], texture=img, name="ground")
    table = table_scene().meshes[1]
    return subdivide(Scene([ground, table], source="<textured>"), 0.25), img


# --- snow in time ------------------------------------------------------------------------------
RATE, TAU = 0.05, 0.5  # m/h, h


def make_timeline(**extra) -> Timeline:
    return Timeline.from_dict({"duration_h": 2.0, "rate_m_per_h": RATE, "cover_h": TAU, "step_h": 0.02, **extra})


def street_files(scene, tl, folder):
    """The street scene (conftest.py's ``street``) as a GLB, and its timeline as a file."""
    path = folder / "street.glb"
    out = trimesh.Scene()
    for m in scene.meshes:
        t = trimesh.Trimesh(m.positions, m.faces, vertex_normals=m.normals, process=False)
        out.add_geometry(t, geom_name=m.name, node_name=m.name)
    out.export(path)
    timeline = folder / "t.toml"
    timeline.write_text(f"duration_h = 2.0\nrate_m_per_h = {RATE}\ncover_h = {TAU}\nstep_h = 0.05\n"
                        '[[move]]\nmesh = "box"\nkeys = [{t_h = 0.0, translate = [0, 0, 0]}, '
                        '{t_h = 1.0, translate = [0, 0, 0]}, {t_h = 1.1, translate = [6, 0, 0]}]\n'
                        "[[camera]]\nkeys = [{t_h = 0.0, azimuth = 0, elevation = 50}, {t_h = 2.0, azimuth = 90}]\n")
    return path, timeline


def quiet_toml(folder) -> str:
    p = folder / "quiet.toml"
    p.write_text("inclination_noise = 0.0\nexposure_noise = 0.0\n")
    return str(p)


# --- data sets ---------------------------------------------------------------------------------
DATASET_SIZE = [64, 48]


def dataset_scenes(folder: Path):
    """Two small scenes made in code: a box on a ground (PLY), a box and a slab (GLB)."""
    ground = trimesh.Trimesh([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    box.apply_translation([0, 0.5, 0])
    trimesh.util.concatenate([ground.subdivide().subdivide(), box]).export(folder / "yard.ply")
    slab = trimesh.creation.box(extents=(2.0, 0.1, 2.0))
    slab.apply_translation([0, 1.2, 0])
    scene = trimesh.Scene()
    scene.add_geometry(ground.subdivide().subdivide(), geom_name="ground")
    scene.add_geometry(slab, geom_name="slab")
    scene.export(folder / "table.glb")


def dataset_spec(folder: Path, count=6, extra="", scenes='["*.glb", "yard.ply"]', out="set") -> Path:
    dataset_scenes(folder)
    path = folder / "spec.toml"
    path.write_text(f'out = "{out}"\nseed = 7\nsize = {DATASET_SIZE}\ncount = {count}\nscenes = {scenes}\n'
                    "[camera]\nazimuth = [0, 360]\nelevation = [15, 45]\nfov = [40, 60]\n"
                    "[snow]\nring_radius = [0.05, 0.2]\ndirection_tilt_deg = [0, 20]\nmap_size = 512\n" + extra)
    return path


def cv_look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(4, 4) camera-to-world in OpenCV camera axes (columns: right, down, forward), a
    camera at ``eye`` looking at ``target`` without roll about ``up`` (world axes)."""
    eye = np.asarray(eye, float)
    f = np.asarray(target, float) - eye
    f /= np.linalg.norm(f)
    right = np.cross(f, up)
    right /= np.linalg.norm(right)
    m = np.eye(4)
    m[:3, :3] = np.stack([right, np.cross(f, right), f], axis=1)
    m[:3, 3] = eye
    return m


def mesh_and_photo_paths(renderer, scene, camera_to_world, K, size, params, **make_kw):
    """A scene drawn two ways from one pose: by the mesh path with a PhotoCamera (the truth;
    its depth along the axis is an RGB-D photo of the scene, its plain picture the photo), and
    by the photo path from that RGB-D with the true up (``shot.make`` with ``make_kw``, its
    seams filled as the command does). K: (3, 3) pixels; size: (w, h). Returns (truth, got),
    two Frames of ``size`` (the renderer is resized to it)."""
    from snowcover.photo.camera import PhotoCamera
    from snowcover.photo.composite import fill_seams
    from snowcover.photo.shot import make

    m = np.asarray(camera_to_world, dtype=np.float64)
    cam = PhotoCamera.from_pose(K, size, m)
    renderer.resize(size)
    truth = renderer.render(scene, cam, params)
    photo = renderer.image(scene, cam, params, snow=False)
    shot = make(photo, np.where(truth.mask, truth.depth, np.nan), K, m[:3, :3].T @ np.array([0.0, 1.0, 0.0]),
                **make_kw)
    got = fill_seams(renderer.render(shot.scene, shot.camera, params), shot.depth, shot.stride)
    return truth, got
