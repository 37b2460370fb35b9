"""Phone photos that carry their own depth (photo/phone.py): a real iPhone portrait (HEIC with
a depth image: pillow-heif's own test photo, fetched by `make` from its source release),
and Android's Dynamic Depth and GDepth JPEGs written here to their specifications by
Pillow (the JPEG, its XMP and EXIF, the PNG depth maps) from RGB-D ray cast by an
independent tracer."""

from __future__ import annotations

import base64
import io
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from helpers import assert_user_error, run
from snowcover.photo.phone import FILM_DIAGONAL_MM, read_phone

pytest.importorskip("pillow_heif", reason="HEIF is read by pillow-heif (the 'photo' extra)")
pytest.importorskip("embreex", reason="the RGB-D truth is ray cast on Embree (the 'truth' extra)")
from test_photo_geometry import EYE, F, H, K, W, box_on_floor, camera_to_world, ray_cast_depth  # noqa: E402

PUG = Path(__file__).resolve().parents[1] / "data" / "fetched" / "pug.heic"
NEAR_M, FAR_M = 1.0, 40.0      # the made depth maps' range, metres


@pytest.fixture(scope="module")
def rgbd():
    rot = camera_to_world(20.0)
    depth, world = ray_cast_depth(box_on_floor(), rot, EYE)
    photo = np.where((np.abs(world[..., 1]) < 1e-3)[..., None], 90, 160).astype(np.uint8).repeat(3, -1)
    return depth, world, photo


def png_bytes(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, "PNG")
    return buf.getvalue()


def jpeg_bytes(photo, xmp: bytes, exif=None) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(photo).save(buf, "JPEG", quality=95, xmp=xmp, **({"exif": exif} if exif is not None else {}))
    return buf.getvalue()


def xmp_packet(body: str) -> bytes:
    return ('<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
            + body + "</rdf:RDF></x:xmpmeta>").encode()


def dynamic_depth(path: Path, photo, depth):
    """A Dynamic Depth 1.0 JPEG: the primary's XMP names a container of two items, the
    primary and a 16-bit PNG depth map (RangeLinear, metres) that follows the JPEG."""
    v = np.clip(np.nan_to_num((depth - NEAR_M) / (FAR_M - NEAR_M), nan=0.0), 0, 1)
    depth_png = png_bytes(np.rint(v * 65535).astype(np.uint16))
    body = f'''<rdf:Description rdf:about=""
      xmlns:Device="http://ns.google.com/photos/dd/1.0/device/"
      xmlns:Container="http://ns.google.com/photos/dd/1.0/container/"
      xmlns:Item="http://ns.google.com/photos/dd/1.0/item/"
      xmlns:Camera="http://ns.google.com/photos/dd/1.0/camera/"
      xmlns:DepthMap="http://ns.google.com/photos/dd/1.0/depthmap/"
      xmlns:ImagingModel="http://ns.google.com/photos/dd/1.0/imagingmodel/">
     <Device:Container><Container:Directory><rdf:Seq>
      <rdf:li rdf:parseType="Resource"><Container:Item Item:Mime="image/jpeg" Item:Length="0"/></rdf:li>
      <rdf:li rdf:parseType="Resource"><Container:Item Item:Mime="image/png" Item:Length="{len(depth_png)}"
         Item:DataURI="android/depthmap"/></rdf:li>
     </rdf:Seq></Container:Directory></Device:Container>
     <Device:Cameras><rdf:Seq><rdf:li rdf:parseType="Resource"><Device:Camera rdf:parseType="Resource">
      <Camera:DepthMap DepthMap:Format="RangeLinear" DepthMap:Near="{NEAR_M}" DepthMap:Far="{FAR_M}"
         DepthMap:Units="Meters" DepthMap:MeasureType="OpticalAxis" DepthMap:DepthURI="android/depthmap"/>
      <Camera:ImagingModel ImagingModel:FocalLengthX="{F / max(W, H)}" ImagingModel:FocalLengthY="{F / max(W, H)}"
         ImagingModel:PrincipalPointX="{(K[0, 2] + 0.5) / W}" ImagingModel:PrincipalPointY="{(K[1, 2] + 0.5) / H}"
         ImagingModel:ImageWidth="{W}" ImagingModel:ImageHeight="{H}"/>
     </Device:Camera></rdf:li></rdf:Seq></Device:Cameras></rdf:Description>'''
    path.write_bytes(jpeg_bytes(photo, xmp_packet(body)) + depth_png)
    return path


def gdepth(path: Path, photo, depth, focal_35mm: float):
    """A GDepth JPEG: an 8-bit PNG depth map (RangeInverse) as base64 in the XMP, the
    intrinsics only in EXIF's 35 mm equivalent focal length."""
    with np.errstate(divide="ignore"):
        v = (FAR_M - FAR_M * NEAR_M / depth) / (FAR_M - NEAR_M)
    data = base64.b64encode(png_bytes(np.rint(np.clip(np.nan_to_num(v, nan=0.0), 0, 1) * 255).astype(np.uint8)))
    body = ('<rdf:Description rdf:about="" xmlns:GDepth="http://ns.google.com/photos/1.0/depth/" '
            f'GDepth:Format="RangeInverse" GDepth:Near="{NEAR_M}" GDepth:Far="{FAR_M}" GDepth:Mime="image/png" '
            f'GDepth:Data="{data.decode()}"/>')
    exif = Image.Exif()
    exif.get_ifd(0x8769)[0xA405] = int(round(focal_35mm))
    path.write_bytes(jpeg_bytes(photo, xmp_packet(body), exif.tobytes()))
    return path


def test_a_dynamic_depth_jpeg_gives_its_depth_and_its_intrinsics(tmp_path, rgbd):
    depth, _, photo = rgbd
    got = read_phone(dynamic_depth(tmp_path / "dd.jpg", photo, depth))
    seen = np.isfinite(depth) & (depth < FAR_M)
    assert got.metric and got.image.shape == photo.shape
    assert np.nanmax(np.abs(got.depth[seen] - depth[seen])) < (FAR_M - NEAR_M) / 65535 + 1e-4
    np.testing.assert_allclose(got.K, K, atol=1e-6)
    assert any("Dynamic Depth" in s for s in got.said)


def test_a_gdepth_jpeg_gives_its_depth_and_exif_gives_the_focal_length(tmp_path, rgbd):
    depth, _, photo = rgbd
    f35 = F / math.hypot(W, H) * FILM_DIAGONAL_MM
    got = read_phone(gdepth(tmp_path / "g.jpg", photo, depth, f35))
    seen = np.isfinite(depth) & (depth < FAR_M)
    inv = lambda z: 1.0 / z  # noqa: E731  (8-bit RangeInverse steps are even in 1/z)
    assert np.max(np.abs(inv(got.depth[seen]) - inv(depth[seen]))) < (1 / NEAR_M - 1 / FAR_M) / 255
    assert got.K[0, 0] == pytest.approx(F, rel=round(f35) and abs(round(f35) - f35) / f35 + 1e-6)
    assert any("35 mm" in s for s in got.said)


@pytest.mark.gl
@pytest.mark.parametrize("kind", ["dynamic depth", "gdepth"])
def test_the_command_snows_a_phone_photo_with_no_depth_file(tmp_path, capsys, rgbd, kind):
    depth, world, photo = rgbd
    path = (dynamic_depth(tmp_path / "p.jpg", photo, depth) if kind == "dynamic depth"
            else gdepth(tmp_path / "p.jpg", photo, depth, F / math.hypot(W, H) * FILM_DIAGONAL_MM))
    rc, out, err = run(capsys, "photo", str(path), "-o", str(tmp_path / "o.png"), "--aov", str(tmp_path / "aov"))
    assert rc in (0, None), err
    assert "depth: the" in out
    snow = np.load(tmp_path / "aov" / "snow.npy")
    assert snow.shape == (H, W)
    floor = np.abs(world[..., 1]) < 1e-3
    top = np.abs(world[..., 1] - 0.6) < 1e-3
    assert np.mean(snow[floor | top] >= 0.5) > 0.8
    assert np.asarray(Image.open(tmp_path / "o.png")).shape == (H, W, 3)


def test_a_photo_without_its_own_depth_is_one_line(tmp_path, capsys):
    Image.fromarray(np.zeros((20, 30, 3), np.uint8)).save(tmp_path / "plain.jpg")
    out = tmp_path / "o.png"
    rc, _, err = run(capsys, "photo", str(tmp_path / "plain.jpg"), "-o", str(out))
    assert_user_error(rc, err, out, "plain.jpg", "has no depth of its own", "--depth")


@pytest.mark.skipif(not PUG.is_file(), reason="make fetches pillow-heif's portrait photo (tests/data/fetched)")
def test_an_iphone_portrait_gives_metric_depth_from_its_disparity():
    got = read_phone(PUG)
    assert got.image.shape == (3024, 4032, 3) and got.depth.shape == (3024, 4032) and got.metric
    # Apple's disparity from 1.498 to 4.383 1/m: the pug and its bed 0.23 to 0.67 m away
    assert 0.2 < np.nanmin(got.depth) and np.nanmax(got.depth) < 0.7
    # EXIF: 26 mm in 35 mm terms over a 4032 x 3024 frame
    assert got.K[0, 0] == pytest.approx(26.0 / FILM_DIAGONAL_MM * math.hypot(4032, 3024), rel=1e-6)


@pytest.mark.gl
@pytest.mark.skipif(not PUG.is_file(), reason="make fetches pillow-heif's portrait photo (tests/data/fetched)")
def test_the_command_snows_an_iphone_portrait_and_writes_its_snow_per_pixel(tmp_path, capsys):
    out = tmp_path / "pug.png"
    rc, stdout, err = run(capsys, "photo", str(PUG), "-o", str(out), "--aov", str(tmp_path / "aov"))
    assert rc in (0, None), err
    assert "the HEIF's depth image" in stdout and "35 mm" in stdout
    snow = np.load(tmp_path / "aov" / "snow.npy")
    snowy = np.asarray(Image.open(out))
    assert snow.shape == (3024, 4032) and snowy.shape == (3024, 4032, 3)
    assert 0.05 < np.mean(snow >= 0.5) < 0.95


def test_a_gdepth_map_in_the_extended_xmp_is_put_together_from_its_chunks(tmp_path, rgbd):
    """Phones put GDepth:Data in the extended XMP (XMP part 3: APP1 chunks of at most 64 kB
    after a GUID, the full length and the chunk's offset), as here in three chunks."""
    import hashlib

    depth, _, photo = rgbd
    with np.errstate(divide="ignore"):
        v = (FAR_M - FAR_M * NEAR_M / depth) / (FAR_M - NEAR_M)
    data = base64.b64encode(png_bytes(np.rint(np.clip(np.nan_to_num(v, nan=0.0), 0, 1) * 255).astype(np.uint8)))
    extended = xmp_packet('<rdf:Description rdf:about="" xmlns:GDepth="http://ns.google.com/photos/1.0/depth/" '
                          f'GDepth:Data="{data.decode()}"/>')
    guid = hashlib.md5(extended).hexdigest().upper().encode()
    main = xmp_packet('<rdf:Description rdf:about="" xmlns:GDepth="http://ns.google.com/photos/1.0/depth/" '
                      'xmlns:xmpNote="http://ns.adobe.com/xmp/note/" '
                      f'xmpNote:HasExtendedXMP="{guid.decode()}" GDepth:Format="RangeInverse" '
                      f'GDepth:Near="{NEAR_M}" GDepth:Far="{FAR_M}" GDepth:Mime="image/png"/>')
    exif = Image.Exif()
    exif.get_ifd(0x8769)[0xA405] = 30
    jpeg = jpeg_bytes(photo, main, exif.tobytes())
    size = -(-len(extended) // 3)
    segments = b""
    for offset in range(0, len(extended), size):
        body = (b"http://ns.adobe.com/xmp/extension/\x00" + guid + len(extended).to_bytes(4, "big")
                + offset.to_bytes(4, "big") + extended[offset:offset + size])
        segments += b"\xff\xe1" + (len(body) + 2).to_bytes(2, "big") + body
    path = tmp_path / "ext.jpg"
    path.write_bytes(jpeg[:2] + segments + jpeg[2:])       # right after the start of image
    got = read_phone(path)
    seen = np.isfinite(depth) & (depth < FAR_M)
    assert np.max(np.abs(1.0 / got.depth[seen] - 1.0 / depth[seen])) < (1 / NEAR_M - 1 / FAR_M) / 255
