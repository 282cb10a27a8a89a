"""Tag detection and pose on real third-party photos (real data `apriltag/`, see tests/data.py)."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from tacit.perception.camera import Camera
from tacit.perception.tags import APRILTAG_PIXEL_OFFSET, TagDetector, tag_pose_candidates

from data import data_path, needs_data

DT = data_path("apriltag", "dt_apriltags")
KSC = data_path("apriltag", "apriltag_robotics")
TAG_SIZE = 0.065  # [m] test_info.yaml

# tags in each multiple-tag photo, as the upstream AprilTag 3 detector finds them
MULTIPLE = {
    1: {22, 24, 58, 85, 144, 198},
    2: {22, 24, 85, 144, 198},
    3: {22, 24, 58, 85, 144, 198},
    4: {22, 24, 58, 85, 144, 198},
    5: {22, 24, 85, 198},
    6: {22, 24, 58, 85, 144, 198},
    7: {22, 24, 58, 85, 144, 198},
    8: {85, 144, 198},
    9: {22, 24, 58, 85, 144},
    10: {24, 58, 85, 198},
}

needs_dt = needs_data("apriltag", "dt_apriltags")


@pytest.fixture(scope="module")
def detector():
    return TagDetector()


def _gray(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    assert image is not None, path
    return image


@needs_dt
def test_rotation_set_tag_found_and_angles(detector):
    info = yaml.safe_load((DT / "test_info.yaml").read_text())["rotation_test"]
    camera = Camera.from_matrix(np.reshape(info["K"], (3, 3)), info["width"], info["height"])
    rotations = {}
    for name in info["files"]:
        angle = int(re.search(r"(-?\d+)\.png$", name).group(1))
        found = detector.find(_gray(DT / name), 76)
        assert found is not None, f"tag 76 not found in {name}"
        best = tag_pose_candidates(found.corners, TAG_SIZE, camera)
        rotations[angle] = Rotation.from_rotvec(best.rvec[0])
    assert len(rotations) == 15
    # rotation of the tag relative to the 0 deg photo, signed by its axis along the stand (tag y)
    measured = {}
    for angle, rot in rotations.items():
        rel = (rotations[0].inv() * rot).as_rotvec()
        measured[angle] = np.degrees(np.linalg.norm(rel)) * np.sign(rel[1] or 1.0)
    # the photos' sign convention is opposite to ours: a positive name is a negative turn about y
    errors = {a: abs(-a - m) for a, m in measured.items()}
    good = [a for a, e in errors.items() if e <= 5.0]
    assert len(good) >= 13, f"within 5 deg: {sorted(good)}; errors {errors}"
    # and the turns grow monotonically with the named angle
    order = sorted(measured)
    assert np.all(np.diff([-measured[a] for a in order]) > 0), measured


@needs_dt
def test_every_tag_found_in_multiple_tag_photos(detector):
    for k, expected in MULTIPLE.items():
        path = DT / f"test_image_multiple_{k:02d}.png"
        ids = {d.id for d in detector.detect(_gray(path))}
        assert ids == expected, f"{path.name}: missing {expected - ids}, extra {ids - expected}"


def _ksc_truth(path: Path) -> np.ndarray:
    tags = []
    for line in path.read_text().splitlines():
        numbers = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", line)]
        if len(numbers) == 9:
            tags.append(np.reshape(numbers[1:], (4, 2)))
    return np.array(tags)


@needs_data("apriltag", "apriltag_robotics")
def test_ksc_recall_against_upstream_corners(detector):
    """Upstream corners (AprilTag pixel convention, +0.5 px; its corner order is ours reversed
    and rolled by two) matched within 1.5 px at every corner. Measured recall: 43/47 = 0.915."""
    hits = total = 0
    for txt in sorted(KSC.glob("*.txt")):
        truth = _ksc_truth(txt)
        found = [
            np.roll(d.corners[::-1], 2, axis=0) + APRILTAG_PIXEL_OFFSET
            for d in detector.detect(_gray(txt.with_suffix(".jpg")))
            if d.id == 0
        ]
        for tag in truth:
            total += 1
            err = min((np.abs(f - tag).max() for f in found), default=np.inf)
            hits += err <= 1.5
    assert total == 47
    assert hits / total >= 0.85, f"recall {hits}/{total}"
