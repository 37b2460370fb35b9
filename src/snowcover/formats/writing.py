"""What the mesh writers share: a snowy mesh as one trimesh mesh, and its material.

A writer receives export's snowy meshes (export.SnowyMesh: positions (n, 3) float32,
faces (m, 3) int64, snow (n,) float32 in [0, 1], colors (n, 4) linear RGBA in [0, 1],
normals (n, 3) float32 or None, uvs (n, 2) / texture (h, w, 4) uint8 sRGB or None,
name, double_sided, alpha_cutoff, layer, snow_color, cutout) and writes them.
"""

from __future__ import annotations

import numpy as np

from ..scene import vertex_normals
from ..srgb import linear_to_srgb, to_uint8

#: Name of the per-vertex snow attribute (glTF writes it as ``_snow``, PLY as ``snow``).
SNOW_ATTRIBUTE = "snow"
#: Exported materials: no metal (glTF's default is 1), and the matte of a snowy surface
#: (roughness 1 is glTF's default, a mirror 0); the snow layer's a little more matte still.
SURFACE_ROUGHNESS, SNOW_ROUGHNESS = 0.85, 0.9


def material(m):
    """The glTF material (trimesh PBRMaterial) of an exported mesh: white, so the vertex
    colours show as they are (Blender's importer wires COLOR_0 into the base colour), or
    the baked texture; the snow's colour for a snow layer; not metal, matte; doubleSided
    and MASK as the input."""
    from PIL import Image
    from trimesh.visual.material import PBRMaterial

    texture = None if m.texture is None else Image.fromarray(m.texture, "RGBA")
    if m.cutout is not None:  # white, with the input's alpha: the outline alone
        rgba = np.full((*m.cutout.shape, 4), 255, np.uint8)
        rgba[..., 3] = m.cutout
        texture = Image.fromarray(rgba, "RGBA")
    mode = "MASK" if m.alpha_cutoff is not None else "OPAQUE"
    if m.layer:
        colour = [*m.snow_color, 1.0]
        return PBRMaterial(name=f"{m.name}_material", baseColorFactor=colour, metallicFactor=0.0,
                           roughnessFactor=SNOW_ROUGHNESS, doubleSided=m.double_sided, baseColorTexture=texture,
                           alphaMode=mode, alphaCutoff=m.alpha_cutoff)
    return PBRMaterial(name=f"{m.name}_material", baseColorFactor=[1.0, 1.0, 1.0, 1.0], metallicFactor=0.0,
                       roughnessFactor=SURFACE_ROUGHNESS, doubleSided=m.double_sided, baseColorTexture=texture,
                       alphaMode=mode, alphaCutoff=m.alpha_cutoff)


def trimesh_mesh(m, linear_colours: bool, with_material: bool, to_file=None):
    """One snowy mesh as a trimesh.Trimesh for trimesh to write. linear_colours: the
    format's vertex colours are linear (glTF's COLOR_0), else sRGB bytes (PLY, OBJ);
    with_material: it carries ``material(m)`` (glTF, an OBJ with a texture), else vertex
    colours alone. ``to_file``: (3, 3) rotation from snowcover's y-up world back to the
    file's axes, or None."""
    import trimesh
    from trimesh.visual import TextureVisuals

    rgb = m.colors[:, :3] if linear_colours else linear_to_srgb(m.colors[:, :3])
    colours = np.concatenate([to_uint8(rgb), to_uint8(m.colors[:, 3:4])], axis=1)
    pos = m.positions if to_file is None else (m.positions.astype(np.float64) @ to_file.T).astype(np.float32)
    if with_material:
        t = trimesh.Trimesh(pos, m.faces, visual=TextureVisuals(uv=m.uvs, material=material(m)), process=False)
        # COLOR_0 always (white where a texture or the layer's material gives the colour):
        # Blender reads COLOR_1, the snow, only after a COLOR_0
        plain = m.texture is not None or m.layer
        t.visual.vertex_attributes["color"] = np.full_like(colours, 255) if plain else colours
    else:
        t = trimesh.Trimesh(pos, m.faces, vertex_colors=colours, process=False)
    # the displaced surface's own normals (hard edges stay hard, UV seams stay smooth); every
    # format writes the normals it is given
    if m.normals is None:
        normals = vertex_normals(pos, m.faces.astype(np.uint32))
    else:
        normals = m.normals if to_file is None else (m.normals.astype(np.float64) @ to_file.T).astype(np.float32)
    t.vertex_normals = normals
    t.vertex_attributes[SNOW_ATTRIBUTE] = m.snow.astype(np.float32)
    return t
