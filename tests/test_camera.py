"""Camera intrinsics: camera.json and OpenCV/ROS calibration files, round trips, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from perception.camera import Camera
from perception.errors import InputError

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
