"""The drives page's figure: one frame of a recorded street drive, snowed in both sensors.

    .venv/bin/python docs/drive_figure.py     # writes docs/images/drive_frame.png, prints the figures

The drive is the demo street (src/snowcover/demo/street.py: a canopy over part of the road,
a bridge across it, a parked and a moving car) recorded by snowcover's own caster
(drive/record.py: an OS1-64 at 1.73 m and a camera on the rig, 16 frames over 100 m), then
snowed by ``snowcover drive`` with 0.3 m of snow. The panels: the camera's frame as recorded
and snowed; its mask and the snowy sweep's returns drawn on the snowy frame; the frame's sweep
from above before and after, coloured by class in SemanticKITTI's colours (accumulated snow
white; road magenta, buildings and the canopy orange, cars blue). Points are drawn lowest
first.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from snowcover import cli
from snowcover.drive import kitti
from snowcover.drive.record import street_drive

OUT = Path(__file__).resolve().parent / "images" / "drive_frame.png"
#: The drive: frames, image size, snow depth (m); the frame shown.
FRAMES, SIZE, DEPTH_M, SHOWN = 16, (720, 216), 0.3, 4
#: The bird's-eye panels: the sensor frame's x (forward) in [-BACK_M, AHEAD_M] to the right,
#: y (left) in [-SIDE_M, SIDE_M] up; pixels a metre; a point's square, pixels.
BACK_M, AHEAD_M, SIDE_M, PX_PER_M, POINT_PX = 5.0, 31.0, 10.0, 10, 2
#: SemanticKITTI's colours (its semantic-kitti.yaml, there BGR) as RGB; snow white.
COLOURS = {0: (0, 0, 0), 10: (100, 150, 245), 40: (255, 0, 255), 48: (75, 0, 75), 50: (255, 200, 0),
           52: (255, 150, 0), 111: (255, 255, 255), 252: (100, 150, 245)}
BACKGROUND, TEXT = (24, 26, 32), (230, 230, 235)


def bird(xyz: np.ndarray, labels: np.ndarray, title: str) -> Image.Image:
    w, h = int((BACK_M + AHEAD_M) * PX_PER_M), int(2 * SIDE_M * PX_PER_M)
    image = Image.new("RGB", (w, h), BACKGROUND)
    order = np.argsort(xyz[:, 2])
    p, cls = xyz[order], (labels[order] & kitti.CLASS_MASK)
    col = ((p[:, 0] + BACK_M) * PX_PER_M).astype(int)
    row = ((SIDE_M - p[:, 1]) * PX_PER_M).astype(int)
    pixels = np.asarray(image).copy()
    colours = np.array([COLOURS.get(int(c), (128, 128, 128)) for c in np.unique(cls)], np.uint8)
    index = np.searchsorted(np.unique(cls), cls)
    for dy in range(POINT_PX):
        for dx in range(POINT_PX):
            r, c = row + dy, col + dx
            ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            pixels[r[ok], c[ok]] = colours[index[ok]]
    image = Image.fromarray(pixels)
    ImageDraw.Draw(image).text((6, 4), title, fill=TEXT)
    return image


def projected(log: Path, image: Image.Image, xyz: np.ndarray, labels: np.ndarray) -> Image.Image:
    """The snowy sweep's returns drawn over the (dimmed) snowy frame through calib.txt, by class."""
    calib = kitti.read_calib(log / "calib.txt")
    cam0 = np.column_stack([xyz, np.ones(len(xyz))]) @ calib["Tr"].T
    uvw = cam0 @ calib["P2"].T
    front = cam0[:, 2] > 0.5
    u = (uvw[front, 0] / uvw[front, 2]).astype(int)
    v = (uvw[front, 1] / uvw[front, 2]).astype(int)
    cls = labels[front] & kitti.CLASS_MASK
    pixels = (np.asarray(image).astype(np.float32) * 0.35).astype(np.uint8)
    ok = (u >= 0) & (v >= 0) & (u < image.width) & (v < image.height)
    for c in np.unique(cls[ok]):
        pick = ok & (cls == c)
        pixels[v[pick], u[pick]] = COLOURS.get(int(c), (128, 128, 128))
    out = Image.fromarray(pixels)
    ImageDraw.Draw(out).text((6, 4), "the snowy sweep on the snowy frame", fill=TEXT)
    return out


def measured(log: Path, out: Path) -> list[str]:
    """The figures the tests assert (tests/drive/test_drive_street.py), on this run."""
    import math

    from snowcover.demo.street import BRIDGE_M, CANOPY_M, open_road, under_shelter
    from snowcover.drive.record import street_poses
    from snowcover.params import SnowParams

    rim = max(CANOPY_M, BRIDGE_M) * math.tan(math.radians(SnowParams().fall_spread_deg)) + 0.3
    calib = kitti.read_calib(log / "calib.txt")
    tally = {k: [] for k in ("open rise", "open 111", "sheltered kept", "blocked", "walls kept", "mask open",
                             "mask sheltered", "snow on mask", "moving car on mask")}
    for i, pose in enumerate(street_poses(FRAMES)):
        stem = f"{i:06d}"
        a, b = kitti.read_sweep(log / "velodyne" / f"{stem}.bin"), kitti.read_sweep(out / "velodyne" / f"{stem}.bin")
        la = kitti.read_label_file(log / "labels" / f"{stem}.label", len(a)) & kitti.CLASS_MASK
        lb = kitti.read_label_file(out / "labels" / f"{stem}.label", len(b)) & kitti.CLASS_MASK
        wa, wb = a[:, :3] @ pose[:3, :3].T + pose[:3, 3], b[:, :3] @ pose[:3, :3].T + pose[:3, 3]
        rise = wb[:, 1] - wa[:, 1]
        road = la == 40
        op = road & open_road(wa[:, 0], wa[:, 2], 0.5)
        under = road & under_shelter(wa[:, 0], wa[:, 2], rim)
        still = under & under_shelter(wb[:, 0], wb[:, 2], rim)
        tally["open rise"].append(np.abs(rise[op] - DEPTH_M) <= 0.15 * DEPTH_M)
        tally["open 111"].append(lb[op] == 111)
        tally["sheltered kept"].append((rise[still] <= 0.01) & (lb[still] == la[still]))
        tally["blocked"].append(~still[under])
        wall = (la == 50) & (wa[:, 1] > 2 * DEPTH_M)
        tally["walls kept"].append(lb[wall] == 50)
        mask = np.asarray(Image.open(out / "mask_2" / f"{stem}.png")) == 255
        for name, pts, pick in (("mask open", a, op), ("mask sheltered", a, still), ("snow on mask", b, lb == 111),
                                ("moving car on mask", a, la == 252)):
            cam0 = np.column_stack([pts[:, :3], np.ones(len(pts))]) @ calib["Tr"].T
            uvw = cam0 @ calib["P2"].T
            with np.errstate(divide="ignore", invalid="ignore"):
                u, v = np.round(uvw[:, 0] / uvw[:, 2]), np.round(uvw[:, 1] / uvw[:, 2])
            ok = pick & (cam0[:, 2] > 0.5) & (u >= 0) & (v >= 0) & (u < SIZE[0]) & (v < SIZE[1])
            tally[name].append(mask[v[ok].astype(int), u[ok].astype(int)])
    return [f"{k}: {np.concatenate(v).mean():.1%} of {len(np.concatenate(v)):,}" for k, v in tally.items()]


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        log = street_drive(Path(tmp) / "log", FRAMES, "os1-64", SIZE)
        out = Path(tmp) / "snowy"
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            assert cli.main(["drive", str(log), "-o", str(out), "--snow-depth", str(DEPTH_M)]) in (0, None)
        stem = f"{SHOWN:06d}"
        clean = Image.open(log / "image_2" / f"{stem}.png").convert("RGB")
        snowy = Image.open(out / "image_2" / f"{stem}.png").convert("RGB")
        mask = Image.open(out / "mask_2" / f"{stem}.png").convert("RGB")
        a = kitti.read_sweep(log / "velodyne" / f"{stem}.bin")
        b = kitti.read_sweep(out / "velodyne" / f"{stem}.bin")
        la = kitti.read_label_file(log / "labels" / f"{stem}.label", len(a))
        lb = kitti.read_label_file(out / "labels" / f"{stem}.label", len(b))
        before, after = bird(a[:, :3], la, "the sweep as recorded"), bird(b[:, :3], lb, "snowed: white = 111")
        doc = json.loads((out / "snow.json").read_text())
        w = SIZE[0]
        sheet = Image.new("RGB", (w * 2, SIZE[1] * 2 + before.height), BACKGROUND)
        sheet.paste(clean, (0, 0))
        sheet.paste(snowy, (w, 0))
        sheet.paste(mask, (0, SIZE[1]))
        sheet.paste(projected(log, snowy, b[:, :3], lb), (w, SIZE[1]))
        sheet.paste(before.resize((w, before.height)), (0, SIZE[1] * 2))
        sheet.paste(after.resize((w, after.height)), (w, SIZE[1] * 2))
        OUT.parent.mkdir(parents=True, exist_ok=True)
        sheet.save(OUT, optimize=True)
        record = doc["frames"][SHOWN]
        print(f"wrote {OUT}", file=sys.stderr)
        print(f"frame {SHOWN}: {record['returns']:,} returns, {record['moved']:,} moved by the snow, "
              f"{record['snow_returns']:,} labelled 111, mean rise along the beam {record['mean_rise_m']:.2f} m; "
              f"the mask covers {record['mask_share']:.0%} of the image")
        fused = doc["fused_surface"]
        print(f"fused surface: {fused['triangles_extracted']:,} triangles extracted, {fused['triangles']:,} kept "
              f"({fused['returns_left_out']:,} returns of moving classes left out)")
        print(printed.getvalue().strip())
        print("the figures tests/drive/test_drive_street.py asserts, on this run:")
        print("\n".join(measured(log, out)))


if __name__ == "__main__":
    main()
