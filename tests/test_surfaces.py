"""Planar surfaces (docs/formats.md, Scene and surfaces.json): generated scenes with known planes,
the real TUM RGB-D desk frame and PCL clouds (real data, see tests/data.py), surfaces.json round
trips, and bad scene files."""

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tacit.core.errors import InputError
from tacit.perception.camera import Camera
from tacit.perception.surfaces import (
    Surface,
    SurfaceConfig,
    cloud_from_rgbd,
    extract,
    extract_surfaces,
    load_rgbd_scene,
    load_scene,
    read_intrinsics,
    read_surfaces,
    write_surfaces,
)
from tacit.perception.synthetic.scene import box_points

from data import data_path, needs_data

TUM = data_path("pointclouds", "open3d")
PCL = data_path("pointclouds", "pcl")
needs_tum = needs_data("pointclouds", "open3d")
needs_pcl = needs_data("pointclouds", "pcl")
ROOT = Path(__file__).resolve().parents[1]

NORMAL_TOL = math.radians(1.0)  # [rad]
OFFSET_TOL = 0.005  # [m]
EXTENT_TOL = 0.02  # [m]


# ----------------------------------------------------------------------------- generated scenes


def rectangle(rng, centre, axes, half, sigma, density=20000.0):
    """Points (n, 3) [m] uniformly on a rectangle with Gaussian noise along its normal."""
    axes = np.asarray(axes, float)
    normal = np.cross(axes[0], axes[1])
    n = int(4 * half[0] * half[1] * density)
    uv = rng.uniform(-1, 1, (n, 2)) * np.asarray(half)
    return np.asarray(centre) + uv @ axes + rng.normal(0, sigma, (n, 1)) * normal


box = box_points  # the generator's clutter: top and four sides of a box on z = 0


TABLE = {"centre": [0.55, 0.0, 0.0], "axes": [[1, 0, 0], [0, 1, 0]], "half": (0.35, 0.45)}
BOARD = {"centre": [0.8, 0.0, 0.325], "axes": [[0, 1, 0], [0, 0, -1]], "half": (0.3, 0.275)}


def table_scene(seed=0, sigma=0.002, board=True, clutter=True, outliers=0.01):
    """The default world's table top (z = 0, x 0.2..0.9, y -0.45..0.45), a vertical board facing
    the robot (normal -x) at x = 0.8, three boxes on the table and uniform outliers."""
    rng = np.random.default_rng(seed)
    parts = [rectangle(rng, sigma=sigma, **TABLE)]
    if board:
        parts.append(rectangle(rng, sigma=sigma, **BOARD))
    if clutter:
        for centre, size in (
            ([0.40, 0.20, 0.05], [0.08, 0.10, 0.10]),
            ([0.60, -0.25, 0.03], [0.06, 0.06, 0.06]),
            ([0.35, -0.10, 0.06], [0.05, 0.12, 0.12]),
        ):
            parts.append(box(rng, centre, size, sigma))
    points = np.concatenate(parts)
    n_out = int(outliers * len(points))
    junk = rng.uniform([0.0, -0.6, -0.1], [1.0, 0.6, 0.8], (n_out, 3))
    return np.concatenate([points, junk])


def angle(a, b):
    return math.acos(min(1.0, abs(float(np.dot(a, b)))))


def check_plane(surface, centre, axes, half, label, normal=None):
    """Normal (free side: ``normal``, else axes[0] x axes[1]) within 1 deg, offset within 5 mm,
    extent lengths within 2 cm, centre within 1 cm, axes along the rectangle's edges within 3 deg
    and corners within 3 cm.

    The SVD axes are the patch's principal directions, which random sampling turns a little:
    for a 0.7 x 0.9 m rectangle of about 6000 voxels the spread of the in-plane covariance's
    off-diagonal term (sqrt(var_u var_v / N) = 7e-4 m^2) over its eigenvalue gap (0.027 m^2)
    is 1.5 deg (1 sigma), i.e. up to 1.5 cm at the corners; hence 3 deg and 3 cm.
    """
    axes = np.asarray(axes, float)
    half = np.asarray(half, float)
    normal = np.cross(axes[0], axes[1]) if normal is None else np.asarray(normal, float)
    err = math.degrees(math.acos(min(1.0, float(surface.normal @ normal))))
    assert err < math.degrees(NORMAL_TOL), f"{label}: normal off by {err:.3f} deg"
    offset = float(surface.signed_distance(np.asarray(centre)[None])[0])
    assert abs(offset) < OFFSET_TOL, f"{label}: true centre {offset * 1e3:.2f} mm off the plane"
    # match the found axes to the true edges by length (longest first)
    order = np.argsort(-half)
    np.testing.assert_allclose(
        np.sort(surface.size)[::-1], 2 * half[order], atol=EXTENT_TOL, err_msg=label
    )
    for k in range(2):
        turn = math.degrees(angle(surface.axes[k], axes[order[k]]))
        assert turn < 3.0, f"{label}: axis {k} off the rectangle's edge by {turn:.2f} deg"
    shift = np.linalg.norm(surface.point - np.asarray(centre))
    assert shift < 0.01, f"{label}: centre off by {shift * 1e3:.1f} mm"
    (u0, u1), (v0, v1) = np.stack([-half, half], axis=1)
    truth = np.asarray(centre) + np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]]) @ axes
    gaps = np.linalg.norm(truth[:, None, :] - surface.corners()[None, :, :], axis=2).min(axis=1)
    assert gaps.max() < 0.03, f"{label}: corners off by {np.round(gaps * 1e3, 1)} mm"


def test_table_board_clutter_outliers():
    surfaces = extract_surfaces(table_scene())
    assert [s.id for s in surfaces[:2]] == ["surface-0", "surface-1"]
    table, board = surfaces[0], surfaces[1]
    check_plane(table, label="table", **TABLE)
    check_plane(board, label="board", **BOARD)
    # largest first, and no other surface is as large as the board (box tops are 0.01 m^2 at most)
    counts = [s.points for s in surfaces]
    assert counts == sorted(counts, reverse=True)
    assert all(s.area < 0.5 * board.area for s in surfaces[2:])
    # frames: unit, orthogonal, right-handed
    for s in surfaces:
        np.testing.assert_allclose(np.cross(s.axes[0], s.axes[1]), s.normal, atol=1e-9)
        np.testing.assert_allclose(s.axes @ s.axes.T, np.eye(2), atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_generators_scenes(seed):
    """The scenes of ``tacit simulate`` (table, board, boxes, 1 % outliers) against their truth."""
    from tacit.perception.synthetic.scene import Scene, board, table
    from tacit.perception.synthetic.tasks import BOXES

    scene = Scene([table(), board()], BOXES)
    found = extract_surfaces(scene.point_cloud(np.random.default_rng(seed), sigma=0.002))
    truth = scene.surfaces()
    assert len(found) == len(truth), [s.to_dict() for s in found]
    for surface, true in zip(found, truth, strict=True):
        half = np.asarray(true["extent"])[:, 1]
        check_plane(surface, true["point"], true["axes"], half, true["id"], true["normal"])


def test_min_area_axes_follow_the_edges():
    """axes="min_area": a rectangle's edges to 0.5 deg and its corners to 1 cm, also for a square
    turned 30 deg (whose SVD axes are arbitrary); with either axes an 8 cm box top (0.0064 m^2)
    falls under min_area = 0.01 m^2 and the square's area is right."""
    from tacit.perception.synthetic.scene import Scene, board, table
    from tacit.perception.synthetic.tasks import BOXES

    scene = Scene([table(), board()], BOXES)
    config = SurfaceConfig(axes="min_area")
    found = extract_surfaces(scene.point_cloud(np.random.default_rng(3), sigma=0.002), config)
    truth = scene.surfaces()
    assert len(found) == 2
    for surface, true in zip(found, truth, strict=True):
        axes, half = np.asarray(true["axes"]), np.asarray(true["extent"])[:, 1]
        order = np.argsort(-half)
        for k in range(2):
            assert angle(surface.axes[k], axes[order[k]]) < math.radians(0.5), true["id"]
        corners = (
            np.asarray(true["point"]) + np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half @ axes
        )
        gaps = np.linalg.norm(corners[:, None] - surface.corners()[None], axis=2).min(axis=1)
        assert gaps.max() < 0.01, (true["id"], gaps)
    rng = np.random.default_rng(9)
    turn = math.radians(30)
    square = {
        "centre": [0.5, 0.0, 0.0],
        "axes": [[math.cos(turn), math.sin(turn), 0], [-math.sin(turn), math.cos(turn), 0]],
        "half": (0.25, 0.25),
    }
    points = rectangle(rng, sigma=0.001, **square)
    tight = extract_surfaces(points, config)[0]
    assert min(angle(tight.axes[0], square["axes"][k]) for k in range(2)) < math.radians(0.5)
    assert tight.area == pytest.approx(0.25, abs=0.01)
    svd = extract_surfaces(points)[0]
    assert svd.points == tight.points
    np.testing.assert_allclose(svd.normal, tight.normal, atol=1e-12)


@pytest.mark.parametrize("sigma", [0.0005, 0.005])
def test_adaptive_threshold_follows_the_noise(sigma):
    found = extract(table_scene(seed=1, sigma=sigma, board=False))
    # the dominant plane's robust noise estimate is the generator's sigma (on voxel centroids)
    assert found.noise == pytest.approx(sigma, rel=0.3)
    cfg = SurfaceConfig()
    expected = min(max(3.0 * found.noise, cfg.min_threshold), cfg.max_threshold)
    assert found.threshold == pytest.approx(expected, rel=1e-9)
    check_plane(found.surfaces[0], label=f"table sigma={sigma}", **TABLE)


def test_two_patches_of_one_plane_are_two_surfaces():
    rng = np.random.default_rng(2)
    left = {"centre": [0.35, 0.0, 0.0], "axes": [[1, 0, 0], [0, 1, 0]], "half": (0.15, 0.3)}
    right = {"centre": [0.75, 0.1, 0.0], "axes": [[1, 0, 0], [0, 1, 0]], "half": (0.1, 0.25)}
    points = np.concatenate([rectangle(rng, sigma=0.002, **p) for p in (left, right)])
    surfaces = extract_surfaces(points)
    assert len(surfaces) == 2, [s.to_dict() for s in surfaces]
    check_plane(surfaces[0], label="left", **left)
    check_plane(surfaces[1], label="right", **right)
    # a sparsely sampled patch (1000 points on 1 m^2, 16 mm apart) stays one surface
    sparse = np.column_stack([rng.uniform(0, 1, (1000, 2)), np.zeros(1000)])
    one = extract_surfaces(sparse, SurfaceConfig(axes="min_area"))
    assert len(one) == 1 and one[0].points == pytest.approx(1000, abs=30)
    np.testing.assert_allclose(one[0].size, [1.0, 1.0], atol=EXTENT_TOL)
    # a gap narrower than cluster_gap joins them
    joined = extract_surfaces(points, SurfaceConfig(cluster_gap=0.5))
    assert len(joined) == 1


def test_normals_face_the_free_side():
    rng = np.random.default_rng(3)
    ramp_axes = [[math.cos(0.3), 0, math.sin(0.3)], [0, 1, 0]]  # 17 deg tilt, normal up
    wall_axes = [[0, 0, 1], [0, 1, 0]]  # the wall x = 1.0, normal -x (towards the scene)
    flat = rectangle(rng, [0.5, 0, 0], [[1, 0, 0], [0, 1, 0]], (0.3, 0.3), 0.001)
    ramp = rectangle(rng, [0.5, 1.0, 0.2], ramp_axes, (0.2, 0.2), 0.001)
    wall = rectangle(rng, [1.0, 0, 0.3], wall_axes, (0.3, 0.3), 0.001)
    for points, expected in (
        (-flat, [0, 0, 1]),  # a horizontal plane faces +z whatever the cloud's point order
        (ramp, np.cross(ramp_axes[0], ramp_axes[1])),
        (np.concatenate([flat, wall]), [-1, 0, 0]),  # the wall faces the table in front of it
    ):
        found = extract_surfaces(points)
        best = max(found, key=lambda s: float(s.normal @ np.asarray(expected)))
        assert best.normal @ np.asarray(expected) > math.cos(NORMAL_TOL), best.to_dict()
    # a known sensor below the table sees its underside
    below = extract_surfaces(flat, SurfaceConfig(viewpoint=(0.5, 0.0, -1.0)))
    assert below[0].normal[2] < -0.999
    # a sensor (nearly) in the plane cannot tell: the z-up rule decides
    inside = extract_surfaces(flat, SurfaceConfig(viewpoint=(0.0, 0.0, 0.0)))
    assert inside[0].normal[2] > 0.999


def test_small_and_sparse_planes_are_dropped():
    rng = np.random.default_rng(4)
    table = rectangle(rng, sigma=0.001, **TABLE)
    small = rectangle(rng, [0.5, 0.0, 0.4], [[1, 0, 0], [0, 1, 0]], (0.04, 0.04), 0.001)
    sparse = rectangle(rng, [0.5, 0.0, 0.8], [[1, 0, 0], [0, 1, 0]], (0.4, 0.4), 0.001, 150.0)
    surfaces = extract_surfaces(np.concatenate([table, small, sparse]))
    assert len(surfaces) == 1, [s.to_dict() for s in surfaces]
    check_plane(surfaces[0], label="table", **TABLE)
    assert extract_surfaces(np.zeros((0, 3))) == []
    assert extract_surfaces(rng.uniform(-1, 1, (30, 3))) == []


def test_repeatable_and_geometry():
    points = table_scene(seed=5)
    a = [s.to_dict() for s in extract_surfaces(points)]
    b = [s.to_dict() for s in extract_surfaces(points)]
    assert a == b
    s = Surface(
        "s",
        normal=[0, 0, 1],
        point=[0.5, 0.0, 0.1],
        axes=[[1, 0, 0], [0, 1, 0]],
        extent=[[-0.2, 0.3], [-0.1, 0.1]],
        points=7,
    )
    pts = np.array([[0.5, 0.0, 0.15], [0.85, 0.0, 0.05], [0.81, 0.1, 0.1], [0.29, -0.11, 0.0]])
    np.testing.assert_allclose(s.signed_distance(pts), [0.05, -0.05, 0.0, -0.1], atol=1e-12)
    np.testing.assert_allclose(
        s.in_plane(pts), [[0, 0], [0.35, 0], [0.31, 0.1], [-0.21, -0.11]], atol=1e-12
    )
    assert s.contains(pts).tolist() == [True, False, False, False]
    assert s.contains(pts, margin=0.02).tolist() == [True, False, True, True]
    assert s.offset == pytest.approx(0.1) and s.area == pytest.approx(0.1)


def test_surfaces_json_round_trip_and_features_file(tmp_path):
    surfaces = extract_surfaces(table_scene(seed=6))
    path = tmp_path / "surfaces.json"
    write_surfaces(path, surfaces, source="scene.ply", config=SurfaceConfig())
    data = json.loads(path.read_text())
    assert data["format"] == "tacit.surfaces" and data["version"] == 1
    assert set(data["surfaces"][0]) == {"id", "normal", "point", "axes", "extent", "points"}
    back = load_scene(path)
    assert [s.to_dict() for s in back] == [s.to_dict() for s in surfaces]
    features = tmp_path / "features.json"
    features.write_text(
        json.dumps(
            {"format": "tacit.features", "version": 1, "features": [], "surfaces": data["surfaces"]}
        )
    )
    assert [s.to_dict() for s in read_surfaces(features)] == data["surfaces"]
    for s in surfaces:
        assert Surface.from_dict(s.to_dict()).to_dict() == s.to_dict()


def test_point_cloud_files(tmp_path):
    import open3d as o3d

    points = table_scene(seed=7)
    expected = [s.to_dict() for s in extract_surfaces(points)]
    for suffix in (".ply", ".pcd", ".xyz"):
        path = tmp_path / f"scene{suffix}"
        o3d.io.write_point_cloud(
            str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        )
        found = load_scene(path)
        # an unorganised PCD carries no sensor viewpoint: the z-up rules decide as for PLY
        check_plane(found[0], label=suffix, **TABLE)
        check_plane(found[1], label=suffix, **BOARD)
        if suffix != ".xyz":  # XYZ text rounds the coordinates
            assert [s.points for s in found] == [s["points"] for s in expected]
            for a, b in zip(found, expected, strict=True):
                np.testing.assert_allclose(a.point, b["point"], atol=1e-6)
                np.testing.assert_allclose(a.normal, b["normal"], atol=1e-6)


# ----------------------------------------------------------------------------- real clouds


def tum_surfaces(camera2world=None):
    return load_rgbd_scene(
        TUM / "TUM_color.png",
        TUM / "TUM_depth.png",
        TUM / "camera_primesense.json",
        depth_scale=5000.0,
        camera2world=camera2world,
    )


def desk_and_floor(surfaces, sensor):
    """Horizontal planes are those parallel (10 deg) to the largest; the floor is the largest of
    them within 10 cm of the farthest from the sensor; the desk is the largest at least 0.3 m
    above the floor."""
    parallel = [s for s in surfaces if angle(s.normal, surfaces[0].normal) < math.radians(10)]
    depth = {s.id: float(s.signed_distance(sensor[None])[0]) for s in parallel}
    far = max(depth.values())
    floor = max((s for s in parallel if depth[s.id] > far - 0.1), key=lambda s: s.points)
    higher = [s for s in parallel if floor.signed_distance(s.point[None])[0] > 0.3]
    assert higher, "no desk top above the floor"
    return max(higher, key=lambda s: s.points), floor


@needs_tum
def test_tum_desk_and_floor():
    surfaces = tum_surfaces()
    sensor = np.zeros(3)
    desk, floor = desk_and_floor(surfaces, sensor)
    # both face the camera (the free side), and are the two largest horizontal planes
    assert desk.signed_distance(sensor[None])[0] > 0 and floor.signed_distance(sensor[None])[0] > 0
    assert floor.area > 1.0 and desk.area > 0.5, (floor.to_dict(), desk.to_dict())
    tilt = angle(desk.normal, floor.normal)
    # measured 2.4 deg: Primesense depth distortion grows with range (the floor reaches 3+ m)
    assert tilt < math.radians(4.0), math.degrees(tilt)
    # "about 0.66 m apart": the separation under the camera (difference of the planes' distances
    # from the sensor) is that figure. 3 cm: a few depth quantisation steps at 2 m (~1 cm each)
    under_camera = float(
        floor.signed_distance(sensor[None])[0] - desk.signed_distance(sensor[None])[0]
    )
    assert abs(under_camera - 0.66) < 0.03, under_camera
    # at the desk's centre the planes' tilt adds r sin(tilt) over the distance r from the camera's
    # foot point (measured 0.73 m, a standard desk height)
    foot = -floor.signed_distance(sensor[None])[0] * floor.normal
    r = float(
        np.linalg.norm((desk.point - foot) - ((desk.point - foot) @ floor.normal) * floor.normal)
    )
    at_desk = float(floor.signed_distance(desk.point[None])[0])
    assert abs(at_desk - under_camera) < r * math.sin(tilt) + 0.02, (at_desk, under_camera, r)


@needs_tum
def test_tum_in_the_world_frame():
    """camera2world puts the cloud in a z-up world: the floor becomes horizontal, normal +z."""
    camera = tum_surfaces()
    desk_c, floor_c = desk_and_floor(camera, np.zeros(3))
    # a camera pose that levels the floor: rotate the floor normal onto +z, camera 1.78 m high
    from scipy.spatial.transform import Rotation

    rotation, _ = Rotation.align_vectors([[0, 0, 1]], [floor_c.normal])
    camera2world = np.eye(4)
    camera2world[:3, :3] = rotation.as_matrix()
    camera2world[:3, 3] = [0, 0, floor_c.signed_distance(np.zeros((1, 3)))[0]]
    world = tum_surfaces(camera2world)
    sensor = camera2world[:3, 3]
    desk_w, floor_w = desk_and_floor(world, sensor)
    assert floor_w.normal[2] > math.cos(math.radians(1.0)), floor_w.normal
    assert abs(floor_w.point[2]) < 0.01, floor_w.point
    expected = rotation.apply(desk_c.point) + camera2world[:3, 3]
    assert abs(desk_w.signed_distance(expected[None])[0]) < 0.01
    assert angle(desk_w.normal, rotation.apply(desk_c.normal)) < math.radians(1.0)


@pytest.mark.parametrize(
    "name, fraction",
    [
        ("table_scene_mug_stereo_textured.pcd", 0.5),  # a mug on a table, stereo
        ("milk_cartoon_all_small_clorox.pcd", 0.7),  # bottles on a carpet, Kinect
        ("frame_20121214T142255.814212.pcd", 0.6),  # a laptop and a box on a surface, Kinect
    ],
)
@needs_pcl
def test_pcl_scenes_have_one_dominant_support_plane(name, fraction):
    from tacit.perception.surfaces import read_cloud

    points, viewpoint = read_cloud(PCL / name)
    assert viewpoint == (0.0, 0.0, 0.0)  # organised clouds in the sensor frame
    surfaces = load_scene(PCL / name)
    support = surfaces[0]
    share = support.points / len(points)
    assert share > fraction, f"{name}: largest plane holds {share:.2f} of the points"
    assert all(s.points < 0.5 * support.points for s in surfaces[1:])
    # the camera looks down on it (OpenCV camera axes, y down): the normal is within 50 deg of the
    # image's up direction -y and faces the camera
    assert float(support.normal @ [0, -1, 0]) > math.cos(math.radians(50)), support.normal
    assert support.signed_distance(np.zeros((1, 3)))[0] > 0.3
    # the objects stand on its free side: of the points over it 2-30 cm off the plane, nearly all
    # lie above it (below a table top the camera sees nothing)
    d = support.signed_distance(points)
    over = support.contains(points) & (np.abs(d) > 0.02) & (np.abs(d) < 0.3)
    assert over.sum() > 500, over.sum()
    above = float(np.mean(d[over] > 0))
    assert above > 0.9, f"{name}: {above:.2f} of the off-plane points are above"


# ----------------------------------------------------------------------------- bad input


def cli(*args):
    from tacit.cli import main

    return main(["surfaces", *map(str, args)])


@pytest.fixture
def bad_files(tmp_path):
    files = {}
    files["garbage.ply"] = b"this is not a point cloud\n"
    files["garbage.pcd"] = b"\x00\x01\x02 nonsense"
    files["empty.ply"] = (
        b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
        b"property float z\nend_header\n"
    )
    files["nan.xyz"] = b"nan nan nan\nnan nan nan\n"
    files["scene.txt"] = b"1 2 3\n"
    files["wrong.json"] = json.dumps(
        {"format": "tacit.surfaces", "version": 1, "surfaces": [{"id": "a", "normal": [0, 0, 1]}]}
    ).encode()
    files["unit.json"] = json.dumps(
        {
            "format": "tacit.surfaces",
            "version": 1,
            "surfaces": [
                {
                    "id": "a",
                    "normal": [0, 0, 2],
                    "point": [0, 0, 0],
                    "axes": [[1, 0, 0], [0, 1, 0]],
                    "extent": [[-1, 1], [-1, 1]],
                    "points": 3,
                }
            ],
        }
    ).encode()
    files["format.json"] = json.dumps({"format": "something", "surfaces": []}).encode()
    files["broken.json"] = b'{"format": "tacit.surfaces", '
    paths = {}
    for name, content in files.items():
        (tmp_path / name).write_bytes(content)
        paths[name] = tmp_path / name
    paths["missing.ply"] = tmp_path / "missing.ply"
    return paths


EXPECTED = {
    "garbage.ply": "not a readable PLY point cloud",
    "garbage.pcd": "not a readable PCD point cloud",
    "empty.ply": "holds no points",
    "nan.xyz": "no finite points",
    "scene.txt": "unsupported scene file type .txt",
    "wrong.json": "surfaces[0]: missing field(s) point, axes, extent",
    "unit.json": "surfaces[0].normal: expected unit vector",
    "format.json": 'format: expected "tacit.surfaces"',
    "broken.json": "not valid JSON",
    "missing.ply": "scene file not found",
}


def test_bad_scene_files_exit_2_naming_the_file(bad_files, tmp_path, capsys):
    out = tmp_path / "out" / "surfaces.json"
    for name, path in bad_files.items():
        with pytest.raises(InputError):
            load_scene(path)
        assert cli(path, "--out", out) == 2, name
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1, f"{name}: {err!r}"
        assert str(path) in err and EXPECTED[name] in err, f"{name}: {err!r}"
        assert not out.exists()


def rgbd_pair(folder):
    """A generated 64x48 RGB-D pair (a wall 1 m ahead, depth in mm) and its intrinsics as an
    Open3D camera JSON (column-major ``intrinsic_matrix``), as TUM's ``camera_primesense.json``."""
    import cv2

    color, depth, intr = folder / "color.png", folder / "depth.png", folder / "intrinsics.json"
    cv2.imwrite(str(color), np.full((48, 64, 3), 128, np.uint8))
    cv2.imwrite(str(depth), np.full((48, 64), 1000, np.uint16))
    k = [52.5, 0, 0, 0, 52.5, 0, 31.5, 23.5, 1]
    intr.write_text(json.dumps({"width": 64, "height": 48, "intrinsic_matrix": k}))
    return color, depth, intr


def test_bad_rgbd_and_flags(tmp_path, capsys):
    out = tmp_path / "s.json"
    color, depth, intr = rgbd_pair(tmp_path)
    assert cli("--rgbd", color, depth, "--intrinsics", intr, "--out", out) == 0  # the pair is good
    capsys.readouterr()
    out.unlink()
    cases = [
        (["--out", out], "give a SCENE file"),
        (["--rgbd", color, depth, "--out", out], "--rgbd needs --intrinsics"),
        (
            ["--rgbd", color, tmp_path / "none.png", "--intrinsics", intr, "--out", out],
            "image file not found",
        ),
        (["--rgbd", color, depth, "--intrinsics", color, "--out", out], "cannot read file"),
        (
            ["--rgbd", color, depth, "--intrinsics", intr, "--camera-pose", "1,2,3", "--out", out],
            "expected 7 comma-separated",
        ),
        (
            ["--rgbd", color, depth, "--intrinsics", intr, "--depth-trunc", "0.01", "--out", out],
            "no valid depth",
        ),
        ([tmp_path / "none.ply", "--voxel", "-1", "--out", out], "surfaces.voxel_size"),
    ]
    for args, message in cases:
        assert cli(*args) == 2, args
        err = capsys.readouterr().err
        assert message in err, (args, err)
    assert not out.exists()
    # a tacit camera.json (Camera.read) gives the same intrinsics as the Open3D file
    tacit_json = tmp_path / "camera.json"
    Camera(52.5, 52.5, 31.5, 23.5, 64, 48).write(tacit_json)
    np.testing.assert_array_equal(
        read_intrinsics(tacit_json).intrinsic_matrix, read_intrinsics(intr).intrinsic_matrix
    )
    no_height = tmp_path / "nodist.json"
    no_height.write_text(json.dumps({"fx": 525, "fy": 525, "cx": 0, "cy": 0, "width": 640}))
    with pytest.raises(InputError, match="missing field 'height'"):
        read_intrinsics(no_height)
    bad = tmp_path / "intr.json"
    bad.write_text(json.dumps({"width": 640}))
    with pytest.raises(InputError, match="missing field 'height'"):
        cloud_from_rgbd(color, depth, bad, 5000.0)
    with pytest.raises(InputError, match="surfaces.min_points"):
        replace(SurfaceConfig(), min_points=1)


def test_cli_writes_surfaces_and_a_table(tmp_path):
    import open3d as o3d

    scene = tmp_path / "scene.ply"
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(table_scene(seed=8)))
    o3d.io.write_point_cloud(str(scene), cloud)
    out = tmp_path / "surfaces.json"
    run = subprocess.run(
        [sys.executable, "-m", "tacit", "surfaces", str(scene), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].split()[:2] == ["id", "points"] and lines[1].startswith("surface-0")
    surfaces = read_surfaces(out)
    check_plane(surfaces[0], label="cli table", **TABLE)
    data = json.loads(out.read_text())
    assert data["source"] == str(scene) and data["parameters"]["voxel_size"] == 0.01
    # the same through a bad file in a subprocess: exit code 2, one line, no traceback
    bad = tmp_path / "bad.ply"
    bad.write_text("nothing here")
    run = subprocess.run(
        [sys.executable, "-m", "tacit", "surfaces", str(bad), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.strip().splitlines()[-1].endswith("or it holds no points")


@needs_tum
def test_cli_rgbd_with_a_camera_pose(tmp_path, capsys):
    """--camera-pose moves the cloud: a pure 1 m lift raises every plane point by 1 m."""
    color, depth, intr = (
        TUM / "TUM_color.png",
        TUM / "TUM_depth.png",
        TUM / "camera_primesense.json",
    )
    out = tmp_path / "s.json"
    args = ["--rgbd", color, depth, "--intrinsics", intr, "--depth-scale", "5000", "--max-planes"]
    assert cli(*args, "2", "--camera-pose", "0,0,1,0,0,0,1", "--out", out) == 0
    assert capsys.readouterr().out.splitlines()[1].startswith("surface-0")
    lifted = read_surfaces(out)
    camera = tum_surfaces()[:2]
    for a, b in zip(lifted, camera, strict=True):
        assert a.points == b.points
        assert angle(a.normal, b.normal) < math.radians(0.5)
        assert abs(b.signed_distance((a.point - [0, 0, 1])[None])[0]) < 0.005
    data = json.loads(out.read_text())
    data["surfaces"][0]["id"] = 7  # the features schema allows integer ids
    out.write_text(json.dumps(data))
    assert read_surfaces(out)[0].id == "7"
