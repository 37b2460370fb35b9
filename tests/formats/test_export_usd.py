"""export to USD (.usd, .usda, .usdc, .usdz) through usd-core: each mesh a UsdGeom.Mesh with
its points, normals, displayColor and snow primvar, equal to the GLB export of the same
scene; its UsdPreviewSurface material bound; the stage's upAxis, metersPerUnit and default
prim; baked textures beside the file or in the package; cut-outs; snow layers; what USD's
own ComplianceChecker says (ARKit's rules too for .usdz); and failures that leave nothing."""

from __future__ import annotations

import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image
from pxr import Usd, UsdGeom, UsdShade  # usd-core: the 'usd' extra (make installs it)

from helpers import THICK, assert_user_error, baked_texture, paper_thickness, run, textured_scene
from snowcover import Mesh, Scene
from snowcover.demo import table_scene
from snowcover.errors import OutputError
from snowcover.export import export
from snowcover.formats import usd
from snowcover.scene import Z_UP_TO_Y_UP


PARAMS = paper_thickness(thickness=THICK)
#: GLB's COLOR_0 is 8-bit: a colour read back from it is within half a step of 1/255.
COLOUR_STEP = 1.0 / 255.0
#: A baked texel with less coverage than this (8-bit, of 255) is bare.
BARE = 13


def _open(path) -> Usd.Stage:
    stage = Usd.Stage.Open(str(path))
    assert stage, path
    return stage


def _mesh(stage, name: str) -> dict:
    """A Mesh prim under /World read back: arrays as numpy, primvars by name."""
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(f"/World/{name}"))
    assert mesh, name
    primvars = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    snow = primvars.GetPrimvar("snow")
    colour = mesh.GetDisplayColorPrimvar()
    assert snow.GetInterpolation() == colour.GetInterpolation() == UsdGeom.Tokens.vertex
    assert mesh.GetNormalsInterpolation() == UsdGeom.Tokens.vertex
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
    assert np.all(counts == 3)
    return {"points": np.array(mesh.GetPointsAttr().Get()), "normals": np.array(mesh.GetNormalsAttr().Get()),
            "faces": np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3),
            "snow": np.array(snow.Get()), "colour": np.array(colour.Get()), "prim": mesh.GetPrim(), "stage": stage,
            "st": primvars.GetPrimvar("st"), "double_sided": mesh.GetDoubleSidedAttr().Get(),
            "subdivision": mesh.GetSubdivisionSchemeAttr().Get()}


def _surface(prim) -> tuple:
    """(bound material, its UsdPreviewSurface shader) of a mesh prim."""
    material = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
    assert material, prim.GetPath()
    shader = material.ComputeSurfaceSource()[0]
    assert shader.GetShaderId() == "UsdPreviewSurface"
    return material, shader


def _source(shader, name: str):
    """(id of the shader feeding input ``name``, the output's name, that shader)."""
    source, output, _ = shader.GetInput(name).GetConnectedSource()
    upstream = UsdShade.Shader(source.GetPrim())
    return upstream.GetShaderId(), output, upstream


def _compliance(path, arkit: bool = False) -> list:
    """USD's ComplianceChecker on ``path``: its errors and failed checks (deprecated in
    usd-core 26, in favour of the validation framework, and still shipped)."""
    from pxr.UsdUtils.complianceChecker import ComplianceChecker

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        checker = ComplianceChecker(arkit=arkit)
    checker.CheckCompliance(str(path))
    return checker.GetErrors() + checker.GetFailedChecks()


@pytest.fixture(scope="module")
def tables_usd(r, tmp_path_factory):
    """The table scene exported as .usda and, for comparison, .glb."""
    folder = tmp_path_factory.mktemp("usd")
    scene = table_scene()
    for ext in ("usda", "glb"):
        export(r, scene, folder / f"snowy.{ext}", PARAMS)
    return scene, folder / "snowy.usda", folder / "snowy.glb"


def test_each_mesh_is_the_glb_exports_mesh_with_its_snow_normals_and_colours(r, tables_usd):
    scene, path, glb = tables_usd
    stage = _open(path)
    glb_meshes = trimesh.load(glb, force="scene", process=False).geometry
    snow = r.engine.vertex_snow(scene, PARAMS)
    for m, vs in zip(scene.meshes, snow):
        got, want = _mesh(stage, m.name), glb_meshes[m.name]
        np.testing.assert_allclose(got["points"], want.vertices, atol=1e-6)
        np.testing.assert_array_equal(got["faces"], want.faces)
        np.testing.assert_allclose(got["normals"], want.vertex_normals, atol=1e-5)
        np.testing.assert_allclose(got["snow"], np.asarray(want.vertex_attributes["_snow"]).ravel(), atol=1e-7)
        np.testing.assert_allclose(got["snow"][:len(vs.snow)], vs.snow, atol=1e-7)  # the export's per-vertex f_p
        glb_colour = np.asarray(want.visual.vertex_attributes["color"])[:, :3] / 255.0  # linear, as USD's
        np.testing.assert_allclose(got["colour"], glb_colour, atol=COLOUR_STEP)
        assert got["subdivision"] == UsdGeom.Tokens.none and got["double_sided"] is False
    ground = _mesh(stage, "ground")
    assert ground["snow"].min() == 0.0 and ground["snow"].max() == 1.0  # the shadow, and open sky
    assert ground["colour"][ground["snow"] == 1.0].min() > 0.9  # snowy: the snow's colour


def test_the_stage_says_its_axes_units_and_default_prim(tables_usd):
    stage = _open(tables_usd[1])
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == "/World"
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert [p.GetName() for p in meshes] == ["ground", "table_top"]
    assert all(p.GetParent().GetPath() == "/World" for p in meshes)


def test_every_mesh_is_bound_to_a_preview_surface_reading_its_display_colour(tables_usd):
    stage = _open(tables_usd[1])
    for name in ("ground", "table_top"):
        material, shader = _surface(_mesh(stage, name)["prim"])
        assert material.GetPath() == f"/World/Materials/{name}"
        reader, output, upstream = _source(shader, "diffuseColor")
        assert (reader, output) == ("UsdPrimvarReader_float3", "result")
        assert upstream.GetInput("varname").Get() == "displayColor"
        assert shader.GetInput("metallic").Get() == 0.0 and shader.GetInput("roughness").Get() == pytest.approx(0.85)
        assert not shader.GetInput("opacity")  # opaque: nothing cut out


def test_names_become_valid_unique_prims_and_keep_their_own_as_display_names(r, tmp_path):
    quad = ([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]], [[0, 2, 1], [0, 3, 2]])
    names = ["table top", "table top", "3 legs", "Materials", "table_top"]
    scene = Scene([Mesh(*quad, name=n) for n in names], source="<names>")
    out = tmp_path / "names.usdc"
    export(r, scene, out, PARAMS)
    stage = _open(out)
    prims = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert [p.GetName() for p in prims] == ["table_top", "table_top_1", "__legs", "Materials_1", "table_top_2"]
    assert [p.GetDisplayName() for p in prims] == ["table top", "table top", "3 legs", "Materials", "table_top"]
    assert len({str(_surface(p)[0].GetPath()) for p in prims}) == len(names)  # a material each
    assert _compliance(out) == []


@pytest.mark.parametrize("ext", ["usda", "usdc", "usd", "usdz"])
def test_usds_compliance_checker_finds_nothing_wrong(r, tmp_path, ext):
    out = tmp_path / f"snowy.{ext}"
    export(r, table_scene(), out, PARAMS)
    assert _compliance(out) == []
    if ext == "usdz":  # and ARKit's rules (a .usdc root layer, y up, core shaders)
        assert _compliance(out, arkit=True) == []
        assert zipfile.ZipFile(out).namelist() == ["snowy.usdc"]
    if ext in ("usd", "usdc"):
        assert out.read_bytes()[:8] == b"PXR-USDC"  # binary crate


def test_write_up_z_turns_the_stage_and_its_points(r, tables_usd, tmp_path):
    scene, y_up, _ = tables_usd
    out = tmp_path / "z.usda"
    export(r, scene, out, PARAMS, write_up="z")
    stage = _open(out)
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    for name in ("ground", "table_top"):
        y, z = _mesh(_open(y_up), name), _mesh(stage, name)
        np.testing.assert_allclose(z["points"], y["points"] @ Z_UP_TO_Y_UP, atol=1e-6)  # (x, y, z) -> (x, -z, y)
        np.testing.assert_allclose(z["normals"], y["normals"] @ Z_UP_TO_Y_UP, atol=1e-6)
    assert _mesh(stage, "table_top")["points"][:, 2].max() == pytest.approx(1.1 + THICK, abs=1e-4)  # up is z
    assert _compliance(out) == []


def test_up_axis_of_a_rotation():
    assert usd.up_axis(None) == "Y" and usd.up_axis(Z_UP_TO_Y_UP.T) == "Z"
    with pytest.raises(ValueError, match="Y or Z"):
        usd.up_axis(np.eye(3)[[1, 0, 2]])  # up turned into x


@pytest.fixture(scope="module")
def baked(r, tmp_path_factory):
    """The textured scene (a logo on the ground, a table without uvs) baked, as .usda, .usdz
    and, for comparison, .glb."""
    folder = tmp_path_factory.mktemp("baked")
    scene, _ = textured_scene(side=32)
    for ext in ("usda", "usdz", "glb"):
        export(r, scene, folder / f"baked.{ext}", PARAMS, bake=32)
    return scene, folder


def test_baked_textures_go_beside_the_file_and_the_material_reads_them(baked):
    scene, folder = baked
    stage = _open(folder / "baked.usda")
    for name in ("ground", "table_top"):
        got = _mesh(stage, name)
        _, shader = _surface(got["prim"])
        texture_id, output, texture = _source(shader, "diffuseColor")
        assert (texture_id, output) == ("UsdUVTexture", "rgb")
        asset = texture.GetInput("file").Get()
        assert asset.path == f"./baked.textures/{name}.png"
        png = Path(asset.resolvedPath)
        assert png == folder / "baked.textures" / f"{name}.png" and png.is_file()
        assert texture.GetInput("sourceColorSpace").Get() == "sRGB"
        st_id, _, st = _source(texture, "st")
        assert st_id == "UsdPrimvarReader_float2" and st.GetInput("varname").Get() == "st"
        uvs = np.array(got["st"].Get())
        assert got["st"].GetInterpolation() == UsdGeom.Tokens.vertex and uvs.shape == got["points"].shape[:1] + (2,)
        assert np.all((uvs >= 0) & (uvs <= 1)) and np.all(got["colour"] == 1.0)  # white: the texture colours
        image = np.asarray(Image.open(png))
        assert image.shape == (32, 32, 4)
        assert image[..., :3].min() < 100 and image[..., :3].max() > 230  # dark and snowy texels both
        np.testing.assert_array_equal(image, np.asarray(Image.open(baked_texture(folder / "baked.glb", name))))
    logo = np.asarray(Image.open(folder / "baked.textures" / "ground.png")).astype(int)
    bare = np.asarray(Image.open(folder / "baked.coverage" / "ground.png")) < BARE
    assert np.sum(bare & (logo[..., 0] > 100) & (logo[..., 1] < 40)) > 5  # the red disc, under the table
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".")]  # no staging left
    assert _compliance(folder / "baked.usda") == []


def test_a_baked_usdz_packs_its_textures_and_keeps_to_arkits_rules(baked):
    _, folder = baked
    out = folder / "baked.usdz"
    names = zipfile.ZipFile(out).namelist()
    assert names[0] == "baked.usdc" and sorted(names[1:]) == ["textures/ground.png", "textures/table_top.png"]
    stage = _open(out)
    _, shader = _surface(_mesh(stage, "ground")["prim"])
    assert _source(shader, "diffuseColor")[2].GetInput("file").Get().path == "./textures/ground.png"
    assert _compliance(out) == [] and _compliance(out, arkit=True) == []
    assert not (folder / "baked.usdz.textures").exists() and not (folder / "baked.textures.usdz").exists()


def _leaf_cards() -> Scene:
    """A double-sided card cut out by a round leaf's alpha (at 0.5), over a ground."""
    leaf = np.zeros((32, 32, 4), np.uint8)
    yy, xx = np.mgrid[:32, :32]
    leaf[(xx - 16) ** 2 + (yy - 16) ** 2 < 10 ** 2] = [40, 120, 30, 255]
    card = Mesh([[0, 1, 0], [1, 1, 0], [1, 1, 1], [0, 1, 1]], [[0, 2, 1], [0, 3, 2]],
                uvs=[[0, 0], [1, 0], [1, 1], [0, 1]], texture=leaf, alpha_cutoff=0.5, double_sided=True, name="leaf")
    ground = table_scene().meshes[0]
    return Scene([ground, card], source="<leaves>"), leaf


def test_a_cut_out_card_keeps_its_outline_and_its_vertex_colours(r, tmp_path):
    scene, leaf = _leaf_cards()
    out = tmp_path / "leaves.usda"
    export(r, scene, out, PARAMS)
    card = _mesh(_open(out), "leaf")
    assert card["double_sided"] is True
    _, shader = _surface(card["prim"])
    assert _source(shader, "diffuseColor")[0] == "UsdPrimvarReader_float3"  # the colour from the vertices
    texture_id, output, texture = _source(shader, "opacity")
    assert (texture_id, output) == ("UsdUVTexture", "a")
    assert shader.GetInput("opacityThreshold").Get() == pytest.approx(0.5)
    alpha = np.asarray(Image.open(texture.GetInput("file").Get().resolvedPath))
    np.testing.assert_array_equal(alpha[..., 3], leaf[..., 3])  # the leaf's outline as it was
    assert np.all(alpha[..., :3] == 255)
    stage = _open(out)
    ground = _surface(_mesh(stage, "ground")["prim"])[1]
    assert not ground.GetInput("opacity") and not ground.GetInput("opacityThreshold")
    assert _compliance(out) == []


def test_snow_only_writes_the_snow_layers_in_the_snows_material(r, tmp_path):
    out = tmp_path / "layers.usdz"
    export(r, table_scene(), out, PARAMS, snow_only=True)
    stage = _open(out)
    prims = [p.GetName() for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert prims == ["ground_snow", "table_top_snow"]
    for name in prims:
        layer = _mesh(stage, name)
        assert layer["snow"].max() == pytest.approx(1.0) and layer["snow"].min() == 0.0  # top and underside
        np.testing.assert_allclose(layer["colour"], np.tile(PARAMS.snow_color, (len(layer["colour"]), 1)), atol=1e-6)
        assert _surface(layer["prim"])[1].GetInput("roughness").Get() == pytest.approx(0.9)
    top = _mesh(stage, "table_top_snow")["points"][:, 1]
    assert top.max() == pytest.approx(1.1 + THICK, abs=1e-4) and top.min() == pytest.approx(1.1, abs=1e-6)
    assert _compliance(out, arkit=True) == []


@pytest.mark.gl
def test_the_command_writes_a_usdz(capsys, tmp_path):
    out = tmp_path / "demo.usdz"
    rc, stdout, err = run(capsys, "export", "demo", "-o", out)
    assert rc == 0, err
    assert stdout.startswith(f"wrote {out} (15 meshes")
    stage = _open(out)
    assert len([p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]) == 15


@pytest.mark.parametrize("where", ["missing/snowy.usda", "folder.usdz"])
def test_a_path_that_cannot_be_written_is_one_line_and_nothing_is_written(capsys, tmp_path, where):
    (tmp_path / "folder.usdz").mkdir()
    out = tmp_path / where
    rc, _, err = run(capsys, "export", "demo", "-o", out)
    if out.is_dir():  # assert_user_error wants nothing at the path: a folder is there already
        assert rc == 2 and len(err.splitlines()) == 1 and "is a directory" in err
    else:
        assert_user_error(rc, err, out, out, "does not exist")


@pytest.mark.parametrize("ext", ["usda", "usdz"])
def test_a_write_that_fails_half_way_leaves_nothing(r, tmp_path, monkeypatch, ext):
    """The layer fails once the textures are staged: no file, no textures, no staging left."""
    def fail(stage, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(usd, "_export", fail)
    scene, _ = _leaf_cards()  # a cut-out: a texture to stage
    out = tmp_path / f"leaves.{ext}"
    with pytest.raises(OutputError, match="no space left on the device") as e:
        export(r, scene, out, PARAMS)
    assert str(out) in str(e.value) and len(str(e.value).splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_without_usd_core_the_export_says_what_to_install(r, tmp_path, monkeypatch):
    from snowcover.errors import MissingExtra

    monkeypatch.setitem(sys.modules, "pxr", None)  # as if usd-core were not installed
    out = tmp_path / "snowy.usdc"
    with pytest.raises(MissingExtra, match=r"writing USD needs usd-core: pip install 'snowcover\[usd\]'") as e:
        export(r, table_scene(), out, PARAMS)
    assert str(e.value).startswith(f"{out}: ") and list(tmp_path.iterdir()) == []


def test_the_final_name_of_saves_temporary_file(tmp_path):
    from snowcover.outputs import atomic_path

    target = tmp_path / "a.b snowy.usda"
    with atomic_path(target) as tmp:
        assert usd.final_path(tmp) == target and tmp != target
    assert usd.final_path(target) == target
