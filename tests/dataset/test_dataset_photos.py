"""`snowcover dataset` with [[photos]]: real clean photos paired with their snowy twins,
masks and COCO, resumable; on RGB-D ray-cast here (trimesh) from a floor and a box.
(Scene samples: test_dataset.py, test_dataset_grow.py.)"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import assert_user_error, dataset_scenes, run
from snowcover.cli import main
from snowcover.dataset import Spec, load as load_set
from snowcover.dataset.sample import LAYOUT, SAMPLES
from snowcover.formats.depth import intrinsics_from_fov
from snowcover.photo.rgbd import MAX_DEPTH_JUMP

W, H = 96, 64              # the photo, pixels
F = 80.0                   # its focal length, pixels
K = [[F, 0.0, (W - 1) / 2], [0.0, F, (H - 1) / 2], [0.0, 0.0, 1.0]]
SMALL = (80, 60)           # the size of one glob photo, pixels
GLOB_FOV_DEG = 45.0        # the glob photos' vertical field of view
PITCH_DEG = 20.0           # the camera looks this far below the horizon
EYE = np.array([0.0, 1.5, 0.0])   # metres, world y up
COUNT = 4
BASELINE_M = 0.12          # of the disparity map made from the depth, metres
BOX_LABEL = 7              # the box's value in labels.png (the rest: 1)
MAX_DEPTH_M = 8.0          # the options test's max_depth
NEAR_M = 3.0               # metres: nearer than this, a stride-2 mesh holds the floor


def _rotation(pitch_deg: float) -> np.ndarray:
    """(3, 3) camera-to-world rotation, columns the OpenCV axes (right, down, forward)."""
    p = np.radians(pitch_deg)
    forward = np.array([0.0, -np.sin(p), -np.cos(p)])
    right = np.array([1.0, 0.0, 0.0])
    return np.stack([right, np.cross(forward, right), forward], axis=1)


def _rgbd(k, size, seed: int):
    """A noisy colour photo (h, w, 3) uint8, its z-depth (h, w) float32 metres (NaN: the
    sky) and the box's pixels (h, w) bool, ray-cast through each pixel centre at a 30 m
    floor and a box on it."""
    w, h = size
    k = np.asarray(k)
    floor = trimesh.creation.box(extents=(30.0, 0.1, 30.0))
    floor.apply_translation((0, -0.05, 0))
    box = trimesh.creation.box(extents=(1.0, 0.6, 1.0))
    box.apply_translation((0.3, 0.3, -4.0))
    world = trimesh.util.concatenate([floor, box])
    rot = _rotation(PITCH_DEG)
    rows, cols = np.mgrid[0:h, 0:w]
    rays = np.stack([(cols - k[0, 2]) / k[0, 0], (rows - k[1, 2]) / k[1, 1], np.ones((h, w))], -1).reshape(-1, 3)
    hits, ray, _ = world.ray.intersects_location(np.tile(EYE, (len(rays), 1)), rays @ rot.T, multiple_hits=False)
    z = np.full(h * w, np.nan, np.float32)
    z[ray] = (hits - EYE) @ rot[:, 2]
    on_box = np.zeros(h * w, bool)
    on_box[ray] = hits[:, 1] > 1e-3
    photo = np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)
    return photo, z.reshape(h, w), on_box.reshape(h, w)


UP_CAMERA = (_rotation(PITCH_DEG).T @ np.array([0.0, 1.0, 0.0])).tolist()
SPEC = f"""out = "set"
seed = 3
count = {COUNT}

[[photos]]
image = "photo.png"
depth = "depth.npy"
intrinsics = "K.json"
up = {UP_CAMERA}

[[photos]]
glob = "shots/*.png"
depth = "shots/depth/{{stem}}.png"
fov = {GLOB_FOV_DEG}

[snow]
ring_radius = [0.05, 0.2]
thickness = [0.02, 0.08]
map_size = 512
"""


def _photos(folder: Path, spec: str = SPEC) -> Path:
    """The photo, its depth (.npy metres) and K.json; two more in shots/ with PNG16 depth
    (millimetres) of two sizes; and the spec."""
    photo, z, on_box = _rgbd(K, (W, H), 0)
    Image.fromarray(photo).save(folder / "photo.png")
    np.save(folder / "depth.npy", z)
    (folder / "K.json").write_text(json.dumps({"K": K}))
    np.save(folder / "disparity.npy", (F * BASELINE_M / z).astype(np.float32))   # NaN where z is
    Image.fromarray(np.where(on_box, BOX_LABEL, 1).astype(np.uint8)).save(folder / "labels.png")
    (folder / "shots" / "depth").mkdir(parents=True)
    for i, (name, size) in enumerate((("a", (W, H)), ("b", SMALL))):
        photo, z, _ = _rgbd(intrinsics_from_fov(GLOB_FOV_DEG, size), size, i + 1)
        Image.fromarray(photo).save(folder / "shots" / f"{name}.png")
        millimetres = np.nan_to_num(z * 1000.0).round().astype(np.uint16)   # 0: no data
        Image.fromarray(millimetres).save(folder / "shots" / "depth" / f"{name}.png")
    path = folder / "spec.toml"
    path.write_text(spec)
    return path


def _files(folder: Path) -> dict:
    """Every file of a set but run.json (timings), relative path -> bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != "run.json"}


@pytest.fixture(scope="module")
def photo_set(tmp_path_factory):
    folder = tmp_path_factory.mktemp("photos")
    spec = _photos(folder)
    assert main(["dataset", str(spec)]) == 0
    return folder, Spec.read(spec)


# --- the samples ---------------------------------------------------------------------------------
@pytest.mark.gl
def test_photos_are_taken_in_turn_with_their_own_camera_and_size(photo_set):
    folder, spec = photo_set
    assert [Path(spec.draw(i).scene).name for i in range(COUNT)] == ["photo.png", "a.png", "b.png", "photo.png"]
    ds = load_set(folder / "set")
    assert ds.indices == list(range(COUNT))
    for i, size in enumerate([(W, H), (W, H), SMALL, (W, H)]):
        s = ds[i]
        assert s["snowy"].shape == (size[1], size[0], 3)
        assert sorted(p.name for p in (folder / "set" / SAMPLES / f"{i:06d}").iterdir()) == sorted(LAYOUT)
    r0, r2 = ds[0]["record"], ds[2]["record"]
    assert r0["photo"]["image"] == "photo.png" and r0["photo"]["depth"] == "depth.npy"
    assert r0["photo"]["intrinsics"] == "K.json" and r0["photo"]["up"] == pytest.approx(UP_CAMERA)
    np.testing.assert_allclose(r0["camera"]["K"], K)
    np.testing.assert_allclose(r0["camera"]["up_camera"], UP_CAMERA, atol=1e-9)
    assert r2["photo"]["depth"] == "shots/depth/b.png" and r2["photo"]["up"] == "auto"
    assert r2["photo"]["stride"] == "auto" and r2["photo"]["stride_used"] == 1   # (a small photo)
    np.testing.assert_allclose(r2["camera"]["K"], intrinsics_from_fov(GLOB_FOV_DEG, SMALL))
    # RANSAC found the floor: up within a degree of the truth
    up = np.asarray(r2["camera"]["up_camera"])
    assert np.degrees(np.arccos(np.clip(up @ UP_CAMERA, -1, 1))) < 1.0
    # the snow is drawn per sample from [snow], the photo's default depth left to the range
    assert r0["snow"]["ring_radius"] != ds[3]["record"]["snow"]["ring_radius"]
    assert r0["snow"]["seed"] != ds[3]["record"]["snow"]["seed"]
    assert all(0.02 <= ds[i]["record"]["snow"]["thickness"] <= 0.08 for i in range(COUNT))


@pytest.mark.gl
def test_the_clean_image_is_the_photo_and_the_snow_changes_only_what_it_covers(photo_set):
    folder, _ = photo_set
    ds = load_set(folder / "set")
    for i in range(COUNT):
        s = ds[i]
        photo = np.asarray(Image.open(folder / s["record"]["photo"]["image"]).convert("RGB"))
        np.testing.assert_array_equal(s["clean"], photo)
        changed = np.any(s["snowy"] != s["clean"], axis=-1)
        assert not (changed & (s["coverage"] == 0)).any()      # the photo's bytes where no snow lies
        assert changed.mean() > 0.2                            # the floor is white
        np.testing.assert_array_equal(s["mask"], s["coverage"] >= s["record"]["mask_threshold"])
        assert s["mask"].any() and not s["mask"].all()
        sky = ~np.isfinite(s["depth"])                         # no depth: no snow, no mesh
        assert sky.any() and not s["mask"][sky].any() and (s["instance"][sky] == 0).all()


@pytest.mark.gl
@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pycocotools 2.0.11 under NumPy 2
def test_coco_annotations_decode_to_the_masks(photo_set):
    from pycocotools.coco import COCO

    folder, _ = photo_set
    ds = load_set(folder / "set")
    coco = COCO(str(folder / "set" / "annotations.json"))
    assert len(coco.getImgIds()) == COUNT
    for i in range(COUNT):
        image = coco.loadImgs([i + 1])[0]
        assert (image["width"], image["height"]) == ds[i]["snowy"].shape[1::-1]
        ann = coco.loadAnns(coco.getAnnIds(imgIds=[i + 1]))[0]
        np.testing.assert_array_equal(coco.annToMask(ann).astype(bool), ds[i]["mask"])


# --- resuming, growing, processes ------------------------------------------------------------------
@pytest.mark.gl
def test_a_second_run_makes_nothing_and_a_larger_count_only_the_new_samples(photo_set, tmp_path, capsys):
    folder, spec = photo_set
    before = _files(folder / "set")
    rc, out, _ = run(capsys, "dataset", spec.path)
    assert rc == 0 and f"made 0 now, {COUNT} were there" in out
    assert _files(folder / "set") == before
    grown = tmp_path / "grown"
    assert main(["dataset", spec.path, "--out", str(grown)]) == 0
    big = Path(spec.path).with_name("big.toml")
    big.write_text(SPEC.replace(f"count = {COUNT}", f"count = {COUNT + 2}"))
    rc, out, _ = run(capsys, "dataset", str(big), "--out", str(grown))
    assert rc == 0 and f"made 2 now, {COUNT} were there" in out
    files = _files(grown)
    assert {k: v for k, v in files.items() if k in before and k.startswith(SAMPLES)} == \
           {k: v for k, v in before.items() if k.startswith(SAMPLES)}
    at_once = tmp_path / "at_once"
    assert main(["dataset", str(big), "--out", str(at_once)]) == 0
    assert files == _files(at_once)                             # as if made at that count at once


@pytest.mark.gl
def test_worker_processes_make_the_same_set(photo_set, tmp_path):
    folder, spec = photo_set
    assert main(["dataset", spec.path, "--out", str(tmp_path / "two"), "--workers", "2"]) == 0
    assert _files(tmp_path / "two") == _files(folder / "set")


@pytest.mark.gl
def test_ray_makes_the_same_set(photo_set, tmp_path):
    folder, spec = photo_set
    assert main(["dataset", spec.path, "--out", str(tmp_path / "ray"), "--ray", "--workers", "2"]) == 0
    assert _files(tmp_path / "ray") == _files(folder / "set")


@pytest.mark.gl
def test_photos_changed_under_a_set_are_refused(photo_set, tmp_path, capsys):
    folder, spec = photo_set
    other = Path(spec.path).with_name("other.toml")
    other.write_text(SPEC.replace("fov = 45.0", "fov = 50.0"))
    rc, _, err = run(capsys, "dataset", str(other), "--out", str(folder / "set"))
    assert rc == 2 and "photos.sha256" in err


@pytest.mark.gl
def test_scenes_and_photos_mix_and_a_photo_that_fails_fails_its_samples(tmp_path, capsys):
    spec = _photos(tmp_path, 'out = "set"\ncount = 3\nsize = [64, 48]\nscenes = ["yard.ply"]\n'
                              "[camera]\nelevation = [20, 40]\n"
                              '[[photos]]\nimage = "photo.png"\ndepth = "depth.npy"\nfov = 40\n'
                              '[[photos]]\nimage = "shots/b.png"\ndepth = "depth.npy"\nfov = 40\n')
    dataset_scenes(tmp_path)
    rc, out, err = run(capsys, "dataset", spec)
    assert rc == 2 and "1 failed" in out
    assert "depth.npy: the depth is 96×64 pixels but the image is 80×60" in err
    ds = load_set(tmp_path / "set")
    assert ds[0]["snowy"].shape == (48, 64, 3) and ds[0]["record"]["scene"] == "yard.ply"
    assert ds[1]["snowy"].shape == (H, W, 3) and ds[1]["record"]["photo"]["fov"] == 40
    assert [e["status"] for e in ds.index] == ["done", "done", "failed"]


@pytest.mark.gl
def test_disparity_exclusion_labels_max_depth_and_stride(tmp_path):
    spec = _photos(tmp_path, 'out = "set"\nseed = 1\n[[photos]]\nimage = "photo.png"\ndepth = "disparity.npy"\n'
                              f"disparity = {{focal = {F}, baseline = {BASELINE_M}}}\nfx = {F}\nfy = {F}\n"
                              f"cx = {(W - 1) / 2}\ncy = {(H - 1) / 2}\nup = {UP_CAMERA}\n"
                              f'exclude = "labels.png"\nexclude_labels = [{BOX_LABEL}]\n'
                              f"max_depth = {MAX_DEPTH_M}\nstride = 2\n"
                              "[snow]\nthickness = 0.0\n")   # (snow raises the surface the depth sees)
    assert main(["dataset", str(spec)]) == 0                    # count: one sample a photo
    s = load_set(tmp_path / "set")[0]
    _, z, on_box = _rgbd(K, (W, H), 0)
    assert s["record"]["photo"]["disparity"] == {"focal": F, "baseline": BASELINE_M, "doffs": 0.0}
    assert s["record"]["photo"]["exclude_labels"] == [BOX_LABEL]
    assert s["record"]["photo"]["stride"] == s["record"]["photo"]["stride_used"] == 2
    assert on_box.sum() > 20
    np.testing.assert_array_equal(s["snowy"][on_box], s["clean"][on_box])   # the box: no snow
    assert not s["mask"][on_box].any() and s["mask"][~on_box].mean() > 0.2
    far = np.nan_to_num(z, nan=np.inf) > MAX_DEPTH_M * 1.1
    assert far.sum() > 20 and not np.isfinite(s["depth"][far]).any() and not s["mask"][far].any()
    # the disparity's depth where the mesh is (a stride-2 mesh is cut farther out, where the
    # floor's depth jumps over 5 % between its rows: rgbd.MAX_DEPTH_JUMP)
    near = np.isfinite(z) & (z < NEAR_M) & ~on_box
    drawn = near & np.isfinite(s["depth"])
    assert drawn.sum() > 0.9 * near.sum()
    err = np.abs(s["depth"][drawn] - z[drawn]) / z[drawn]
    assert np.percentile(err, 90) < 1e-3 and err.max() <= MAX_DEPTH_JUMP   # (seams: a neighbour's)


# --- bad entries -------------------------------------------------------------------------------------
BAD = {
    "missing depth": ('depth = "depth.npy"', 'depth = "nodepth.npy"', ["spec.toml", "[[photos]] #1 (photo.png)",
                                                                      "nodepth.npy: file not found"]),
    "K not fitting": ("intrinsics = \"K.json\"", "intrinsics = \"badK.json\"",
                      ["spec.toml", "badK.json", "principal point (500, 31.5) px lies outside the 96×64 image"]),
    "unknown key": ("up = ", "dpeth_scale = 0.001\nup = ", ["spec.toml", "dpeth_scale (did you mean depth_scale?)"]),
    "camera ranges": ("[snow]", "[camera]\nfov = [40, 60]\n[snow]", ["spec.toml", "[camera] ranges", "only photos"]),
    "size": ("count = ", "size = [96, 64]\ncount = ", ["spec.toml", "size is the image size", "remove size"]),
    "up": ("count = ", 'up = "auto"\ncount = ', ["spec.toml", "up is the scene files' up axis", "remove up"]),
    "stride": ("fov = 45.0", "fov = 45.0\nstride = 0",
               ["[[photos]] #2 (shots/a.png)", "stride must be a whole number"]),
    "poses": ("count = ", 'poses = "poses.json"\ncount = ', ["spec.toml", "give poses or [[photos]], not both"]),
    "mask size": ('glob = "shots/*.png"', 'glob = "shots/*.png"\nexclude = "labels.png"',
                  ["[[photos]] #2 (shots/b.png)", "labels.png: the mask is 96×64 pixels but the photo is 80×60"]),
    "no match": ('glob = "shots/*.png"', 'glob = "none/*.png"', ["spec.toml", "[[photos]] #2", "matches no image"]),
    "one depth for all": ("shots/depth/{stem}.png", "depth.npy", ["[[photos]] #2", "{stem}"]),
    "two intrinsics": ("fov = 45.0", "fov = 45.0\nfx = 50\nfy = 50\ncx = 40\ncy = 30",
                       ["[[photos]] #2 (shots/a.png)", "one way", "not fx/fy/cx/cy and fov"]),
    "disparity without baseline": ("fov = 45.0", "fov = 45.0\ndisparity = {focal = 80}",
                                   ["[[photos]] #2", "needs baseline"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_photo_entry_is_one_line_and_status_2(case, tmp_path, capsys):
    old, new, needles = BAD[case]
    assert old in SPEC
    spec = _photos(tmp_path, SPEC.replace(old, new, 1))
    (tmp_path / "badK.json").write_text(json.dumps({"fx": F, "fy": F, "cx": 500, "cy": (H - 1) / 2}))
    rc, _, err = run(capsys, "dataset", spec)
    assert_user_error(rc, err, tmp_path / "set", *needles)
