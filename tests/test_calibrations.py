"""Calibration files as labs ship them (OpenCV YAML/XML spellings, ROS camera_info, Kalibr
camchains) and fitting a calibration to the frames it is used on."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tacit.core.errors import InputError
from tacit.perception.camera import Camera, load_camera, read_calibration

K = np.array([[900.0, 0.0, 639.5], [0.0, 905.0, 359.5], [0.0, 0.0, 1.0]])
DIST = (-0.1, 0.02, 0.001, -0.002, 0.003)
SIZE = (1280, 720)


def check(cal, size=SIZE):
    np.testing.assert_allclose(cal.matrix, K, atol=1e-12)
    np.testing.assert_allclose(cal.dist, DIST, atol=1e-12)
    assert cal.size == size


@pytest.mark.parametrize("suffix", [".yaml", ".xml"])
@pytest.mark.parametrize(
    "matrix, dist, size",
    [
        ("camera_matrix", "distortion_coefficients", ("image_width", "image_height")),
        ("K", "D", ("width", "height")),
        ("cameraMatrix", "distCoeffs", "imageSize"),
    ],
)
def test_opencv_filestorage_spellings(tmp_path, suffix, matrix, dist, size):
    import cv2

    path = tmp_path / f"calib{suffix}"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if isinstance(size, tuple):
        fs.write(size[0], SIZE[0])
        fs.write(size[1], SIZE[1])
    else:
        fs.write(size, np.array(SIZE, dtype=float).reshape(1, 2))
    fs.write(matrix, K)
    fs.write(dist, np.array(DIST).reshape(1, 5))
    fs.write("avg_reprojection_error", 0.21)
    fs.release()
    check(read_calibration(path))


def test_old_opencv_yaml_header(tmp_path):
    path = tmp_path / "old.yml"
    path.write_text(
        "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\n"
        "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        f"   data: [ {', '.join(str(v) for v in K.ravel())} ]\n"
        "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
        f"   data: [ {', '.join(str(v) for v in DIST)} ]\n"
    )
    check(read_calibration(path))


def test_plain_yaml_and_ros_camera_info_messages(tmp_path):
    k, d = K.ravel().tolist(), list(DIST)
    cases = {
        # a ROS 1 CameraInfo message as rostopic echo prints it
        "ros1.yaml": {
            "height": 720,
            "width": 1280,
            "distortion_model": "plumb_bob",
            "D": d,
            "K": k,
        },
        # ROS 2 spells the fields in lower case
        "ros2.yaml": {
            "height": 720,
            "width": 1280,
            "distortion_model": "plumb_bob",
            "d": d,
            "k": k,
        },
        # the camera_calibration file (rows/cols/data maps)
        "ost.yaml": {
            "image_width": 1280,
            "image_height": 720,
            "camera_matrix": {"rows": 3, "cols": 3, "data": k},
            "distortion_model": "plumb_bob",
            "distortion_coefficients": {"rows": 1, "cols": 5, "data": d},
        },
        "nested.yaml": {"K": K.tolist(), "D": d, "resolution": list(SIZE)},
    }
    import yaml

    for name, data in cases.items():
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data))
        check(read_calibration(path))
    # eight rational-polynomial coefficients are fine when the extra ones are 0
    path = tmp_path / "rational.yaml"
    path.write_text(yaml.safe_dump({**cases["ros1.yaml"], "D": d + [0, 0, 0]}))
    check(read_calibration(path))


def test_fisheye_models_are_refused(tmp_path):
    import yaml

    path = tmp_path / "fish.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "K": K.ravel().tolist(),
                "D": [0.1, 0, 0, 0],
                "distortion_model": "equidistant",
                "width": 1280,
                "height": 720,
            }
        )
    )
    with pytest.raises(InputError, match="fisheye"):
        read_calibration(path)


KALIBR = """\
cam0:
  cam_overlaps: [1]
  camera_model: pinhole
  distortion_coeffs: [-0.1, 0.02, 0.001, -0.002]
  distortion_model: radtan
  intrinsics: [900.0, 905.0, 639.5, 359.5]
  resolution: [1280, 720]
  rostopic: /cam0/image_raw
  T_cam_imu:
  - [1.0, 0.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
"""


def test_kalibr_camchains(tmp_path):
    one = tmp_path / "camchain.yaml"
    one.write_text(KALIBR)
    cal = read_calibration(one)
    np.testing.assert_allclose(cal.matrix, K, atol=1e-12)
    np.testing.assert_allclose(cal.dist, (*DIST[:4], 0.0), atol=1e-12)
    assert cal.size == SIZE
    two = tmp_path / "stereo.yaml"
    two.write_text(KALIBR + KALIBR.replace("cam0:", "cam1:").replace("639.5", "641.0"))
    with pytest.raises(
        InputError, match=r"2 cameras \(cam0, cam1\): choose one as stereo.yaml#cam0"
    ):
        read_calibration(two)
    assert read_calibration(f"{two}#cam1").matrix[0, 2] == 641.0
    with pytest.raises(InputError, match="no camera 'cam7'"):
        read_calibration(f"{two}#cam7")
    fish = tmp_path / "fish.yaml"
    fish.write_text(KALIBR.replace("radtan", "equidistant"))
    with pytest.raises(InputError, match="equidistant"):
        read_calibration(fish)
    omni = tmp_path / "omni.yaml"
    omni.write_text(KALIBR.replace("camera_model: pinhole", "camera_model: omni"))
    with pytest.raises(InputError, match="pinhole"):
        read_calibration(omni)


def _calibration(tmp_path, size=True):
    data = {"K": K.ravel().tolist(), "D": list(DIST)}
    if size:
        data.update(width=SIZE[0], height=SIZE[1])
    path = tmp_path / ("sized.json" if size else "nosize.json")
    path.write_text(json.dumps(data))
    return path


def test_another_resolution_of_the_same_aspect_is_scaled(tmp_path):
    """A calibration at 1280x720 on 640x360 frames: the scaled camera projects every point
    where the full camera's pixel lands after the image is resized."""
    notes = []
    cam = load_camera(_calibration(tmp_path), (640, 360), notes)
    assert cam.size == (640, 360)
    assert cam.cx == pytest.approx(319.5) and cam.cy == pytest.approx(179.5)
    assert len(notes) == 1 and "1280x720" in notes[0] and "640x360" in notes[0]
    full = load_camera(_calibration(tmp_path), SIZE)
    pts = np.random.default_rng(3).uniform([-0.3, -0.2, 0.8], [0.3, 0.2, 2.0], (50, 3))
    expected = (full.project(pts) + 0.5) * 0.5 - 0.5
    np.testing.assert_allclose(cam.project(pts), expected, atol=1e-9)
    odd = load_camera(_calibration(tmp_path), (854, 480), [])  # rounded to even widths
    assert odd.fx == pytest.approx(900.0 * 854 / 1280) and odd.fy == pytest.approx(
        905.0 * 480 / 720
    )


def test_another_aspect_ratio_is_refused(tmp_path):
    with pytest.raises(InputError) as err:
        load_camera(_calibration(tmp_path), (640, 480))
    message = str(err.value)
    assert "1280x720" in message and "640x480" in message and "aspect" in message
    assert "\n" not in message


def test_no_size_and_a_principal_point_outside_the_frame(tmp_path):
    path = _calibration(tmp_path, size=False)
    with pytest.raises(InputError) as err:
        load_camera(path, (640, 360))
    message = str(err.value)
    assert "640x360" in message and "outside" in message and "higher resolution" in message
    assert "about 1280x720" in message
    notes = []
    cam = load_camera(path, SIZE, notes)
    assert cam.size == SIZE and notes and "no image size" in notes[0]
    with pytest.raises(InputError, match="does not state its image size"):
        Camera.read(path)


def test_track_refuses_a_calibration_for_other_frames(tmp_path, capsys):
    import cv2

    from tacit.cli import main

    folder = tmp_path / "frames"
    folder.mkdir()
    for k in range(2):
        cv2.imwrite(str(folder / f"f{k}.png"), np.full((360, 640), 200, np.uint8))
    args = ["track", str(folder), "--fps", "30", "--tag-size", "0.04", "--object-tag", "0"]
    out = tmp_path / "demo.csv"
    code = main([*args, "--camera", str(_calibration(tmp_path, size=False)), "--out", str(out)])
    assert code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "640x360" in err and "outside" in err
    main([*args, "--camera", str(_calibration(tmp_path)), "--out", str(out)])
    assert "intrinsics scaled by 0.5" in capsys.readouterr().err
