"""`snowcover export SPLAT -o OUT.ply|.spz|.glb`: the input's Gaussians first, in order,
every property kept, then the snow Gaussians; read back by gsply and plyfile, and read and
converted by PlayCanvas' splat-transform (npm), the splats' own client."""

from __future__ import annotations

import json
import os
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
from plyfile import PlyData, PlyElement

from snowcover import cli

pytestmark = pytest.mark.gl
SPLAT_TRANSFORM = Path(os.environ.get("SPLAT_TRANSFORM", Path(__file__).parents[2] / ".ci" / "node" / "node_modules"
                                      / ".bin" / "splat-transform"))
NO_CLIENT = ("PlayCanvas' splat-transform is not installed, so no splat was converted by it (npm install --prefix "
             ".ci/node @playcanvas/splat-transform; .ci/run does)")


@pytest.fixture(scope="module")
def table_splat(tmp_path_factory):
    """The table scene's splat as a 3DGS PLY of SH degree 1 with a trainer's extra property
    in front of the usual ones (gsply reads the usual layout only: see ``plain``)."""
    from snowcover.demo.shapes import table_scene
    from snowcover.splat import splat_from_scene
    from snowcover.splat.axes import ply_properties
    from snowcover.splat.axes import file_encoding

    splat = splat_from_scene(table_scene(), 0.12, seed=5, floaters=0.02)
    enc = list(file_encoding(splat.gaussians, np.eye(3)))
    rng = np.random.default_rng(0)
    enc[4] = np.concatenate([enc[4], rng.normal(size=(len(enc[0]), 3, 3)) * 0.05], axis=1)  # degree 1
    props = ply_properties(*enc)
    out = np.zeros(len(props), dtype=[("trainer_id", "<i4")] + props.dtype.descr)
    for n in props.dtype.names:
        out[n] = props[n]
    out["trainer_id"] = np.arange(len(out))
    folder = tmp_path_factory.mktemp("splat")
    PlyData([PlyElement.describe(out, "vertex")]).write(str(folder / "table.ply"))
    PlyData([PlyElement.describe(props, "vertex")]).write(str(folder / "plain.ply"))
    return folder / "table.ply", out


@pytest.fixture(scope="module")
def plain(table_splat):
    """The same splat in the usual 3DGS layout, nothing else."""
    return table_splat[0].with_name("plain.ply")


def export(src, out, *more):
    assert cli.main(["export", str(src), "-o", str(out), *more]) == 0


def test_the_ply_keeps_every_input_gaussian_then_adds_snow(table_splat, tmp_path):
    src, written = table_splat
    out = tmp_path / "snowy.ply"
    export(src, out, "--seed", "2")
    v = PlyData.read(str(out))["vertex"].data
    n = len(written)
    assert v.dtype.names == written.dtype.names + ("snow",)
    for name in written.dtype.names:  # bit for bit but the colour the snow changes
        if not name.startswith("f_"):
            assert np.array_equal(v[name][:n], written[name]), name
    assert np.array_equal(v["trainer_id"][:n], np.arange(n))
    cover = v["snow"][:n]
    assert 0.3 < np.mean(cover >= 0.5) < 0.95 and cover.min() >= 0 and cover.max() <= 1
    # where the cover is thin the colour moved towards the snow's; where there is none it stayed
    none = cover == 0
    assert np.array_equal(v["f_dc_0"][:n][none], written["f_dc_0"][none])
    assert np.all(v["f_dc_0"][:n][cover > 0.9] > written["f_dc_0"][cover > 0.9])
    added = v[n:]
    assert len(added) == np.sum(cover >= 0.5) and np.all(added["snow"] == 1)  # one on each covered one
    assert np.all(added["trainer_id"] == 0)
    # --snow-only: those snow Gaussians alone, the same ones
    only = tmp_path / "only.ply"
    export(src, only, "--seed", "2", "--snow-only")
    o = PlyData.read(str(only))["vertex"].data
    assert len(o) == len(added) and np.array_equal(o["x"], added["x"]) and np.all(o["snow"] == 1)


def test_gsply_reads_the_ply_and_the_spz_with_its_coverage_beside(table_splat, plain, tmp_path):
    import gsply

    src, written = plain, table_splat[1]
    export(src, tmp_path / "s.ply")
    export(src, tmp_path / "s.spz")
    ply, spz = gsply.plyread(str(tmp_path / "s.ply")), gsply.read_spz(str(tmp_path / "s.spz"))
    cover = np.load(tmp_path / "s.snow.npy")
    assert len(ply.means) == len(spz.means) == len(cover) > len(written)
    np.testing.assert_allclose(spz.means, ply.means, atol=1e-3)
    v = PlyData.read(str(tmp_path / "s.ply"))["vertex"].data
    np.testing.assert_array_equal(ply.means, np.stack([v["x"], v["y"], v["z"]], axis=1))
    np.testing.assert_array_equal(cover, PlyData.read(str(tmp_path / "s.ply"))["vertex"].data["snow"])


def glb_json(path):
    raw = path.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    return json.loads(raw[20:20 + n]), raw[20 + n + 8:]


def test_the_glb_is_khr_gaussian_splatting_with_the_snow(table_splat, tmp_path):
    from snowcover.splat import read_splat

    src, _ = table_splat
    export(src, tmp_path / "s.glb")
    export(src, tmp_path / "s.ply")
    doc, blob = glb_json(tmp_path / "s.glb")
    prim = doc["meshes"][0]["primitives"][0]
    assert doc["extensionsUsed"] == ["KHR_gaussian_splatting"] and prim["mode"] == 0
    assert prim["extensions"]["KHR_gaussian_splatting"]["kernel"] == "ellipse"
    a = prim["attributes"]
    for k in ("POSITION", "COLOR_0", "KHR_gaussian_splatting:ROTATION", "KHR_gaussian_splatting:SCALE",
              "KHR_gaussian_splatting:OPACITY", "KHR_gaussian_splatting:SH_DEGREE_0_COEF_0", "_SNOW",
              *(f"KHR_gaussian_splatting:SH_DEGREE_1_COEF_{i}" for i in range(3))):
        assert k in a, k

    def accessor(name):
        acc = doc["accessors"][a[name]]
        view = doc["bufferViews"][acc["bufferView"]]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc["type"]]
        return np.frombuffer(blob, np.float32, acc["count"] * width, view["byteOffset"]).reshape(acc["count"], -1)

    back = read_splat(tmp_path / "s.ply").gaussians  # the PLY's Gaussians, y up as the GLB's
    np.testing.assert_allclose(accessor("POSITION"), back.means, atol=1e-6)
    np.testing.assert_allclose(accessor("KHR_gaussian_splatting:SCALE"), back.scales, rtol=1e-5)
    np.testing.assert_allclose(accessor("KHR_gaussian_splatting:ROTATION"), back.rotations[:, [1, 2, 3, 0]],
                               atol=1e-6)
    snow = PlyData.read(str(tmp_path / "s.ply"))["vertex"].data["snow"]
    np.testing.assert_array_equal(accessor("_SNOW")[:, 0], snow)
    np.testing.assert_allclose(accessor("KHR_gaussian_splatting:OPACITY")[:, 0], back.opacities, atol=1e-6)
    np.testing.assert_allclose(accessor("KHR_gaussian_splatting:SH_DEGREE_1_COEF_2"), back.sh[:, 3], atol=1e-6)
    assert "rotation" not in doc["nodes"][0]  # a y-up file: glTF's own axes


def test_a_z_up_splat_is_written_back_in_its_axes_snow_gaussians_too(table_splat, tmp_path):
    """Read z up, snowed, written: the PLY is in the file's z-up axes, its snow Gaussians
    too (read back z up they lie where the snow put them); the GLB keeps the file's axes
    under a node turning them y up."""
    from snowcover.engine import Engine
    from snowcover.scene import Z_UP_TO_Y_UP
    from snowcover.splat import read_splat
    from snowcover.splat.draw import snow
    from snowcover.formats.splat import write_splat
    from snowcover.params import SnowParams

    from splat_helpers import write_in_axes

    plain = read_splat(table_splat[0].with_name("plain.ply"))
    write_in_axes(plain, tmp_path / "z.ply", Z_UP_TO_Y_UP.T)  # the table in z-up axes
    scene = read_splat(tmp_path / "z.ply", up="z")
    with Engine() as engine:
        made = snow(engine, scene, SnowParams(seed=2))
    write_splat(scene, made, tmp_path / "zs.ply")
    write_splat(scene, made, tmp_path / "zs.glb")
    back = read_splat(tmp_path / "zs.ply", up="z").gaussians
    np.testing.assert_allclose(back.means, made.snowy.means, atol=1e-5)
    same = np.abs(np.einsum("ij,ij->i", back.rotations, made.snowy.rotations))  # q and -q: one turn
    np.testing.assert_allclose(same, 1.0, atol=1e-5)
    v = PlyData.read(str(tmp_path / "zs.ply"))["vertex"].data
    assert np.ptp(v["z"]) > 1.0 and np.ptp(v["y"]) > 5.0  # z up in the file: the table 1.1 m tall
    doc, _ = glb_json(tmp_path / "zs.glb")
    from scipy.spatial.transform import Rotation

    turn = Rotation.from_quat(doc["nodes"][0]["rotation"]).as_matrix()
    np.testing.assert_allclose(turn, Z_UP_TO_Y_UP, atol=1e-6)  # file -> glTF's y up


@pytest.mark.skipif(not SPLAT_TRANSFORM.exists(), reason=NO_CLIENT)
def test_splat_transform_reads_and_converts_what_export_writes(table_splat, tmp_path):
    src, _ = table_splat
    for ext in (".ply", ".spz", ".glb"):
        export(src, tmp_path / f"s{ext}")
    counts = {}
    for ext in (".ply", ".spz", ".glb"):
        info = subprocess.run([str(SPLAT_TRANSFORM), "-q", str(tmp_path / f"s{ext}"), "--info", "json", "null"],
                              capture_output=True, text=True, timeout=120)
        assert info.returncode == 0, info.stderr
        doc = json.loads(info.stdout[info.stdout.index("{"):info.stdout.rindex("}") + 1])
        counts[ext] = doc["numGaussians"]
        if ext == ".ply":
            assert {"name": "snow", "type": "float32"} in doc["extraColumns"]
        # each written file converted to another of splat-transform's formats
        for to in {".ply": (".compressed.ply",), ".spz": (".glb",), ".glb": (".ply", ".spz")}[ext]:
            made = tmp_path / f"c{ext[1:]}{to}"
            run = subprocess.run([str(SPLAT_TRANSFORM), "-q", "-w", str(tmp_path / f"s{ext}"), str(made)],
                                 capture_output=True, text=True, timeout=120)
            assert run.returncode == 0 and made.stat().st_size > 0, (ext, to, run.stderr)
    assert len(set(counts.values())) == 1 and counts[".ply"] > 0
