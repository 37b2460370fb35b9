"""Depth maps and intrinsics of RGB-D photographs (formats/depth.py, issue 22 item 1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from snowcover.errors import InputError, ParamError
from snowcover.formats.depth import (
    depth_from_disparity,
    intrinsics_from_fov,
    read_depth,
    read_intrinsics,
)

H, W = 6, 8


def metres() -> np.ndarray:
    """(H, W) float32 depths in [0.5, 5] m, no two alike, with 0.001 m resolution."""
    return (0.5 + np.arange(H * W, dtype=np.float32).reshape(H, W) * 0.093).round(3).astype(np.float32)


def with_holes(z: np.ndarray) -> np.ndarray:
    z = z.copy()
    z[0, 0], z[1, 2], z[2, 3], z[3, 4] = 0.0, np.nan, np.inf, -2.0
    return z


HOLES = [(0, 0), (1, 2), (2, 3), (3, 4)]


def assert_holes_and_values(got: np.ndarray, want: np.ndarray, atol: float):
    assert got.shape == want.shape and got.dtype == np.float32
    mask = np.zeros(want.shape, bool)
    for r, c in HOLES:
        mask[r, c] = True
    assert np.isnan(got[mask]).all()
    assert np.isfinite(got[~mask]).all()
    np.testing.assert_allclose(got[~mask], want[~mask], atol=atol, rtol=0)


def test_npy_round_trip_metres_and_no_data(tmp_path):
    z = metres()
    p = tmp_path / "d.npy"
    np.save(p, with_holes(z).astype(np.float64))
    assert_holes_and_values(read_depth(p, image_size=(W, H)), z, atol=1e-6)


def test_png16_millimetres_and_depth_scale(tmp_path):
    from PIL import Image

    z = metres()
    mm = np.round(z * 1000).astype(np.uint16)
    mm[0, 0] = 0
    p = tmp_path / "d.png"
    Image.fromarray(mm).save(p)
    got = read_depth(p)
    assert np.isnan(got[0, 0]) and np.isfinite(got).sum() == H * W - 1
    np.testing.assert_allclose(got[1:], z[1:], atol=1e-6)
    # the same file in units of 0.1 mm reads ten times closer
    np.testing.assert_allclose(read_depth(p, depth_scale=1e-4)[1:], z[1:] / 10, atol=1e-6)


def test_png8_is_refused(tmp_path):
    from PIL import Image

    p = tmp_path / "d8.png"
    Image.fromarray(np.full((H, W), 7, np.uint8)).save(p)
    with pytest.raises(InputError, match="16-bit"):
        read_depth(p)


def test_exr_round_trip(tmp_path):
    OpenEXR = pytest.importorskip("OpenEXR")
    z = metres()
    p = tmp_path / "d.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"Z": with_holes(z)}) as f:
        f.write(str(p))
    assert_holes_and_values(read_depth(p, image_size=(W, H)), z, atol=0)


def test_exr_picks_the_depth_channel_among_several(tmp_path):
    OpenEXR = pytest.importorskip("OpenEXR")
    z = metres()
    p = tmp_path / "rgbz.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    channels = {"R": np.full((H, W), 0.25, np.float32), "G": np.zeros((H, W), np.float32),
                "Z": with_holes(z)}
    with OpenEXR.File(header, channels) as f:
        f.write(str(p))
    assert_holes_and_values(read_depth(p), z, atol=0)


def test_tiff_float_metres_and_uint16_millimetres(tmp_path):
    tifffile = pytest.importorskip("tifffile")
    z = metres()
    pf = tmp_path / "d.tif"
    tifffile.imwrite(pf, with_holes(z))
    assert_holes_and_values(read_depth(pf), z, atol=0)
    pi = tmp_path / "d16.tiff"
    tifffile.imwrite(pi, np.round(z * 1000).astype(np.uint16))
    np.testing.assert_allclose(read_depth(pi), z, atol=1e-6)


def test_format_is_told_by_content_not_extension(tmp_path):
    z = metres()
    p = tmp_path / "depth.png"  # an .npy under a PNG's name
    with open(p, "wb") as f:
        np.save(f, z)
    np.testing.assert_array_equal(read_depth(p), z)


def test_pfm_disparity_rows_bottom_up(tmp_path):
    d = np.arange(1, H * W + 1, dtype="<f4").reshape(H, W)
    p = tmp_path / "disp0.pfm"
    p.write_bytes(b"Pf\n%d %d\n-1.0\n" % (W, H) + d[::-1].tobytes())
    z = depth_from_disparity(p, focal_px=100.0, baseline=0.5)
    np.testing.assert_allclose(z, 100.0 * 0.5 / d, rtol=1e-6)


def test_disparity_formula_and_no_data():
    d = np.array([[10.0, 0.0, -3.0], [np.nan, np.inf, 40.0]])
    z = depth_from_disparity(d, focal_px=500.0, baseline=120.0, doffs_px=10.0, unit_m=0.001)
    assert z.dtype == np.float32 and z.shape == (2, 3)
    np.testing.assert_allclose(z[0, 0], 500 * 0.12 / 20, rtol=1e-6)  # 3 m
    np.testing.assert_allclose(z[1, 2], 500 * 0.12 / 50, rtol=1e-6)  # 1.2 m
    assert np.isnan(z[[0, 0, 1, 1], [1, 2, 0, 1]]).all()


def test_kitti_png16_disparity(tmp_path):
    from PIL import Image

    # KITTI stores disparity × 256 in a 16-bit PNG, 0 = no data; f = 721.5377 px, B = 0.5327 m
    d_px = np.array([[0.0, 12.5, 50.0, 100.25]])
    p = tmp_path / "000000_10.png"
    Image.fromarray(np.round(d_px * 256).astype(np.uint16)).save(p)
    z = depth_from_disparity(p, focal_px=721.5377, baseline=0.5327)
    assert np.isnan(z[0, 0])
    np.testing.assert_allclose(z[0, 1:], 721.5377 * 0.5327 / d_px[0, 1:], rtol=1e-6)


def test_middlebury_motorcycle_lands_in_its_depth_range():
    data = pytest.importorskip("skimage.data")
    left, _right, disp = data.stereo_motorcycle()
    # calibration of the 4× down-sampled images, from stereo_motorcycle's docstring
    focal_px, doffs_px, baseline_mm = 994.978, 31.086, 193.001
    z = depth_from_disparity(disp, focal_px, baseline_mm, doffs_px, unit_m=0.001,
                             image_size=(left.shape[1], left.shape[0]))
    assert z.shape == left.shape[:2]
    # Middlebury's inf (occluded, no ground truth) are the holes; everything else converts
    assert np.array_equal(np.isnan(z), ~np.isfinite(disp))
    assert 0.5 < np.isfinite(z).mean() < 1.0
    valid = z[np.isfinite(z)]
    # the motorcycle stands a little over 2 m from the rig, the back wall about 5 m: every
    # depth lies in [2, 5.1] m (without doffs the wall would be 27 m away; without the
    # baseline's unit, kilometres)
    assert valid.min() > 2.0 and valid.max() < 5.1
    assert 2.3 < float(np.median(valid)) < 3.5
    # the bike (image centre) is nearer than the wall behind it (top rows)
    assert np.nanmedian(z[200:300, 300:450]) + 1.0 < np.nanmedian(z[:50])
    # spot check: one pixel by hand
    r, c = 250, 370
    assert np.isfinite(disp[r, c])
    assert z[r, c] == pytest.approx(focal_px * baseline_mm / 1000 / (disp[r, c] + doffs_px), rel=1e-5)


def test_read_intrinsics_both_forms(tmp_path):
    a = tmp_path / "k4.json"
    a.write_text(json.dumps({"fx": 500, "fy": 510.5, "cx": 3.5, "cy": 2.5}))
    b = tmp_path / "k.json"
    b.write_text(json.dumps({"K": [[500, 0, 3.5], [0, 510.5, 2.5], [0, 0, 1]], "width": W, "height": H}))
    want = np.array([[500, 0, 3.5], [0, 510.5, 2.5], [0, 0, 1]], dtype=np.float64)
    for p in (a, b):
        K = read_intrinsics(p, (W, H))
        assert K.dtype == np.float64 and K.shape == (3, 3)
        np.testing.assert_array_equal(K, want)


def test_intrinsics_from_fov():
    K = intrinsics_from_fov(90.0, (640, 480))
    np.testing.assert_allclose(K, [[240, 0, 319.5], [0, 240, 239.5], [0, 0, 1]], atol=1e-9)
    K60 = intrinsics_from_fov(60.0, (W, H))
    # the top and bottom edges of the image (rows -0.5 and H - 0.5) are 30 degrees off axis
    assert math.degrees(math.atan((H / 2) / K60[1, 1])) == pytest.approx(30.0)


# ---- bad input: each is one line, naming the file and the cause ---------------------------

def one_line(err) -> str:
    text = str(err.value)
    assert "\n" not in text
    return text


def test_depth_of_another_size_than_the_image(tmp_path):
    p = tmp_path / "d.npy"
    np.save(p, metres())
    with pytest.raises(InputError) as e:
        read_depth(p, image_size=(W + 1, H))
    assert one_line(e) == f"{p}: the depth is {W}×{H} pixels but the image is {W + 1}×{H}"


@pytest.mark.parametrize("fill", [0.0, np.nan, np.inf, -1.0])
def test_all_empty_depth(tmp_path, fill):
    p = tmp_path / "d.npy"
    np.save(p, np.full((H, W), fill, np.float32))
    with pytest.raises(InputError) as e:
        read_depth(p)
    assert one_line(e).startswith(f"{p}: the depth has no data")


def test_all_empty_disparity():
    with pytest.raises(InputError, match="no data"):
        depth_from_disparity(np.zeros((H, W)), 100.0, 0.1)


@pytest.mark.parametrize("content, cause", [
    (b"", "the file is empty"),
    (b"hello, not a depth", "not a depth format"),
    (b"\x89PNG\r\n\x1a\n-cut-short", "cannot read the depth PNG"),
])
def test_unreadable_depth_files(tmp_path, content, cause):
    p = tmp_path / "d.png"
    p.write_bytes(content)
    with pytest.raises(InputError) as e:
        read_depth(p)
    text = one_line(e)
    assert text.startswith(f"{p}: ") and cause in text


def test_missing_depth_and_colour_npy(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_depth(tmp_path / "nope.npy")
    p = tmp_path / "rgb.npy"
    np.save(p, np.ones((H, W, 3), np.float32))
    with pytest.raises(InputError) as e:
        read_depth(p)
    assert "one channel" in one_line(e)


@pytest.mark.parametrize("doc, cause", [
    ({"fx": 500, "fy": 500, "cx": W + 3, "cy": 2}, "principal point"),
    ({"fx": 500, "fy": 500, "cx": 3, "cy": -1}, "principal point"),
    ({"fx": 0, "fy": 500, "cx": 3, "cy": 2}, "focal lengths must be positive"),
    ({"K": [[500, 0, 3], [0, -5, 2], [0, 0, 1]]}, "focal lengths must be positive"),
    ({"K": [[500, 0, 3], [0, 500, 2]]}, "3×3"),
    ({"K": [[500, 0, 3], [0, 500, 2], [0, 1, 1]]}, "bottom row"),
    ({"fx": 500, "fy": 500, "cx": 3}, "missing cy"),
    ({"fx": "500", "fy": 500, "cx": 3, "cy": 2}, "must be numbers"),
    ({"fx": 500, "fy": 500, "cx": 3, "cy": 2, "width": 640}, "width of 640"),
])
def test_intrinsics_that_do_not_fit(tmp_path, doc, cause):
    p = tmp_path / "K.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(InputError) as e:
        read_intrinsics(p, (W, H))
    text = one_line(e)
    assert text.startswith(f"{p}: ") and cause in text


def test_intrinsics_not_json(tmp_path):
    p = tmp_path / "K.json"
    p.write_text("fx = 500")
    with pytest.raises(InputError) as e:
        read_intrinsics(p, (W, H))
    assert one_line(e).startswith(f"{p}: cannot read the intrinsics as JSON")


@pytest.mark.parametrize("fov", [0.0, 180.0, -10.0, float("nan")])
def test_bad_fov(fov):
    with pytest.raises(ParamError) as e:
        intrinsics_from_fov(fov, (W, H))
    assert "field of view" in one_line(e)


@pytest.mark.parametrize("kw", [dict(focal_px=0.0), dict(baseline=-1.0), dict(doffs_px=float("inf"))])
def test_bad_disparity_numbers(kw):
    args = dict(focal_px=100.0, baseline=0.1, doffs_px=0.0) | kw
    with pytest.raises(ParamError) as e:
        depth_from_disparity(np.ones((H, W)), **args)
    one_line(e)


def test_bad_depth_scale(tmp_path):
    p = tmp_path / "d.npy"
    np.save(p, metres())
    with pytest.raises(ParamError, match="depth scale"):
        read_depth(p, depth_scale=0.0)
