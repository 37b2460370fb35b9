"""Splat files in and out, without GL: the 3DGS PLY layout by plyfile, PlayCanvas'
compressed PLY and SPZ by gsply, a PLY mesh still a mesh, the axes of a z-up file, and
every broken file one line and exit status 2 with nothing written."""

from __future__ import annotations

import numpy as np
import pytest
from plyfile import PlyData, PlyElement

from snowcover import cli
from snowcover.errors import InputError
from snowcover.formats import load
from snowcover.splat import read_splat
from snowcover.splat.gaussians import SH_C0, SplatScene
from snowcover.splat.axes import ply_properties
from snowcover.splat.read import REQUIRED
from snowcover.formats.splat import write_splat

N = 40


def gaussians(n=N, degree=1, seed=0):
    """(means, log scales, quaternions w first (not unit), logit opacities, sh (n, k, 3))."""
    rng = np.random.default_rng(seed)
    k = (degree + 1) ** 2
    return (rng.uniform(-2, 2, (n, 3)), rng.uniform(-4, -1, (n, 3)), rng.normal(size=(n, 4)) * 3.0,
            rng.normal(size=n), rng.normal(size=(n, k, 3)) * 0.3)


def write_3dgs(path, parts, extra=("nx", "ny", "nz"), drop=()):
    props = ply_properties(*parts)
    names = [n for n in props.dtype.names if n not in drop]
    out = np.zeros(len(props), dtype=[(n, "<f4") for n in [*extra[:1], *names, *extra[1:]]])
    for n in names:
        out[n] = props[n]
    for i, n in enumerate(extra):
        out[n] = i + 0.5
    PlyData([PlyElement.describe(out, "vertex")]).write(str(path))
    return out


def test_a_3dgs_ply_reads_as_its_layout_says(tmp_path):
    parts = means, log_s, q, logit, sh = gaussians(degree=2)
    write_3dgs(tmp_path / "s.ply", parts)
    scene = load(tmp_path / "s.ply")
    assert isinstance(scene, SplatScene) and scene.source == str(tmp_path / "s.ply")
    g = scene.gaussians
    assert len(g) == N and g.sh_degree == 2
    np.testing.assert_allclose(g.means, means, atol=1e-6)
    np.testing.assert_allclose(g.scales, np.exp(log_s), rtol=1e-5)
    np.testing.assert_allclose(g.opacities, 1 / (1 + np.exp(-logit)), atol=1e-6)
    unit = q / np.linalg.norm(q, axis=1, keepdims=True)
    np.testing.assert_allclose(g.rotations, unit, atol=1e-6)
    # f_rest is channel-major in the file (all red, then green, then blue): sh[:, j, c]
    np.testing.assert_allclose(g.sh, sh, atol=1e-6)
    # the thin axis is the rotation's column of the shortest scale
    k = np.argmin(log_s, axis=1)
    w, x, y, z = unit.T
    r = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], 1),
                  np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], 1),
                  np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], 1)], 1)  # columns
    np.testing.assert_allclose(g.thin_axis, r[np.arange(N), k], atol=1e-5)


def test_a_mesh_ply_is_still_a_mesh(tmp_path):
    import trimesh

    trimesh.creation.box().export(tmp_path / "box.ply")
    scene = load(tmp_path / "box.ply")
    assert not isinstance(scene, SplatScene) and scene.triangle_count == 12


def test_compressed_ply_and_spz_read_through_gsply(tmp_path):
    import gsply

    means, log_s, q, logit, sh = gaussians(degree=0)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    data = gsply.GSData(means=means.astype("f4"), scales=log_s.astype("f4"), quats=q.astype("f4"),
                        opacities=logit.astype("f4"), sh0=sh[:, 0].astype("f4"), shN=np.zeros((N, 0, 3), "f4"))
    (tmp_path / "c.compressed.ply").write_bytes(gsply.compress_to_bytes(data))
    gsply.write_spz(str(tmp_path / "s.spz"), data)
    for name, tol in (("c.compressed.ply", 0.05), ("s.spz", 0.02)):
        g = load(tmp_path / name).gaussians
        assert len(g) == N
        np.testing.assert_allclose(g.means, means, atol=tol * 4)  # (quantised positions)
        np.testing.assert_allclose(g.base_colors(), np.maximum(0.5 + SH_C0 * sh[:, 0], 0), atol=0.05)
        np.testing.assert_allclose(g.opacities, 1 / (1 + np.exp(-logit)), atol=0.05)


def test_a_z_up_splat_is_turned_and_written_back_in_its_own_axes(tmp_path):
    parts = gaussians(degree=1)
    written = write_3dgs(tmp_path / "z.ply", parts)
    scene = read_splat(tmp_path / "z.ply", up="z")
    np.testing.assert_allclose(scene.gaussians.means[:, 1], parts[0][:, 2], atol=1e-6)  # file z is world y
    # the thin axis turns with the means: its file z is the world's y
    flat = read_splat(tmp_path / "z.ply").gaussians.thin_axis
    np.testing.assert_allclose(np.abs(scene.gaussians.thin_axis[:, 1]), np.abs(flat[:, 2]), atol=1e-5)
    write_splat(scene, None, tmp_path / "back.ply")
    back = PlyData.read(str(tmp_path / "back.ply"))["vertex"].data
    assert back.dtype.names == written.dtype.names + ("snow",)  # every property, in the file's order
    for n in written.dtype.names:  # the input's own values, bit for bit
        assert np.array_equal(back[n], written[n]), n
    assert np.all(back["snow"] == 0)


@pytest.mark.parametrize("case, said", [
    ("partial", "declares some Gaussian splat properties .* but not rot_0, rot_1, rot_2, rot_3"),
    ("nan", "Gaussian 3 has a position that is not a finite number"),
    ("inf scale", "Gaussian 5 has a scale that is not a finite number"),
    ("zero quaternion", "Gaussian 7 has a rotation quaternion of zero length"),
    ("rest", "has 7 f_rest_\\* properties"),
    ("empty", "the splat has no Gaussians"),
    ("short spz", "cut short or corrupt"),
    ("cut ply", "is not a readable PLY splat"),
])
def test_a_broken_splat_is_one_line_and_exit_2(tmp_path, capsys, case, said):
    import gsply

    parts = list(gaussians(degree=0))
    path = tmp_path / "bad.ply"
    if case == "partial":
        write_3dgs(path, parts, drop=("rot_0", "rot_1", "rot_2", "rot_3"))
    elif case in ("nan", "inf scale", "zero quaternion"):
        k, i = {"nan": (0, 3), "inf scale": (1, 5), "zero quaternion": (2, 7)}[case]
        parts[k] = parts[k].copy()
        parts[k][i] = np.nan if case == "nan" else np.inf if k == 1 else 0.0
        write_3dgs(path, parts)
    elif case == "rest":
        write_3dgs(path, parts, extra=("f_rest_0", "f_rest_1", "f_rest_2", "f_rest_3", "f_rest_4", "f_rest_5",
                                       "f_rest_6"))
    elif case == "empty":
        write_3dgs(path, [p[:0] for p in parts])
    elif case == "short spz":
        path = tmp_path / "bad.spz"
        q = parts[2] / np.linalg.norm(parts[2], axis=1, keepdims=True)
        gsply.write_spz(str(path), gsply.GSData(
            means=parts[0].astype("f4"), scales=parts[1].astype("f4"), quats=q.astype("f4"),
            opacities=parts[3].astype("f4"), sh0=parts[4][:, 0].astype("f4"), shN=np.zeros((N, 0, 3), "f4")))
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    else:
        write_3dgs(path, parts)
        path.write_bytes(path.read_bytes()[:-300])
    out = tmp_path / "out.ply"
    assert cli.main(["export", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0], err
    import re

    assert re.search(said, err[0]), err[0]
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == [path.name]
    with pytest.raises(InputError):
        load(path)


def test_every_required_property_is_named_where_missing(tmp_path):
    for gone in REQUIRED[3:]:
        write_3dgs(tmp_path / "p.ply", gaussians(degree=0), drop=(gone,))
        with pytest.raises(InputError, match=f"but not {gone}"):
            load(tmp_path / "p.ply")


@pytest.mark.parametrize("argv, said", [
    (["render", "{s}", "-o", "{o}.png", "--max-edge", "0.5"], "--max-edge splits a mesh's faces"),
    (["animate", "{s}", "-o", "{o}.gif", "--timeline", "{t}"], "--timeline: a snowfall runs on meshes"),
    (["lidar", "{s}", "-o", "{o}.bin", "--origin", "0,1,0"], "is a splat: the LiDAR's rays meet triangles"),
    (["export", "{s}", "-o", "{o}.glb", "--bake"], "--bake is for meshes"),
    (["export", "{s}", "-o", "{o}.obj"], "unsupported output type .obj"),
])
def test_what_is_for_meshes_is_one_line_for_a_splat(tmp_path, capsys, argv, said):
    write_3dgs(tmp_path / "s.ply", gaussians(degree=0))
    (tmp_path / "t.toml").write_text("duration_h = 1\nrate_m_per_h = 0.1\n")
    args = [a.format(s=tmp_path / "s.ply", o=tmp_path / "out", t=tmp_path / "t.toml") for a in argv]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.ply", "t.toml"]


def test_a_point_cloud_with_opacity_is_a_point_cloud(tmp_path):
    cloud = np.zeros(5, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("opacity", "<f4")])
    PlyData([PlyElement.describe(cloud, "vertex")]).write(str(tmp_path / "c.ply"))
    with pytest.raises(InputError, match="contains no triangles"):
        load(tmp_path / "c.ply")


def test_a_scale_logged_past_any_size_is_broken(tmp_path):
    parts = list(gaussians(degree=0))
    parts[1] = parts[1].copy()
    parts[1][2] = (30.0, -3.0, -3.0)  # e^30 m: a trillion metres across
    write_3dgs(tmp_path / "s.ply", parts)
    with pytest.raises(InputError, match="Gaussian 2 is 1.07e\\+13 world units across"):
        load(tmp_path / "s.ply")


def test_the_scalar_noise_is_the_mean_of_the_vector_noise():
    from snowcover.snow.noise import noise_volume, octave_noise, octave_scalar_noise, scalar_noise

    v = noise_volume(3, 32)
    p = np.random.default_rng(0).uniform(-5, 5, (5000, 3))
    for octaves in (1, 3):
        np.testing.assert_allclose(octave_scalar_noise(v, p, octaves), scalar_noise(octave_noise(v, p, octaves)),
                                   atol=1e-6)


def test_the_snowy_threshold_is_the_labels_and_the_masks():
    from snowcover.lidar.labels import SNOW_LABEL_THRESHOLD
    from snowcover.splat.truth import SNOWY

    assert SNOWY == SNOW_LABEL_THRESHOLD
