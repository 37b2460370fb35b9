"""Throughput of `snowcover dataset`, and Blender Cycles for one frame of the same scene.

Run from the repository root:  .venv/bin/python docs/dataset_speed.py [COUNT]
Makes the README's spec (640x480, every layer, cameras and snow drawn per sample) over
three scenes of ../shared/scenes (the milk truck, the 16k bunny, the teapot), COUNT
samples (default 100), with 1 worker, 2 workers and 2 Ray actors in turn, in fresh
processes; prints samples/s (the whole command, start-up included, and the command's
own rate) and where a sample's time goes (run.json). Then, if `blender` is on PATH, times
Cycles rendering one 600x600 frame of the truck at 16 samples (CPU, no denoiser), in the
same session, for the ratio.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "scenes"
SCENES = ("CesiumMilkTruck.glb", "bunny_stanford_16k.ply", "teapot_newell.obj")
SPEC = """out = "set"
seed = 7
size = [640, 480]
count = {count}
scenes = {scenes}
[camera]
azimuth = [0, 360]
elevation = [10, 45]
fov = [40, 60]
[snow]
ring_radius = [0.05, 0.2]
direction_tilt_deg = [0, 20]
"""
CYCLES = '''
import numpy; numpy.bool = bool  # Debian's Blender 3.4 glTF importer uses NumPy's removed np.bool
import bpy, mathutils, sys, time
src = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=src)
s = bpy.context.scene
s.render.engine = "CYCLES"; s.cycles.samples = 16; s.cycles.device = "CPU"; s.cycles.use_denoising = False
s.render.resolution_x = s.render.resolution_y = 600; s.render.filepath = src + ".png"
cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam")); s.collection.objects.link(cam); s.camera = cam
cam.location = (6, 4, 6)
cam.rotation_euler = (mathutils.Vector((0, 0, 0.8)) - cam.location).to_track_quat("-Z", "Y").to_euler()
s.collection.objects.link(bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN")))
t = time.perf_counter(); bpy.ops.render.render(write_still=True)
print("CYCLES_SECONDS", time.perf_counter() - t)
'''


def main():
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in SCENES:
            shutil.copy(SHARED / name, tmp / name)
        (tmp / "spec.toml").write_text(SPEC.format(count=count, scenes=json.dumps(list(SCENES))))
        for label, extra in (("1 worker", []), ("2 workers", ["--workers", "2"]),
                             ("2 Ray actors", ["--ray", "--workers", "2"])):
            out = tmp / label.replace(" ", "_")
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "snowcover", "dataset", str(tmp / "spec.toml"), "--out", str(out),
                            *extra], check=True, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            run = json.loads((out / "run.json").read_text())
            split = ", ".join(f"{k} {v / count * 1000:.0f} ms" for k, v in run["stage_seconds"].items())
            print(f"{label:13s} {count / wall:5.2f} samples/s in all ({wall:.1f} s), "
                  f"{run['samples_per_second']:5.2f} samples/s making; a sample: {split}")
        if shutil.which("blender"):
            (tmp / "cycles.py").write_text(CYCLES)
            res = subprocess.run(["blender", "-b", "--factory-startup", "--python", str(tmp / "cycles.py"), "--",
                                  str(tmp / SCENES[0])], capture_output=True, text=True)
            found = re.search(r"CYCLES_SECONDS ([0-9.]+)", res.stdout)
            print(f"Blender Cycles, one 600x600 frame of the truck at 16 samples: "
                  f"{float(found.group(1)):.2f} s" if found else "Blender Cycles: failed\n" + res.stdout[-2000:])


if __name__ == "__main__":
    main()
