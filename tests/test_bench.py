"""`snowcover bench` runs and writes JSON other tools can rely on (no timings are checked)."""

import json

import pytest

from snowcover.bench import bench_scene, standin_mesh
from snowcover.cli import main


def test_standin_is_closed_and_about_16k_triangles():
    import trimesh

    m = standin_mesh()
    t = trimesh.Trimesh(m.positions, m.faces)
    assert 15_000 <= len(m.faces) <= 17_000
    assert t.is_watertight
    scene = bench_scene(m)
    assert len(scene.meshes) == 3 and scene.bounds[0][1] == 0.0


@pytest.mark.gl
def test_bench_runs_and_writes_valid_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    # one round keeps the test short; the default, three rounds, is the parser's (below)
    assert main(["bench", "--frames", "3", "--rounds", "1", "--sizes", "64x64,96x64", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["rounds"] == 1
    import inspect

    from snowcover.bench import run as run_bench

    assert inspect.signature(run_bench).parameters["rounds"].default == 3  # by default: in turn three times
    for key, kind in (("renderer", str), ("gl_version", str), ("cpus", int), ("results", list)):
        assert isinstance(report[key], kind), key
    variants = {r["variant"] for r in report["results"]}
    assert {"full", "plain", "ring5", "ring9", "ring17", "packed_ring", "cube_map", "method2",
            "sky_every_frame", "forward", "paper"} <= variants
    assert {r["size"] for r in report["results"]} == {"64x64", "96x64"}
    for r in report["results"]:
        assert r["fps"] > 0 and r["frames"] == 3 and r["triangles"] > 30_000
        assert set(r["ms"]) >= {"sky", "surface", "readback", "frame"}
        assert abs(sum(r["ms"][k] for k in ("sky", "vertex_snow", "surface", "readback")) - r["ms"]["frame"]) \
            < 0.5 * r["ms"]["frame"]  # medians of parts need not add up exactly
        # deferred shading reports its two passes, the forward ones do not
        deferred = r["variant"] not in ("plain", "forward", "method2", "paper")
        assert ("geometry" in r["ms"] and "resolve" in r["ms"]) == deferred, r
    assert "snow / plain" in capsys.readouterr().out


@pytest.mark.gl
def test_bench_splat_times_a_splat_and_writes_its_stages(tmp_path, capsys):
    out = tmp_path / "splat.json"
    assert main(["bench", "--splat", "3000", "--frames", "1", "--rounds", "1", "--sizes", "64x48",
                 "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert 2800 <= report["gaussians"] <= 3200 and report["rounds"] == 2  # (the first compiles: two at least)
    assert set(report["stages"]) == {"floaters", "upload", "sky_map", "sky_sort", "snow"}
    row = report["sizes"]["64x48"]
    assert row["snowy"]["gaussians"] > row["clean"]["gaussians"] == report["gaussians"]
    assert all(v > 0 for v in report["stages"].values()) and row["clean"]["sort"] < row["clean"]["seconds"]
    assert "the sort" in capsys.readouterr().out
