"""Make the README's pictures of snow on photographs (issue 22):

- docs/images/photo_motorcycle.png: the Middlebury 2014 motorcycle (scikit-image's
  ``stereo_motorcycle``, its ground-truth disparity as depth, up found by RANSAC): the
  photo | the snowy photo | the snow mask (coverage >= 0.5), each at half size.
- docs/images/photo_single_view.png: the single view's limit, on a scene made in code (a
  ground, and a roof above the camera's frame): the scene seen from aside | the photo
  (ray cast, as tests/photo/test_photo_truth.py makes it) | the photo path's snow | the mesh
  path's snow (the scene itself drawn from the photo's pose). The photo never saw the
  roof, so its ground is snowy under it; the scene's is not.

Run from the repository root:  .venv/bin/python docs/photo_figures.py
(The made photograph comes from tests/photo/test_photo_truth.py's ray caster, so the picture
shows the scene the test measures.)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "images"
sys.path.insert(0, str(ROOT / "tests"))

from snowcover import Camera, Mesh, Renderer, Scene, SnowParams  # noqa: E402
from snowcover.photo import shot as photo_shot  # noqa: E402
from snowcover.photo.camera import PhotoCamera  # noqa: E402
from snowcover.photo.composite import fill_seams, snow_mask, snowy_photo  # noqa: E402
from snowcover.geometry.refine import subdivide  # noqa: E402

#: The motorcycle's calibration (the down-sampled images), from stereo_motorcycle's docstring:
#: focal length, principal point and doffs in pixels, baseline in millimetres.
FOCAL_PX, CX_PX, CY_PX, DOFFS_PX, BASELINE_MM = 994.978, 311.193, 254.877, 31.086, 193.001
MM = 0.001                          # metres per millimetre
#: Each panel of the motorcycle picture is the photo scaled by this (a share).
MOTORCYCLE_SCALE = 0.5
#: The single-view picture's panels: (w, h) pixels, and its camera's focal length, pixels
#: (the test's 67° horizontal field of view at twice its size).
PANEL, PANEL_FOCAL_PX = (320, 240), 240.0
#: The aside view of the made scene: eye and target (world metres, y up), vertical field
#: of view (degrees); the photo's camera is shown there as a dark cube CAMERA_MARK_M wide.
ASIDE_EYE, ASIDE_TARGET, ASIDE_FOV = (7.0, 3.6, 6.5), (0.0, 1.4, 0.3), 42.0
CAMERA_MARK_M, CAMERA_MARK_COLOUR = 0.25, (0.05, 0.05, 0.06, 1.0)
LABEL_INK, LABEL_AT = (20, 20, 30), (8, 6)   # 8-bit sRGB, pixels from the top left
PNG_COLOURS = 256                   # a picture over MAX_PNG_BYTES is quantised to this many
MAX_PNG_BYTES = 300_000             # the docs' size budget per picture, bytes


def labelled(image: np.ndarray, text: str, ink=LABEL_INK) -> np.ndarray:
    """(h, w, 3) uint8 with ``text`` written in its top left corner, on a light box."""
    im = Image.fromarray(image)
    draw = ImageDraw.Draw(im)
    box = draw.textbbox(LABEL_AT, text)
    draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(245, 245, 245))
    draw.text(LABEL_AT, text, fill=ink)
    return np.asarray(im)


def save(image: np.ndarray, name: str) -> Path:
    """Write ``image`` to docs/images/``name`` as PNG; quantised to PNG_COLOURS colours when
    the full-colour file is over MAX_PNG_BYTES."""
    IMAGES.mkdir(parents=True, exist_ok=True)
    path = IMAGES / name
    im = Image.fromarray(image)
    im.save(path, optimize=True)
    if path.stat().st_size > MAX_PNG_BYTES:
        im.quantize(PNG_COLOURS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.FLOYDSTEINBERG).save(
            path, optimize=True)
    print(f"wrote {path.relative_to(ROOT)} ({im.width}x{im.height}, {path.stat().st_size / 1000:.0f} KB)")
    return path


def motorcycle() -> None:
    import skimage.data

    from snowcover.formats.depth import depth_from_disparity

    image, _, disparity = skimage.data.stereo_motorcycle()
    depth = depth_from_disparity(disparity, FOCAL_PX, BASELINE_MM, DOFFS_PX, unit_m=MM)
    K = np.array([[FOCAL_PX, 0.0, CX_PX], [0.0, FOCAL_PX, CY_PX], [0.0, 0.0, 1.0]])
    shot = photo_shot.make(image, depth, K, up="auto")
    r = Renderer(shot.size)
    frame = fill_seams(r.render(shot.scene, shot.camera, SnowParams(thickness=photo_shot.PHOTO_SNOW_DEPTH_M)),
                       shot.depth, shot.stride)
    r.release()
    mask = np.repeat((snow_mask(frame) * 255).astype(np.uint8)[..., None], 3, axis=2)
    w, h = shot.size
    half = (round(w * MOTORCYCLE_SCALE), round(h * MOTORCYCLE_SCALE))

    def small(a):
        return np.asarray(Image.fromarray(a).resize(half, Image.Resampling.LANCZOS))

    panels = [labelled(small(image), "photo"), labelled(small(snowy_photo(frame, image)), "snowy photo"),
              labelled(small(mask), "snow mask (coverage >= 0.5)")]
    save(np.hstack(panels), "photo_motorcycle.png")


def single_view() -> None:
    import test_photo_truth as made

    maker, eye, target = made.VIEWS["unseen"]
    scene = subdivide(maker(), made.MAX_EDGE_M)
    pose = made.look_at(eye, target)
    w, h = PANEL
    K = np.array([[PANEL_FOCAL_PX, 0.0, (w - 1) / 2], [0.0, PANEL_FOCAL_PX, (h - 1) / 2], [0.0, 0.0, 1.0]])
    rgbd = made.ray_cast(scene, pose, K, PANEL)
    shot = photo_shot.make(rgbd.image, rgbd.depth, K, up=pose[:3, :3].T @ made.UP)
    params = SnowParams(thickness=made.SNOW_DEPTH_M)
    r = Renderer(PANEL)
    photo = fill_seams(r.render(shot.scene, shot.camera, params), shot.depth, shot.stride)
    mesh = r.render(scene, PhotoCamera.from_pose(K, PANEL, pose), params)
    mark = trimesh.creation.box(extents=(CAMERA_MARK_M,) * 3)
    mark.apply_translation(eye)
    seen_from_aside = Scene(list(scene.meshes) + [Mesh(mark.vertices, mark.faces, colors=CAMERA_MARK_COLOUR,
                                                       name="camera")], source="<aside>")
    aside = r.image(seen_from_aside, Camera(ASIDE_EYE, ASIDE_TARGET, ASIDE_FOV), params)
    r.release()
    panels = [labelled(aside, "the scene: a roof above the view (cube: camera)"),
              labelled(rgbd.image, "the photo (roof unseen)"),
              labelled(snowy_photo(photo, rgbd.image), "photo path: snow under the roof"),
              labelled(mesh.image(), "mesh path: none under it")]
    save(np.hstack(panels), "photo_single_view.png")


if __name__ == "__main__":
    motorcycle()
    single_view()
