"""Universal Scene Description, written: .usd and .usdc (binary crate), .usda (text) and .usdz
(a package), through Pixar's usd-core (``pxr``; the ``usd`` extra).

A stage holds one ``UsdGeom.Mesh`` per snowy mesh under the default prim ``/World``, named
after the mesh (made a valid, unique prim name; the name as given is its displayName): its
points, triangles, vertex normals, the linear vertex colours as ``primvars:displayColor``
and the snow f_p as the float primvar ``primvars:snow``, no subdivision, ``doubleSided``
as the input. Each is bound to a UsdPreviewSurface material of its own in
``/World/Materials`` whose diffuse colour is read from displayColor (UsdPrimvarReader_float3)
or, for a baked mesh, from its texture (UsdUVTexture over ``primvars:st``); an alpha
cut-out is the texture's alpha into opacity, cut at ``opacityThreshold``. The stage's
upAxis is Y, or Z when the export writes z up; metersPerUnit is 1 (snowcover's world
units are metres).

Textures are PNG files: beside a .usd(a|c) in ``<stem>.textures/<prim>.png``, referenced by
relative path, or packed in a .usdz (made by UsdUtils.CreateNewARKitUsdzPackage, which
keeps the package to ARKit's rules: a .usdc root layer, nothing outside the package).
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from . import register_writer
from .image import FOLDER_MODE  # the textures' folder's mode, as the coverage folder's
from .writing import SNOW_ATTRIBUTE, SNOW_ROUGHNESS, SURFACE_ROUGHNESS

#: The extensions written; .usd is a binary crate file, as .usdc.
USD_EXTENSIONS = (".usd", ".usda", ".usdc", ".usdz")
#: The default prim every mesh sits under, and the scope of the materials within it.
ROOT, MATERIALS = "World", "Materials"
#: Metres per world unit (UsdGeom's metersPerUnit): snowcover's world units are metres.
METERS_PER_UNIT = 1.0
#: Beside a .usd(a|c), the folder of its textures is ``<stem>`` + this; in a .usdz, this folder.
TEXTURE_FOLDER_SUFFIX, PACKAGE_TEXTURES = ".textures", "textures"
#: The primvar of the texture coordinates (UsdPreviewSurface's convention), of the colours.
ST_PRIMVAR, COLOUR_PRIMVAR = "st", "displayColor"
#: The name atomic_path (outputs.py) gives the temporary file save writes: ``.<stem>.`` and
#: mkstemp's 8 random characters before the suffix. Used to name the textures after the
#: file they end up beside.
_TEMPORARY = re.compile(r"^\.(?P<stem>.+)\.[a-z0-9_]{8}(?P<suffix>\.[^.]+)$")
#: The axes a rotation's image of snowcover's up (+y) may be, as UsdGeom's upAxis tokens.
_UP_TOKENS = {"Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
#: How close (per component) the rotated up must come to an axis to be that axis.
_AXIS_TOLERANCE = 1e-6


def prim_names(names) -> list[str]:
    """Valid prim names (USD identifiers: letters, digits, _, not starting with a digit), one
    per name in order, each unique and none ``MATERIALS``: invalid characters become ``_``
    (Tf.MakeValidIdentifier), a name taken already gets ``_1``, ``_2``, ..."""
    from pxr import Tf

    taken, out = {MATERIALS}, []
    for name in names:
        base = Tf.MakeValidIdentifier(str(name)) or "_"
        candidate, k = base, 0
        while candidate in taken:
            k += 1
            candidate = f"{base}_{k}"
        taken.add(candidate)
        out.append(candidate)
    return out


def up_axis(to_file) -> str:
    """UsdGeom's upAxis token ("Y" or "Z") of the file axes ``to_file`` (a (3, 3) rotation
    from snowcover's y-up world, or None: y up) turn snowcover's up into."""
    up = np.array(_UP_TOKENS["Y"]) if to_file is None else np.asarray(to_file, np.float64) @ _UP_TOKENS["Y"]
    for token, axis in _UP_TOKENS.items():
        if np.allclose(up, axis, atol=_AXIS_TOLERANCE):
            return token
    raise ValueError(f"USD's upAxis is Y or Z, and this rotation turns up into {up.tolist()}")


def final_path(path: Path) -> Path:
    """The name the file at ``path`` gets once formats.save renames it into place (``path``
    itself where it is not such a temporary name)."""
    path = Path(path)
    m = _TEMPORARY.match(path.name)
    return path.with_name(m["stem"] + m["suffix"]) if m else path


def texture_image(m) -> np.ndarray | None:
    """(h, w, 4) uint8 sRGB RGBA: the image a mesh's material reads (its baked texture, or
    its cut-out as white with the input's alpha), or None where it has neither."""
    if m.texture is not None:
        return np.ascontiguousarray(m.texture, dtype=np.uint8)
    if m.cutout is not None:
        rgba = np.full((*m.cutout.shape, 4), 255, np.uint8)
        rgba[..., 3] = m.cutout
        return rgba
    return None


def _rotate(a: np.ndarray, to_file) -> np.ndarray:
    return np.ascontiguousarray(a if to_file is None else a.astype(np.float64) @ np.asarray(to_file).T,
                                dtype=np.float32)


def _define_mesh(stage, path: str, m, to_file):
    """The UsdGeom.Mesh of one snowy mesh at ``path``, in the file's axes."""
    from pxr import Sdf, UsdGeom, Vt

    from ..scene import vertex_normals

    mesh = UsdGeom.Mesh.Define(stage, path)
    points = _rotate(m.positions, to_file)
    normals = vertex_normals(points, m.faces.astype(np.uint32)) if m.normals is None else _rotate(m.normals, to_file)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    mesh.CreateExtentAttr(UsdGeom.PointBased.ComputeExtent(mesh.GetPointsAttr().Get()))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(m.faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(m.faces.ravel(), np.int32)))
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(normals, np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # a polygon mesh, its normals as given
    mesh.CreateDoubleSidedAttr(bool(m.double_sided))
    colours = np.ascontiguousarray(m.colors[:, :3], np.float32)
    mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex).Set(Vt.Vec3fArray.FromNumpy(colours))
    primvars = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    primvars.CreatePrimvar(SNOW_ATTRIBUTE, Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex).Set(
        Vt.FloatArray.FromNumpy(np.ascontiguousarray(m.snow, np.float32)))
    if m.uvs is not None:
        primvars.CreatePrimvar(ST_PRIMVAR, Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(
            Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(m.uvs, np.float32)))
    if m.name != mesh.GetPrim().GetName():
        mesh.GetPrim().SetDisplayName(str(m.name))
    return mesh


def _shader(stage, path: str, shader_id: str):
    from pxr import UsdShade

    shader = UsdShade.Shader.Define(stage, path)
    shader.CreateIdAttr(shader_id)
    return shader


def _define_material(stage, path: str, m, texture: str | None):
    """A UsdPreviewSurface material at ``path`` for one snowy mesh: not metal, matte (the
    snow layer's roughness for a layer); its diffuse colour from displayColor, or from the
    texture at the relative asset path ``texture`` where the mesh has a baked one; the
    texture's alpha cut at the mesh's alpha_cutoff where it has one."""
    from pxr import Sdf, UsdShade

    material = UsdShade.Material.Define(stage, path)
    surface = _shader(stage, f"{path}/PreviewSurface", "UsdPreviewSurface")
    surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(SNOW_ROUGHNESS if m.layer else SURFACE_ROUGHNESS)
    diffuse = surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    image = None
    if texture is not None:
        st = _shader(stage, f"{path}/TexCoords", "UsdPrimvarReader_float2")
        st.CreateInput("varname", Sdf.ValueTypeNames.String).Set(ST_PRIMVAR)
        image = _shader(stage, f"{path}/Texture", "UsdUVTexture")
        image.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(texture))
        image.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
        for wrap in ("wrapS", "wrapT"):
            image.CreateInput(wrap, Sdf.ValueTypeNames.Token).Set("repeat")
        image.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            st.CreateOutput("result", Sdf.ValueTypeNames.Float2))
    if image is not None and m.texture is not None:
        diffuse.ConnectToSource(image.CreateOutput("rgb", Sdf.ValueTypeNames.Float3))
    else:  # the vertex colours (the snow blended in; the snow's colour on a layer)
        colour = _shader(stage, f"{path}/DisplayColor", "UsdPrimvarReader_float3")
        colour.CreateInput("varname", Sdf.ValueTypeNames.String).Set(COLOUR_PRIMVAR)
        diffuse.ConnectToSource(colour.CreateOutput("result", Sdf.ValueTypeNames.Float3))
    if image is not None and m.alpha_cutoff is not None:
        surface.CreateInput("opacity", Sdf.ValueTypeNames.Float).ConnectToSource(
            image.CreateOutput("a", Sdf.ValueTypeNames.Float))
        surface.CreateInput("opacityThreshold", Sdf.ValueTypeNames.Float).Set(float(m.alpha_cutoff))
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    return material


def build_stage(meshes, to_file=None, textures: list | None = None):
    """An in-memory Usd.Stage of snowy meshes (export.SnowyMesh): upAxis, metersPerUnit,
    the default prim /World holding one Mesh per mesh (prim_names) and its material.
    ``textures``: per mesh, the relative asset path of its texture image (texture_image)
    or None; ``to_file``: (3, 3) rotation from snowcover's y-up world to the file's axes."""
    from pxr import Kind, Usd, UsdGeom, UsdShade

    from .._version import __version__

    stage = Usd.Stage.CreateInMemory()
    stage.GetRootLayer().documentation = f"snowcover {__version__}"
    UsdGeom.SetStageUpAxis(stage, up_axis(to_file))
    UsdGeom.SetStageMetersPerUnit(stage, METERS_PER_UNIT)
    root = UsdGeom.Xform.Define(stage, f"/{ROOT}").GetPrim()
    Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
    stage.SetDefaultPrim(root)
    UsdGeom.Scope.Define(stage, f"/{ROOT}/{MATERIALS}")
    textures = textures or [None] * len(meshes)
    for m, name, texture in zip(meshes, prim_names(m.name for m in meshes), textures):
        mesh = _define_mesh(stage, f"/{ROOT}/{name}", m, to_file)
        material = _define_material(stage, f"/{ROOT}/{MATERIALS}/{name}", m, texture)
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    return stage


def _write_textures(meshes, folder: Path, relative: str) -> list:
    """Each mesh's texture image as ``folder/<prim name>.png``; per mesh, its asset path
    ``relative/<prim name>.png`` (None where it has none)."""
    from PIL import Image

    out = []
    for m, name in zip(meshes, prim_names(m.name for m in meshes)):
        rgba = texture_image(m)
        if rgba is None:
            out.append(None)
            continue
        Image.fromarray(rgba, "RGBA").save(folder / f"{name}.png", format="PNG")
        out.append(f"./{relative}/{name}.png")
    return out


def _export(stage, path: Path) -> None:
    """Write the stage's root layer to ``path`` in the format its extension names."""
    from pxr import Tf

    try:
        ok = stage.GetRootLayer().Export(str(path))
    except Tf.ErrorException as e:
        raise OSError(errno.EIO, f"USD could not write it ({_cause(e)})") from e
    if not ok:
        raise OSError(errno.EIO, "USD could not write it")


def _cause(e: Exception) -> str:
    """A pxr error's message, its last line (the lines before say where in USD's code)."""
    lines = [line.strip() for line in str(e).splitlines() if line.strip()]
    return lines[-1] if lines else type(e).__name__


def _write_layer(meshes, path: Path, to_file) -> None:
    """A .usd/.usda/.usdc at ``path``; its textures in ``<stem>.textures/`` beside the file
    it becomes (final_path), written in full before they replace any there."""
    final = final_path(path)
    if not any(texture_image(m) is not None for m in meshes):
        _export(build_stage(meshes, to_file), path)
        return
    folder = final.with_name(final.stem + TEXTURE_FOLDER_SUFFIX)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        textures = _write_textures(meshes, staging, folder.name)
        _export(build_stage(meshes, to_file, textures), path)
        os.chmod(staging, FOLDER_MODE)
        if folder.is_dir() and not folder.is_symlink():
            shutil.rmtree(folder)
        elif folder.exists() or folder.is_symlink():
            folder.unlink()
        os.replace(staging, folder)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _write_package(meshes, path: Path, to_file) -> None:
    """A .usdz at ``path``: the stage as a .usdc and its textures, staged in a folder beside
    it and packed by UsdUtils.CreateNewARKitUsdzPackage."""
    from pxr import Ar, Sdf, Tf, UsdUtils

    final = final_path(path)
    with tempfile.TemporaryDirectory(prefix=f".{final.stem}.usdz.", dir=path.parent) as staging:
        staging = Path(staging)
        (staging / PACKAGE_TEXTURES).mkdir()
        textures = _write_textures(meshes, staging / PACKAGE_TEXTURES, PACKAGE_TEXTURES)
        layer = staging / f"{final.stem}.usdc"
        _export(build_stage(meshes, to_file, textures), layer)
        asset = str(layer)
        try:
            with Ar.ResolverContextBinder(Ar.GetResolver().CreateDefaultContextForAsset(asset)):
                ok = UsdUtils.CreateNewARKitUsdzPackage(Sdf.AssetPath(asset), str(path))
        except Tf.ErrorException as e:
            raise OSError(errno.EIO, f"USD could not pack it ({_cause(e)})") from e
        if not ok:
            raise OSError(errno.EIO, "USD could not pack it")


def write_usd(meshes, path: Path, to_file=None) -> None:
    """Snowy meshes (export.SnowyMesh) as a USD file at ``path`` (.usd, .usda, .usdc or .usdz;
    see the module's docstring). ``to_file``: (3, 3) rotation from snowcover's y-up world to
    the file's axes (its image of up, Y or Z, is the stage's upAxis) or None. Raises
    MissingExtra where usd-core is not installed, OSError where the file cannot be written."""
    from ..extras import require

    require("usd", final_path(path))
    path = Path(path)
    if path.suffix.lower() == ".usdz":
        _write_package(meshes, path, to_file)
    else:
        _write_layer(meshes, path, to_file)


register_writer("usd", write_usd, extensions=USD_EXTENSIONS, textures=True, cutouts=True)
