"""The splats page's figure and figures: a splat of the porch, before and after.

    .venv/bin/python docs/splat_figure.py     # writes docs/images/splat_porch.png, prints the figures

The splat is made from the porch scene (src/snowcover/demo/coarse.py: a house whose porch
roof shelters the ground under it) by splat/make.py: flat Gaussians sampled 6 cm apart on
every surface, and 3 % faint floaters in the air. The panels: the splat as read, the snowy
splat (snowcover's splat pass), its mask, and the snowy splat exported as a PLY, converted
by PlayCanvas' splat-transform to its compressed PLY and read back (where splat-transform
is installed: .ci/node). Then the figures the tests assert, on splats of the porch, the
arcade and the tree (tests/splat/splat_helpers.py), against rays cast at their meshes.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "splat"))
OUT = HERE / "images" / "splat_porch.png"
SPLAT_TRANSFORM = HERE.parent / ".ci" / "node" / "node_modules" / ".bin" / "splat-transform"
#: The panels' size, the splat's sample spacing (m) and floaters (share).
SIZE, SPACING_M, FLOATERS = (400, 260), 0.06, 0.03
BACKGROUND, TEXT = (24, 26, 32), (230, 230, 235)


def main() -> None:
    from snowcover.camera import Camera
    from snowcover.demo.coarse import porch_scene
    from snowcover.params import SnowParams
    from snowcover.renderer import Renderer
    from snowcover.splat import read_splat, splat_from_scene
    from snowcover.splat.draw import snow
    from snowcover.formats.splat import write_splat
    from splat_helpers import SCENES, truth

    params = SnowParams(seed=3)
    splat = splat_from_scene(porch_scene(), SPACING_M, seed=1, floaters=FLOATERS)
    cam = Camera.orbit(splat, azimuth=25.0, elevation=28.0, distance=17.0, fov=45.0)
    panels = []
    with Renderer(SIZE) as r:
        clean = r.render(splat, cam, params, snow=False)
        snowy = r.render(splat, cam, params)
        made = snow(r.engine, splat, params)
        panels += [("the splat as read", clean.image()), ("snowy", snowy.image()),
                   ("its mask (coverage >= 0.5)", np.repeat((snowy.snow >= 0.5)[..., None] * 255, 3, 2).astype(np.uint8))]
        with tempfile.TemporaryDirectory() as tmp:
            ply = Path(tmp) / "porch_snowy.ply"
            write_splat(splat, made, ply)
            if SPLAT_TRANSFORM.exists():
                conv = Path(tmp) / "porch_snowy.compressed.ply"
                subprocess.run([str(SPLAT_TRANSFORM), "-q", "-w", str(ply), str(conv)], check=True, timeout=300)
                back = read_splat(conv)
                panels.append(("exported, converted by splat-transform", r.image(back, cam, params, snow=False)))
                print(f"splat-transform converted the snowy PLY ({ply.stat().st_size / 1e6:.1f} MB) to its compressed "
                      f"PLY ({conv.stat().st_size / 1e6:.1f} MB); read back: {len(back.gaussians):,} Gaussians")
    print(f"porch splat: {len(splat.gaussians):,} Gaussians ({made.floater.sum():,} taken for floaters); "
          f"{made.added:,} snow Gaussians added")
    sheet = Image.new("RGB", (SIZE[0] * 2, (SIZE[1] + 22) * 2), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    for k, (title, image) in enumerate(panels):
        x, y = (k % 2) * SIZE[0], (k // 2) * (SIZE[1] + 22)
        sheet.paste(Image.fromarray(image), (x, y + 22))
        draw.text((x + 6, y + 5), title, fill=TEXT)
    OUT.parent.mkdir(exist_ok=True)
    sheet.save(OUT, optimize=True)
    print(f"wrote {OUT.relative_to(HERE.parent)}")

    from snowcover.engine import Engine

    print("the figures tests/splat/test_splat_snow.py asserts (spacing 12 cm, 3 % floaters):")
    with Engine() as e:
        for name in sorted(SCENES):
            scene = SCENES[name]()
            s = splat_from_scene(scene, 0.12, seed=1, floaters=0.03)
            m = snow(e, s, SnowParams())
            n = len(s.gaussians)
            planted = np.arange(n) >= n - int(round(0.03 * n / 1.03))
            _, open_, sheltered = truth(scene, s, planted, SnowParams())
            print(f"  {name}: {n:,} Gaussians; open up-facing {open_.sum():,}, snowy {np.mean(m.snow[open_] >= 0.5):.1%}; "
                  f"sheltered {sheltered.sum():,}, snowy {np.mean(m.snow[sheltered] >= 0.5):.1%}; snow Gaussians "
                  f"{m.added:,} ({m.added / open_.sum():.2f} a open one); floaters found {m.floater[planted].mean():.0%}, "
                  f"surface taken for one {m.floater[~planted].mean():.1%}")


if __name__ == "__main__":
    main()
