"""Camera intrinsics: camera.json and OpenCV/ROS calibration files, round trips, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tacit.core.errors import InputError
from tacit.perception.camera import Camera

CAMERA = Camera(500.0, 502.0, 319.5, 241.0, 640, 480, (-0.1, 0.02, 0.001, -0.002, 0.003))


def test_json_round_trip(tmp_path):
    path = tmp_path / "camera.json"
    CAMERA.write(path)
    data = json.loads(path.read_text())
    assert set(data) == {"fx", "fy", "cx", "cy", "width", "height", "dist"}
    assert Camera.read(path) == CAMERA
    np.testing.assert_allclose(
        CAMERA.matrix, [[500.0, 0, 319.5], [0, 502.0, 241.0], [0, 0, 1]], atol=0
    )


def test_opencv_yaml_and_xml(tmp_path):
    import cv2

    for name in ("calib.yaml", "calib.xml"):
        path = tmp_path / name
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.write("camera_matrix", CAMERA.matrix)
        fs.write("distortion_coefficients", np.array(CAMERA.dist).reshape(1, 5))
        fs.release()
        cam = Camera.read(path)
        np.testing.assert_allclose(cam.matrix, CAMERA.matrix, atol=1e-12)
        np.testing.assert_allclose(cam.dist, CAMERA.dist, atol=1e-12)
        assert cam.size == (640, 480)


def test_ros_camera_info_yaml(tmp_path):
    path = tmp_path / "ost.yaml"
    path.write_text(
        "image_width: 640\nimage_height: 480\ncamera_name: cam\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [500.0, 0.0, 319.5, 0.0, 502.0, 241.0, 0.0, 0.0, 1.0]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n"
        "  data: [-0.1, 0.02, 0.001, -0.002, 0.003]\n"
    )
    assert Camera.read(path) == CAMERA


def test_projection_matches_pinhole_without_distortion():
    cam = Camera.from_fov(640, 480, 60.0)
    pts = np.array([[0.1, -0.05, 1.0], [-0.2, 0.1, 2.0]])
    expected = pts[:, :2] / pts[:, 2:] * [cam.fx, cam.fy] + [cam.cx, cam.cy]
    np.testing.assert_allclose(cam.project(pts), expected, atol=1e-9)
    assert cam.fx == pytest.approx(320.0 / np.tan(np.radians(30.0)))


@pytest.mark.parametrize("field", ["fx", "fy", "cx", "cy", "width", "height", "dist"])
def test_missing_field_names_file_and_field(tmp_path, field):
    data = CAMERA.to_dict()
    del data[field]
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError) as err:
        Camera.read(path)
    assert str(path) in str(err.value) and f"'{field}'" in str(err.value)


@pytest.mark.parametrize(
    "change, expected",
    [
        ({"fx": "500"}, "expected a number"),
        ({"width": 640.5}, "whole number"),
        ({"fx": -1.0}, "positive focal"),
        ({"dist": [0.1, 0.2]}, "4 or 5"),
        ({"dist": [0, 0, 0, 0, 0, 0.1, 0, 0]}, "5-parameter"),
    ],
)
def test_bad_fields(tmp_path, change, expected):
    path = tmp_path / "camera.json"
    path.write_text(json.dumps({**CAMERA.to_dict(), **change}))
    with pytest.raises(InputError, match=expected):
        Camera.read(path)


def test_yaml_missing_matrix_and_missing_file(tmp_path):
    path = tmp_path / "calib.yaml"
    path.write_text("%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n")
    with pytest.raises(InputError, match="camera_matrix"):
        Camera.read(path)
    with pytest.raises(InputError, match="not found"):
        Camera.read(tmp_path / "nope.json")


def test_four_coefficients_pad_k3(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text(json.dumps({**CAMERA.to_dict(), "dist": [0.1, 0.2, 0.0, 0.0]}))
    assert Camera.read(path).dist == (0.1, 0.2, 0.0, 0.0, 0.0)


def _chessboard_views(camera: Camera, tmp_path, n: int = 12) -> list:
    """Photos of a 9x6 chessboard (30 mm squares) rendered through ``camera`` with distortion."""
    import cv2
    from scipy.spatial.transform import Rotation

    cols, rows, s_px, margin, square = 9, 6, 40, 40, 0.03
    tex = np.full(((rows + 1) * s_px + 2 * margin, (cols + 1) * s_px + 2 * margin), 230, np.uint8)
    for r in range(rows + 1):
        for c in range(cols + 1):
            if (r + c) % 2 == 0:
                y, x = margin + r * s_px, margin + c * s_px
                tex[y : y + s_px, x : x + s_px] = 25
    origin = margin + s_px - 0.5  # texture coordinate of the first inner corner
    tex_to_board = np.array(
        [
            [square / s_px, 0, -origin * square / s_px],
            [0, square / s_px, -origin * square / s_px],
            [0, 0, 1],
        ]
    )
    w, h = camera.size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pts = np.stack([u.ravel(), v.ravel()], -1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    ideal = (
        cv2.undistortPoints(pts, camera.matrix, camera.dist_coeffs, None, None, camera.matrix, crit)
        .reshape(h, w, 2)
        .astype(np.float32)
    )
    rng = np.random.default_rng(4)
    paths = []
    for k in range(n):
        rot = Rotation.from_euler("xyz", rng.uniform(-35, 35, 3), degrees=True).as_matrix()
        centre = np.array([cols - 1, rows - 1, 0]) * square / 2
        t = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.05, 0.05), rng.uniform(0.45, 0.6)])
        t = t - rot @ centre
        hom = camera.matrix @ np.column_stack([rot[:, 0], rot[:, 1], t]) @ tex_to_board
        flat = cv2.warpPerspective(tex, hom, (w, h), flags=cv2.INTER_AREA, borderValue=128)
        photo = cv2.remap(flat, ideal[..., 0], ideal[..., 1], cv2.INTER_LINEAR)
        noise = rng.normal(0, 2.0, photo.shape)
        path = tmp_path / f"view{k:02d}.png"
        cv2.imwrite(str(path), np.clip(photo + noise, 0, 255).astype(np.uint8))
        paths.append(path)
    return paths


def test_calibrate_recovers_rendered_intrinsics(tmp_path, capsys):
    from tacit.cli import main
    from tacit.perception.camera import calibrate

    truth = Camera(610.0, 605.0, 322.0, 236.0, 640, 480, (-0.12, 0.05, 0.0, 0.0, 0.0))
    paths = _chessboard_views(truth, tmp_path)
    result = calibrate(paths, (9, 6), 0.03)
    cam = result.camera
    assert len(result.used) >= 10 and result.rms < 0.3, result
    np.testing.assert_allclose([cam.fx, cam.fy], [truth.fx, truth.fy], rtol=0.01)
    np.testing.assert_allclose([cam.cx, cam.cy], [truth.cx, truth.cy], atol=3.0)
    # k1 and k2 trade off against each other: judge the distortion by where pixels land
    xs, ys = np.meshgrid(np.linspace(-0.5, 0.5, 9), np.linspace(-0.38, 0.38, 7))
    rays = np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)], axis=-1)
    shift = np.linalg.norm(cam.project(rays) - truth.project(rays), axis=-1)
    assert shift.max() < 1.0, shift.max()
    out = tmp_path / "camera.json"
    assert (
        main(
            ["calibrate", str(tmp_path), "--pattern", "9x6", "--square", "0.03", "--out", str(out)]
        )
        == 0
    )
    assert Camera.read(out).fx == pytest.approx(cam.fx, rel=1e-9)
    assert "RMS reprojection error" in capsys.readouterr().out
    assert (
        main(
            ["calibrate", str(paths[0]), "--pattern", "9x6", "--square", "0.03", "--out", str(out)]
        )
        == 2
    )
