"""The LiDAR sweep over snow: returns rise by the snow's depth on open ground and not under a
roof, snow is labelled as WADS labels it, its intensity is the documented model, the range
noise is seeded, the sensors are the documented ones, and the pose is KITTI's frame. (The
files and the command: test_lidar_files.py.)"""

from dataclasses import replace

import numpy as np
import pytest
import trimesh

from snowcover import Mesh, Scene, SnowParams
from snowcover.demo import demo_scene
from snowcover.export import snowy_meshes
from snowcover.lidar import (ACCUMULATED_SNOW, SENSORS, SNOW_REFLECTIVITY, SURFACE_REFLECTIVITY, Sensor, Target,
                             read_sensor, sensor_pose, sweep)
from snowcover.geometry.refine import subdivide

#: Snow depth on open flat ground, world units (metres).
D = 0.3
#: The paper's snow everywhere, without noise: f_p = 1 on open flat ground, so the snow
#: there is exactly D deep.
QUIET = dict(rim="fixed", slide="paper", support="paper", inclination_noise=0.0, exposure_noise=0.0)
#: A test sensor looking down steeply (under a roof) and up (at it), without noise.
STEEP = Sensor("steep", (-60.0, -45.0, -30.0, -5.0, 30.0), 360, 0.1, 100.0, 0.0)
#: A sensor position off the meshes' grids, 2 m up.
GENERIC = (0.13, 2.0, 0.27)


def quad(half: float, y: float = 0.0, name: str = "ground") -> Mesh:
    """A flat square of side 2 ``half`` at height ``y``, facing up, two triangles."""
    p = np.array([[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]], float)
    return Mesh(p, np.array([[0, 2, 1], [0, 3, 2]]), name=name)


def box(extents, centre, name):
    """A box with hard edges: each face its own corners, so the top's normals point up."""
    b = trimesh.creation.box(extents=extents)
    b.apply_translation(centre)
    return Mesh(b.triangles.reshape(-1, 3), np.arange(3 * len(b.faces)).reshape(-1, 3), name=name)


def noiseless(name="vlp16"):
    return replace(SENSORS[name], range_sigma_m=0.0)


def snowy(renderer, scene, labels=None):
    return Target(snowy_meshes(renderer, scene, SnowParams(thickness=D, **QUIET)), labels)


# --- snow in the returns -------------------------------------------------------------------------
def test_open_ground_returns_rise_by_the_snow_depth_at_every_range(renderer):
    scene = Scene([quad(100.0)])
    pose = sensor_pose((0.0, 2.0, 0.0))
    bare = sweep(Target.bare(scene), noiseless(), pose)
    snow = sweep(snowy(renderer, scene), noiseless(), pose)
    assert np.allclose(bare.points[:, 1], 0.0, atol=1e-5)
    assert np.all(np.abs(snow.points[:, 1] - D) <= 0.01 * D)
    assert np.all(np.abs(snow.snow_depth - D) <= 0.01 * D)
    assert np.all(snow.label == ACCUMULATED_SNOW) and np.all(bare.label == 0)
    # every downward ring sees the ground, from about 6.6 m out to 97 m: at each range the
    # snow surface is D higher, so the range shrinks by D / sin(-elevation)
    rings = np.unique(snow.ring)
    assert list(rings) == [k for k, e in enumerate(SENSORS["vlp16"].elevations_deg) if e < 0]
    for k in rings:
        e = np.radians(-SENSORS["vlp16"].elevations_deg[k])
        r = snow.range[snow.ring == k]
        assert np.allclose(r, (2.0 - D) / np.sin(e), rtol=1e-5)
    assert snow.range.min() < 7.0 and snow.range.max() > 90.0


def test_under_a_roof_the_ground_keeps_no_snow(renderer):
    roof = box((12.0, 0.2, 12.0), (0.0, 3.1, 0.0), "roof")
    scene = subdivide(Scene([quad(30.0), roof]), 1.0)
    # a pose off the grid: a ray through a vertex of the roof exactly can slip through it
    # (Embree as embreex builds it is not watertight; see docs/lidar.md)
    s = sweep(snowy(renderer, scene, labels=[72, 50]), STEEP, sensor_pose(GENERIC, 0.37))
    ground, p = s.mesh == 0, s.points
    under = ground & (np.abs(p[:, 0]) < 3.5) & (np.abs(p[:, 2]) < 3.5)
    open_ = ground & ((np.abs(p[:, 0]) > 8.0) | (np.abs(p[:, 2]) > 8.0))
    assert under.sum() > 500 and open_.sum() > 300
    assert np.allclose(p[under, 1], 0.0, atol=1e-4) and np.all(s.snow_depth[under] < 1e-4)
    assert np.all(s.label[under] == 72)  # terrain, as labelled, not snow
    assert np.all(np.abs(p[open_, 1] - D) <= 0.01 * D) and np.all(s.label[open_] == ACCUMULATED_SNOW)
    underside = s.mesh == 1
    assert underside.sum() > 300 and np.all(s.label[underside] == 50)  # its snow lies on top


def test_a_box_top_is_labelled_snow_and_its_sides_are_not(renderer):
    scene = subdivide(Scene([quad(20.0), box((2.0, 1.0, 2.0), (6.0, 0.5, 0.0), "box")]), 1.0)
    s = sweep(snowy(renderer, scene, labels=[72, 99]), noiseless("hdl64"), sensor_pose((0.0, 3.0, 0.0)))
    on_box, p = s.mesh == 1, s.points
    top = on_box & (np.abs(p[:, 0] - 6.0) < 0.95) & (np.abs(p[:, 2]) < 0.95) & (p[:, 1] > 1.0)
    side = on_box & (p[:, 1] < 0.95)  # below the top: the box's own sides
    assert top.sum() > 100 and side.sum() > 100
    assert np.all(s.label[top] == ACCUMULATED_SNOW) and np.all(s.label[side] == 99)
    # the returns lie on the snow: as high above the top as the snow there is deep, D in
    # the middle, thinning towards the rim (the paper's f_p falls at an edge)
    assert np.allclose(p[top, 1] - 1.0, s.snow_depth[top], atol=1e-4)
    middle = top & (np.hypot(p[:, 0] - 6.0, p[:, 2]) < 0.3)
    assert middle.sum() > 5 and np.all(np.abs(p[middle, 1] - (1.0 + D)) <= 0.01 * D)
    assert s.snow_depth[top].max() <= D * 1.0001


def test_snow_returns_are_as_bright_as_the_intensity_model_says(renderer):
    scene = Scene([quad(100.0)])
    pose = sensor_pose((0.0, 2.0, 0.0))
    bare = sweep(Target.bare(scene), noiseless(), pose)
    snow = sweep(snowy(renderer, scene), noiseless(), pose)
    # on flat ground the cosine of the incidence is sin(-elevation) of the ray's ring
    cos = np.sin(-np.radians(np.asarray(SENSORS["vlp16"].elevations_deg)))
    assert np.allclose(bare.intensity, SURFACE_REFLECTIVITY * cos[bare.ring], rtol=1e-5)
    assert np.allclose(snow.intensity, SNOW_REFLECTIVITY * cos[snow.ring], rtol=1e-5)


# --- noise and range ---------------------------------------------------------------------------
def test_the_range_noise_is_seeded_and_has_the_sensors_sigma():
    scene = Scene([quad(100.0)])
    target, pose = Target.bare(scene), sensor_pose((0.0, 2.0, 0.0))
    sensor = replace(SENSORS["vlp16"], range_sigma_m=0.05)
    a, b, c = (sweep(target, sensor, pose, seed=k) for k in (1, 1, 2))
    assert np.array_equal(a.range, b.range) and not np.array_equal(a.range, c.range)
    true = 2.0 / np.sin(-np.radians(np.asarray(sensor.elevations_deg)[a.ring]))
    error = a.range - true
    assert abs(error.mean()) < 0.005 and 0.045 < error.std() < 0.055
    # the point lies at the measured range along its ray
    assert np.allclose(np.linalg.norm(a.points - (0.0, 2.0, 0.0), axis=1), a.range, rtol=1e-5)


def test_returns_outside_the_range_window_are_dropped():
    scene = Scene([quad(100.0)])
    sensor = replace(SENSORS["vlp16"], range_sigma_m=0.0, min_range_m=10.0, max_range_m=30.0)
    s = sweep(Target.bare(scene), sensor, sensor_pose((0.0, 2.0, 0.0)))
    assert len(s) and s.range.min() >= 10.0 and s.range.max() <= 30.0
    full = sweep(Target.bare(scene), noiseless(), sensor_pose((0.0, 2.0, 0.0)))
    assert len(full) > len(s)


def test_one_target_serves_many_sweeps():
    target = Target.bare(demo_scene())
    a = sweep(target, SENSORS["vlp16"], sensor_pose((0.0, 2.0, 0.0)), seed=0)
    b = sweep(target, SENSORS["vlp16"], sensor_pose((3.0, 2.0, 3.0), 40.0), seed=0)
    assert a.rays == b.rays == 28_800 and len(a) and len(b) and not np.array_equal(a.points[:10], b.points[:10])


# --- the sensor's frame --------------------------------------------------------------------------
def test_the_pose_is_kittis_frame_turned_by_the_yaw():
    pose = sensor_pose((1.0, 2.0, 3.0), 0.0)
    assert np.allclose(pose[:3, :3] @ [1, 0, 0], [1, 0, 0])   # forward: world +x
    assert np.allclose(pose[:3, :3] @ [0, 1, 0], [0, 0, -1])  # left: world -z
    assert np.allclose(pose[:3, :3] @ [0, 0, 1], [0, 1, 0])   # up: world +y
    turned = sensor_pose((1.0, 2.0, 3.0), 90.0)
    assert np.allclose(turned[:3, :3] @ [1, 0, 0], [0, 0, -1]) and np.allclose(turned[:3, 3], [1, 2, 3])
    # a wall 10 m ahead along world -z is 10 m along the turned sensor's x
    wall = Mesh(np.array([[-50, -50, -10], [50, -50, -10], [50, 50, -10], [-50, 50, -10]], float),
                np.array([[0, 1, 2], [0, 2, 3]]), name="wall")
    s = sweep(Target.bare(Scene([wall])), noiseless(), sensor_pose((0.0, 0.0, 0.0), 90.0))
    ahead = s.sensor_points()[(s.azimuth == 0.0) & (s.ring == 7)]  # ring 7: -1 degree
    assert np.allclose(ahead, [[10.0, 0.0, -10.0 * np.tan(np.radians(1.0))]], atol=1e-4)


# --- sensors ------------------------------------------------------------------------------------
def test_the_built_in_sensors_are_the_documented_ones():
    vlp, hdl, os1 = SENSORS["vlp16"], SENSORS["hdl64"], SENSORS["os1-64"]
    assert vlp.elevations_deg == tuple(float(e) for e in range(-15, 16, 2)) and vlp.columns == 1800
    assert vlp.rays == 28_800 and vlp.max_range_m == 100.0 and vlp.range_sigma_m == 0.03
    assert hdl.beams == 64 and hdl.columns == 2048 and hdl.rays == 131_072
    assert min(hdl.elevations_deg) == pytest.approx(-24.711) and max(hdl.elevations_deg) == pytest.approx(2.021)
    assert list(hdl.elevations_deg) == sorted(hdl.elevations_deg)
    assert os1.beams == 64 and os1.columns == 1024
    assert os1.elevations_deg[0] == pytest.approx(-16.6) and os1.elevations_deg[-1] == pytest.approx(16.6)
    d, ring, az = vlp.rays_in_sensor_frame()
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0) and az.max() == pytest.approx(359.8)
    assert np.allclose(np.degrees(np.arcsin(d[:, 2])), np.asarray(vlp.elevations_deg)[ring])


def test_a_sensor_file_describes_any_other_sensor(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('name = "my-32"\nbeams = 32\nelevation_min_deg = -16.0\nelevation_max_deg = 15.0\n'
                    "horizontal_resolution_deg = 0.4\nmin_range_m = 0.5\nmax_range_m = 80.0\nrange_sigma_m = 0.02\n")
    s = read_sensor(path)
    assert s.name == "my-32" and s.beams == 32 and s.columns == 900 and s.max_range_m == 80.0
    assert s.elevations_deg[0] == -16.0 and s.elevations_deg[-1] == 15.0 and s.range_sigma_m == 0.02
    path.write_text("elevations_deg = [-2.0, 0.0, 2.0]\ncolumns = 100\nmax_range_m = 10.0\n")
    s = read_sensor(path)
    assert s.name == "s" and s.elevations_deg == (-2.0, 0.0, 2.0) and s.rays == 300 and s.range_sigma_m == 0.0


def test_sensors_targets_and_sweeps_show_as_one_line():
    target = Target.bare(Scene([quad(100.0)]))
    s = sweep(target, noiseless(), sensor_pose((0.0, 2.0, 0.0)))
    assert repr(SENSORS["vlp16"]) == ("<Sensor VLP-16: 16 beams -15 to 15 deg, 1800 columns (0.2 deg), 1-100 m, "
                                      "sigma 0.03 m>")
    assert repr(target) == "<Target of 1 mesh, 2 triangles, snow on 0% of its vertices>"
    assert repr(s) == f"<Sweep VLP-16: {len(s):,} returns of 28,800 rays, 0 on accumulated snow>"
