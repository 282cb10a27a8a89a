"""Tracking speed and accuracy on rendered videos, on one core.

Prints four tables:

0. the real photos (real data ``apriltag/``, found through ``tests/data.py``: ``$TACIT_DATA``;
   skipped with a line saying why when absent): tag 76's turn relative to the 0 deg photo
   against the named angle, the tags found in the multiple-tag photos, and the recall of the
   upstream detector's corners (within 1.5 px) on the KSC photos;
1. accuracy of ``track`` against the renderer's ground truth at 640x480 for each nuisance level
   (object2world position and rotation RMS, frames with the object tag);
2. the chain a user runs: ``tacit simulate checkout_scan --noise LEVEL --video`` and then the
   ``tacit track`` command it prints, ``tracked.csv`` against ``truth.csv`` (position and
   rotation RMS, and the mean position offset, which a systematic error shows up in);
3. frames per second of the whole ``track`` (decode, rectify, detect, align, pose) at 640x480
   and 1280x720, with the detection step alone beside the same frames through pupil-apriltags
   (the upstream AprilTag 3 C library; benchmark only, never a dependency) when it is installed,
   and both detectors' corner error against the truth.

Run: ``.venv/bin/python benchmarks/tracking.py`` (about two minutes).
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("TACIT_QUIET", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation, Slerp  # noqa: E402

from tacit.core.pose import rotation_angle_between  # noqa: E402
from tacit.core.trajectory import Trajectory  # noqa: E402
from tacit.perception.camera import Camera  # noqa: E402
from tacit.perception.render import DEFAULT_DIST, render_video  # noqa: E402
from tacit.perception.tags import (  # noqa: E402
    APRILTAG_PIXEL_OFFSET,
    Rectifier,
    TagDetector,
    project_tag_corners,
)
from tacit.perception.track import TrackConfig, track  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from data import data_path, missing_reason  # noqa: E402

FPS = 30.0


def demo_path(duration: float) -> Trajectory:
    """Lift, carry and turn across the workspace (cosine-eased), 30 Hz."""
    t = np.arange(0.0, duration, 1.0 / FPS)
    s = 0.5 - 0.5 * np.cos(np.pi * t / duration)
    p0, p1 = np.array([0.4, -0.15, 0.05]), np.array([0.62, 0.15, 0.25])
    position = p0 + s[:, None] * (p1 - p0)
    position[:, 2] += 0.05 * np.sin(2.0 * np.pi * t / duration)
    key = Rotation.from_euler("xyz", [[0, 0, 0], [25, -15, 90]], degrees=True)
    return Trajectory(t, position, Slerp([0.0, 1.0], key)(s).as_quat(), source="demo_path")


def accuracy(video, traj: Trajectory) -> tuple[float, float, float]:
    config = TrackConfig(
        tag_size=video.object_tag_size,
        object_tag=video.object_tag_id,
        world_tag=video.world_tag_id,
        world_tag_size=video.world_tag_size,
        world_pose=tuple(float(v) for v in video.world_pose.split(",")),
    )
    est = track(video.video, video.camera, config).trajectory
    k = np.round(est.t * video.fps).astype(int)
    dp = np.linalg.norm(est.position - video.truth.position[k], axis=-1)
    da = rotation_angle_between(est.quat, video.truth.quat[k])
    return (
        1000.0 * math.sqrt(np.mean(dp**2)),
        math.degrees(math.sqrt(np.mean(da**2))),
        100.0 * len(est) / video.n_frames,
    )


def frames_of(path: Path, rect: Rectifier) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, frame = cap.read()
        if not ok:
            return out
        out.append(rect.apply(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)))


def best_time(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def corner_rms(found: list, truth: list) -> float:
    err = [f - t for f, t in zip(found, truth, strict=True) if f is not None]
    return float(np.sqrt(np.mean(np.sum(np.square(err), axis=-1)))) if err else math.nan


def real_photos() -> None:
    import re

    import yaml

    from tacit.perception.tags import tag_pose_candidates

    detector = TagDetector()
    if reason := missing_reason("apriltag", "dt_apriltags"):
        print(f"skipped the real photos: {reason}\n")
        return
    dt = data_path("apriltag", "dt_apriltags")
    info = yaml.safe_load((dt / "test_info.yaml").read_text())["rotation_test"]
    camera = Camera.from_matrix(np.reshape(info["K"], (3, 3)), info["width"], info["height"])
    rot = {}
    for name in info["files"]:
        d = detector.find(cv2.imread(str(dt / name), cv2.IMREAD_GRAYSCALE), 76)
        if d is not None:
            c = tag_pose_candidates(d.corners, 0.065, camera)
            rot[int(re.search(r"(-?\d+)\.png$", name).group(1))] = Rotation.from_rotvec(c.rvec[0])
    print(f"rotation photos: tag 76 found in {len(rot)} of {len(info['files'])}")
    print(f"{'named [deg]':>12s} {'measured [deg]':>15s} {'error [deg]':>12s}")
    good = 0
    for angle in sorted(rot):
        rel = (rot[0].inv() * rot[angle]).as_rotvec()
        turn = -np.degrees(np.linalg.norm(rel)) * np.sign(rel[1] or 1.0)  # opposite sign
        good += abs(turn - angle) <= 5.0
        print(f"{angle:12d} {turn:15.1f} {abs(turn - angle):12.1f}")
    print(f"within 5 deg: {good} of {len(rot)}")
    photos = sorted(dt.glob("test_image_multiple_*.png"))
    grays = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in photos]
    ours = [{d.id for d in detector.detect(g)} for g in grays]
    print(f"multiple-tag photos: tags found per photo {[len(i) for i in ours]}")
    try:
        from pupil_apriltags import Detector as PupilDetector

        pupil = PupilDetector(families="tag36h11", nthreads=1, quad_decimate=1.0)
        theirs = [{d.tag_id for d in pupil.detect(g)} for g in grays]
        same = sum(a == b for a, b in zip(ours, theirs, strict=True))
        print(
            f"  upstream AprilTag 3 (pupil-apriltags): {[len(i) for i in theirs]}; "
            f"same ids in {same} of {len(photos)} photos"
        )
    except ImportError:
        pass
    if reason := missing_reason("apriltag", "apriltag_robotics"):
        print(f"skipped the KSC photos: {reason}\n")
        return
    hits = total = 0
    for txt in sorted(data_path("apriltag", "apriltag_robotics").glob("*.txt")):
        gray = cv2.imread(str(txt.with_suffix(".jpg")), cv2.IMREAD_GRAYSCALE)
        found = [
            np.roll(d.corners[::-1], 2, axis=0) + APRILTAG_PIXEL_OFFSET
            for d in detector.detect(gray)
            if d.id == 0
        ]
        for line in txt.read_text().splitlines():
            numbers = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", line)]
            if len(numbers) != 9:
                continue
            tag = np.reshape(numbers[1:], (4, 2))
            total += 1
            hits += min((np.abs(f - tag).max() for f in found), default=np.inf) <= 1.5
    print(
        f"KSC photos: upstream corners recalled within 1.5 px: {hits}/{total} "
        f"= {100.0 * hits / total:.1f} %\n"
    )


def video_chain(task: str, level: str, out: Path) -> tuple[float, float, np.ndarray, float]:
    """``tacit simulate TASK --noise LEVEL --video --out OUT`` and the ``track`` command it
    prints, through the command line's own ``main``: position RMS [mm], rotation RMS [deg], the
    mean offset (3,) [mm] of tracked.csv against truth.csv, and the frames with the tag [%]."""
    import contextlib
    import io
    import re
    import shlex

    from tacit.cli import main as tacit

    printed, tracking = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = tacit(["simulate", task, "--noise", level, "--video", "--out", str(out)])
    line = next(ln for ln in printed.getvalue().splitlines() if "track it:" in ln)
    argv = shlex.split(line.split("track it:", 1)[1])[1:]  # drop "tacit"
    with contextlib.redirect_stdout(tracking):
        code = code or tacit(argv)
    if code:
        raise RuntimeError(f"the chain failed with exit code {code}: {printed.getvalue()}")
    tracked, truth = Trajectory.read(out / "tracked.csv"), Trajectory.read(out / "truth.csv")
    position, quat = truth.sample(tracked.t)
    dp = tracked.position - position
    da = rotation_angle_between(tracked.quat, quat)
    # "object tag: 234 frames (100.0 %), ..."
    frames = float(re.search(r"object tag: \d+ frames \(([\d.]+) %\)", tracking.getvalue())[1])
    return (
        1000.0 * math.sqrt(np.mean(np.sum(dp**2, axis=1))),
        math.degrees(math.sqrt(np.mean(da**2))),
        1000.0 * dp.mean(axis=0),
        frames,
    )


def main() -> int:
    cv2.setNumThreads(1)
    real_photos()
    tmp = Path(tempfile.mkdtemp(prefix="tacit-bench-"))
    traj = demo_path(5.0)

    print("accuracy at 640x480, 5 s at 30 fps, tag 4 cm (object2world against ground truth)")
    print(
        f"{'level':8s} {'position RMS [mm]':>18s} {'rotation RMS [deg]':>19s} {'frames [%]':>11s}"
    )
    for level in ("none", "low", "default", "high"):
        video = render_video(traj, tmp / level, seed=1, fps=FPS, level=level)
        pos, rot, rate = accuracy(video, traj)
        print(f"{level:8s} {pos:18.2f} {rot:19.2f} {rate:11.1f}")

    task = "checkout_scan"
    print(f"\nthe video chain: tacit simulate {task} --noise LEVEL --video, then the tacit track")
    print("command it prints; tracked.csv against truth.csv (seed 0, 640x480 at 30 fps)")
    print(
        f"{'level':8s} {'position RMS [mm]':>18s} {'rotation RMS [deg]':>19s} "
        f"{'mean offset x, y, z [mm]':>26s} {'frames [%]':>11s}"
    )
    for level in ("none", "low", "default", "high"):
        pos, rot, offset, rate = video_chain(task, level, tmp / f"chain-{level}")
        shown = ", ".join(f"{v:+.2f}" for v in offset)
        print(f"{level:8s} {pos:18.2f} {rot:19.2f} {shown:>26s} {rate:11.1f}")

    try:
        from pupil_apriltags import Detector as PupilDetector
    except ImportError as err:
        PupilDetector = None
        print(f"\npupil-apriltags not available ({err}); no side-by-side column")

    print("\nspeed on one core (cv2.setNumThreads(1)), 3 s clip, level default")
    header = f"{'size':10s} {'track fps':>10s} {'detect fps':>11s} {'corner RMS px':>14s}"
    if PupilDetector is not None:
        header += f" {'pupil fps':>10s} {'pupil RMS px':>13s} {'ours/pupil':>11s}"
    print(header)
    short = demo_path(3.0)
    for width, height in ((640, 480), (1280, 720)):
        camera = Camera(**{**Camera.from_fov(width, height, 60.0).to_dict(), "dist": DEFAULT_DIST})
        video = render_video(short, tmp / f"{width}", camera=camera, seed=2, fps=FPS)
        config = TrackConfig(tag_size=video.object_tag_size, object_tag=video.object_tag_id)
        n = video.n_frames
        t_track = best_time(lambda v=video, c=config: track(v.video, v.camera, c))
        rect = Rectifier(video.camera)
        frames = frames_of(video.video, rect)
        object2camera = (video.camera2world.inverse() * video.truth.poses).as_matrix()
        truth = [project_tag_corners(m, video.object_tag_size, rect.camera) for m in object2camera]
        detector = TagDetector()
        ours: list = []

        def detect_ours(frames=frames, ours=ours, detector=detector, tag=video.object_tag_id):
            ours.clear()
            for gray in frames:
                d = detector.find(gray, tag)
                ours.append(None if d is None else d.corners)

        t_ours = best_time(detect_ours)
        row = (
            f"{width}x{height:<5d} {n / t_track:10.1f} {n / t_ours:11.1f} "
            f"{corner_rms(ours, truth):14.3f}"
        )
        if PupilDetector is not None:
            pupil = PupilDetector(families="tag36h11", nthreads=1, quad_decimate=1.0)
            theirs: list = []

            def detect_pupil(frames=frames, theirs=theirs, pupil=pupil, tag=video.object_tag_id):
                theirs.clear()
                for gray in frames:
                    found = [d for d in pupil.detect(gray) if d.tag_id == tag]
                    # upstream corner order is ours reversed and rolled by two; pixel centres +0.5
                    theirs.append(
                        np.roll(found[0].corners, 2, axis=0)[::-1] - APRILTAG_PIXEL_OFFSET
                        if found
                        else None
                    )

            t_pupil = best_time(detect_pupil)
            row += f" {n / t_pupil:10.1f} {corner_rms(theirs, truth):13.3f} {t_pupil / t_ours:6.2f}"
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
