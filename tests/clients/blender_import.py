"""Run inside Blender (blender -b --factory-startup --python THIS -- FILE OUT.json): import a
snowcover export with Blender's stock importer and report what a user would find."""

import json
import os
import sys

import numpy  # noqa: F401

# Debian's Blender 3.4 glTF importer still uses NumPy's removed np.bool: the one-line shim
# (docs/exports.md gives it to users). SNOWCOVER_BLENDER_WAY="smooth": no shim, and the
# importer's Shading set to Smooth instead, which does not take that path; "as-is": neither.
WAY = os.environ.get("SNOWCOVER_BLENDER_WAY", "shim")
if WAY == "shim":
    numpy.bool = bool

import bpy  # noqa: E402

path, out = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
if path.endswith(".ply"):
    bpy.ops.import_mesh.ply(filepath=path)
elif WAY == "smooth":
    bpy.ops.import_scene.gltf(filepath=path, import_shading="SMOOTH")
else:
    bpy.ops.import_scene.gltf(filepath=path)
objects = []
for ob in bpy.context.scene.objects:
    if ob.type != "MESH":
        continue
    me = ob.data
    world = [ob.matrix_world @ v.co for v in me.vertices]
    zs = [p.z for p in world]
    ys = [p.y for p in world]
    colours = {a.name: [list(d.color) for d in a.data][:4] for a in me.color_attributes}
    snow = None
    for name in ("Col.001",):
        if name in me.color_attributes:
            snow = [d.color[0] for d in me.color_attributes[name].data]
    uv = [l.name for l in me.uv_layers]
    mat = me.materials[0] if me.materials else None
    images, nodes = [], []
    if mat is not None and mat.use_nodes:
        images = [n.image.name for n in mat.node_tree.nodes if n.type == "TEX_IMAGE" and n.image]
        nodes = sorted(n.type for n in mat.node_tree.nodes)
    objects.append({
        "name": ob.name, "vertices": len(me.vertices), "polygons": len(me.polygons),
        "material": mat.name if mat else None, "images": images, "nodes": nodes,
        "colour_attributes": sorted(colours), "uv_layers": uv,
        "snow_max": max(snow) if snow else None, "snow_min": min(snow) if snow else None,
        "uv_u_max": max(d.uv[0] for d in me.uv_layers[0].data) if uv else None,
        "z_extent": max(zs) - min(zs), "y_extent": max(ys) - min(ys),
        "smooth": sum(p.use_smooth for p in me.polygons),
    })
if len(sys.argv[sys.argv.index("--") + 1:]) > 2:  # and a picture, Cycles on the CPU
    import mathutils

    picture = sys.argv[sys.argv.index("--") + 3]
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 16
    scene.cycles.device = "CPU"
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = 480, 360
    scene.render.filepath = picture
    lo = mathutils.Vector([min(p[i] for o in scene.objects if o.type == "MESH" for p in
                               [o.matrix_world @ v.co for v in o.data.vertices]) for i in range(3)])
    hi = mathutils.Vector([max(p[i] for o in scene.objects if o.type == "MESH" for p in
                               [o.matrix_world @ v.co for v in o.data.vertices]) for i in range(3)])
    centre, size = (lo + hi) / 2, (hi - lo).length
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = centre + mathutils.Vector((0.57, -0.82, 0.42)) * size * 1.1
    cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.rotation_euler = (0.7, 0.2, 0.6)
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("sky")
    world.color = (0.6, 0.68, 0.78)
    scene.world = world
    bpy.ops.render.render(write_still=True)
with open(out, "w") as f:
    json.dump({"objects": objects}, f)
