"""Pixels to trajectory: render a demonstration with the virtual camera, track it back."""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from tacit.cli import main
from tacit.core.errors import InputError
from tacit.core.pose import DualQuaternion, rotation_angle_between
from tacit.core.trajectory import Trajectory
from tacit.perception.camera import Camera
from tacit.perception.render import render_video
from tacit.perception.tags import (
    DetectorConfig,
    PoseCandidates,
    TagDetector,
    project_tag_corners,
    tag_pose_candidates,
)
from tacit.perception.track import TrackConfig, estimate_static_pose, resolve_ambiguity, track

FPS = 30.0


def smooth_path(duration: float = 4.0, rate: float = FPS) -> Trajectory:
    """A slow lift-and-turn in the default workspace: cosine-eased line plus a bump, slerp."""
    t = np.arange(0.0, duration, 1.0 / rate)
    s = 0.5 - 0.5 * np.cos(np.pi * t / duration)
    p0, p1 = np.array([0.42, -0.12, 0.05]), np.array([0.6, 0.12, 0.22])
    position = p0 + s[:, None] * (p1 - p0)
    position[:, 2] += 0.04 * np.sin(2.0 * np.pi * t / duration)
    key = Rotation.from_euler("xyz", [[0, 0, 0], [20, -15, 80]], degrees=True)
    quat = Slerp([0.0, 1.0], key)(s).as_quat()
    return Trajectory(t, position, quat, source="smooth_path")


def errors(est: Trajectory, truth: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and rotation [rad] errors at the tracked frames (times are k / fps)."""
    k = np.round(est.t * FPS).astype(int)
    np.testing.assert_allclose(est.t, k / FPS, atol=1e-3)
    dp = np.linalg.norm(est.position - truth.position[k], axis=-1)
    return dp, rotation_angle_between(est.quat, truth.quat[k])


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    return render_video(smooth_path(), tmp_path_factory.mktemp("video"), seed=3, fps=FPS)


def test_round_trip_through_the_cli(rendered, tmp_path, capsys):
    out = tmp_path / "demo.csv"
    assert main(rendered.track_args(out)) == 0
    assert "frames: 120" in capsys.readouterr().out
    est = Trajectory.read(out)
    dp, da = errors(est, rendered.truth)
    rate = len(est) / rendered.n_frames
    pos_rms, rot_rms = math.sqrt(np.mean(dp**2)), math.degrees(math.sqrt(np.mean(da**2)))
    # targets 5 mm, 2 deg, 95 %; measured on this path: about 2 mm, 0.3 deg, 100 %
    assert rate >= 0.95, rate
    assert pos_rms < 0.005, f"position RMS {pos_rms * 1000:.2f} mm"
    assert rot_rms < 2.0, f"rotation RMS {rot_rms:.2f} deg"


def test_camera_frame_without_world_tag_and_tool_offset(rendered):
    config = TrackConfig(tag_size=rendered.object_tag_size, object_tag=rendered.object_tag_id)
    plain = track(rendered.video, rendered.camera, config).trajectory
    # ground truth in the camera frame
    truth = rendered.camera2world.inverse() * rendered.truth.poses
    truth = Trajectory(rendered.truth.t, truth.position, truth.quat)
    dp, da = errors(plain, truth)
    assert math.sqrt(np.mean(dp**2)) < 0.005 and math.degrees(math.sqrt(np.mean(da**2))) < 2.0
    offset = (0.0, 0.0, -0.1)
    moved = track(
        rendered.video,
        rendered.camera,
        TrackConfig(rendered.object_tag_size, rendered.object_tag_id, tool_offset=offset),
    ).trajectory
    expected = plain.position + Rotation.from_quat(plain.quat).apply(offset)
    np.testing.assert_allclose(moved.position, expected, atol=1e-9)


def test_world_tag_pose_estimate(rendered):
    config = TrackConfig(
        tag_size=rendered.object_tag_size,
        object_tag=rendered.object_tag_id,
        world_tag=rendered.world_tag_id,
        world_tag_size=rendered.world_tag_size,
    )
    result = track(rendered.video, rendered.camera, config)
    truth = rendered.camera2world.inverse() * rendered.world_tag2world
    dp, da = result.world_tag2camera.distance(truth)
    assert dp[0] < 0.002 and math.degrees(da[0]) < 0.5, (dp, np.degrees(da))
    assert result.world_inliers >= 30


def test_aligned_corners_beat_the_quad_fit_on_rendered_frames(rendered):
    """The measurement behind the default refinement: corner error against the truth."""
    cap = cv2.VideoCapture(str(rendered.video))
    object2camera = (rendered.camera2world.inverse() * rendered.truth.poses).as_matrix()
    rms = {}
    frames = []
    for _ in range(0, 40):
        ok, frame = cap.read()
        frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
    # undistorted pixels: compare on the rectified frames the tracker uses
    from tacit.perception.tags import Rectifier

    rect = Rectifier(rendered.camera)
    for refine in ("ecc", "apriltag", "subpix"):
        det = TagDetector(DetectorConfig(refine=refine))
        err = []
        for k, gray in enumerate(frames):
            d = det.find(rect.apply(gray), rendered.object_tag_id)
            truth = project_tag_corners(object2camera[k], rendered.object_tag_size, rect.camera)
            err.append(d.corners - truth)
        rms[refine] = float(np.sqrt(np.mean(np.sum(np.square(err), axis=-1))))
    assert rms["ecc"] < 0.12, rms
    assert rms["ecc"] < 0.6 * rms["apriltag"] and rms["ecc"] < 0.6 * rms["subpix"], rms


def _candidates(rotvecs_a, rotvecs_b, err_a, err_b) -> list[PoseCandidates]:
    return [
        PoseCandidates(np.array([a, b]), np.array([[0, 0, 1.0]] * 2), np.array([ea, eb]))
        for a, b, ea, eb in zip(rotvecs_a, rotvecs_b, err_a, err_b, strict=True)
    ]


def test_ambiguity_follows_the_previous_pose():
    """Where the wrong solution reprojects slightly better, temporal consistency wins."""
    rng = np.random.default_rng(0)
    n = 50
    t = np.arange(n) / FPS
    true = np.stack([np.linspace(0.3, 0.6, n), np.zeros(n), np.zeros(n)], axis=-1)
    flip = true * [-1.0, 1.0, 1.0]  # the mirrored tilt
    wrong_better = rng.random(n) < 0.3
    wrong_better[10] = False
    err_true = np.where(wrong_better, 0.30, 0.2)
    err_flip = np.where(wrong_better, 0.25, 0.9)
    err_flip[10] = 5.0  # one clear frame anchors the stretch
    # candidates sorted best first, as tag_pose_candidates returns them
    first = np.where(wrong_better[:, None], flip, true)
    second = np.where(wrong_better[:, None], true, flip)
    e1, e2 = np.minimum(err_true, err_flip), np.maximum(err_true, err_flip)
    choice, flips = resolve_ambiguity(
        t, _candidates(first, second, e1, e2), 3.0, math.radians(45), 0.5
    )
    assert np.array_equal(choice == 1, wrong_better)
    assert flips == wrong_better.sum()


def test_static_pose_votes_out_flipped_frames():
    rng = np.random.default_rng(1)
    n = 40
    true = Rotation.from_euler("xyz", [30, 10, 5], degrees=True)
    noise = Rotation.from_rotvec(rng.normal(0, math.radians(0.3), (n, 3)))
    good = (noise * true).as_rotvec()
    bad = (Rotation.from_euler("x", -60, degrees=True) * true).as_rotvec()
    wrong = rng.random(n) < 0.35  # the flipped solution reprojects better in 35 % of frames
    a = np.where(wrong[:, None], bad, good)
    b = np.where(wrong[:, None], good, bad)
    cands = [
        PoseCandidates(np.array([x, y]), np.array([[0.1, 0.2, 1.0]] * 2), np.array([0.2, 0.3]))
        for x, y in zip(a, b, strict=True)
    ]
    pose, inliers = estimate_static_pose(cands, math.radians(5))
    assert inliers == n
    assert math.degrees(rotation_angle_between(pose.quat, true.as_quat()[None])[0]) < 0.3


def test_pose_candidates_recover_a_known_pose():
    camera = Camera.from_fov(640, 480, 60.0)
    tag2camera = DualQuaternion.from_pq(
        [0.05, -0.02, 0.6], Rotation.from_euler("xyz", [160, 20, 30], degrees=True).as_quat()
    )
    corners = project_tag_corners(tag2camera.as_matrix()[0], 0.05, camera)
    cands = tag_pose_candidates(corners, 0.05, camera)
    best = DualQuaternion.from_pq(cands.tvec[0], cands.quat[0])
    dp, da = best.distance(tag2camera)
    assert dp[0] < 1e-6 and da[0] < 1e-6 and cands.error[0] < 1e-6
    assert cands.error[1] >= cands.error[0]


# ----- bad input -------------------------------------------------------------------------------
def test_unreadable_video_is_exit_2(rendered, tmp_path, capsys):
    bad = tmp_path / "broken.mp4"
    bad.write_text("this is not a video")
    code = main(
        [
            "track",
            str(bad),
            "--camera",
            str(rendered.camera_file),
            "--tag-size",
            "0.04",
            "--object-tag",
            "0",
            "--out",
            str(tmp_path / "o.csv"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "broken.mp4" in err and "video" in err and "Traceback" not in err
    assert not (tmp_path / "o.csv").exists()


def test_camera_missing_field_is_exit_2(rendered, tmp_path, capsys):
    cam = tmp_path / "camera.json"
    cam.write_text(
        '{"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640, "dist": [0,0,0,0,0]}'
    )
    code = main(
        [
            "track",
            str(rendered.video),
            "--camera",
            str(cam),
            "--tag-size",
            "0.04",
            "--object-tag",
            "0",
            "--out",
            str(tmp_path / "o.csv"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "camera.json" in err and "'height'" in err


def test_tag_never_seen_is_exit_2(rendered, tmp_path, capsys):
    code = main(
        [
            "track",
            str(rendered.video),
            "--camera",
            str(rendered.camera_file),
            "--tag-size",
            "0.04",
            "--object-tag",
            "7",
            "--out",
            str(tmp_path / "o.csv"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "object tag id 7" in err and "never seen" in err
    assert not (tmp_path / "o.csv").exists()


def test_image_folder_needs_fps_and_reads_in_name_order(rendered, tmp_path):
    cap = cv2.VideoCapture(str(rendered.video))
    folder = tmp_path / "frames"
    folder.mkdir()
    for k in range(12):
        ok, frame = cap.read()
        assert ok
        cv2.imwrite(str(folder / f"frame{k}.png"), frame)  # frame10 sorts after frame9
    config = TrackConfig(tag_size=0.04, object_tag=0)
    with pytest.raises(InputError, match="--fps"):
        track(folder, rendered.camera, config)
    result = track(folder, rendered.camera, TrackConfig(tag_size=0.04, object_tag=0, fps=FPS))
    assert result.frames == 12
    np.testing.assert_allclose(result.trajectory.t, np.arange(12) / FPS)
    truth = rendered.camera2world.inverse() * rendered.truth.poses[:12]
    dp = np.linalg.norm(result.trajectory.position - truth.position, axis=-1)
    assert dp.max() < 0.01


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(world_pose=(0, 0, 0, 0, 0, 0, 1)), "needs --world-tag"),
        (dict(world_tag=0), "must differ"),
        (dict(tag_size=-0.04), "--tag-size"),
    ],
)
def test_bad_config(kwargs, match):
    with pytest.raises(InputError, match=match):
        TrackConfig(**{"tag_size": 0.04, "object_tag": 0, **kwargs})


def test_render_is_seeded_and_checks_its_input(tmp_path):
    path = smooth_path(duration=0.4)

    def first_frames(out, seed):
        res = render_video(path, out, seed=seed, fps=FPS)
        cap = cv2.VideoCapture(str(res.video))
        return np.stack([cap.read()[1] for _ in range(res.n_frames)]), res

    a, res = first_frames(tmp_path / "a", 5)
    b, _ = first_frames(tmp_path / "b", 5)
    c, _ = first_frames(tmp_path / "c", 6)
    assert res.n_frames == 12 and a.shape == (12, 480, 640, 3)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert Camera.read(res.camera_file) == res.camera
    assert res.command("demo.csv").startswith(f"tacit track {res.video} --camera ")
    with pytest.raises(InputError, match="noise level"):
        render_video(path, tmp_path / "d", level="extreme")
    with pytest.raises(InputError, match="different ids"):
        render_video(path, tmp_path / "d", object_tag_id=1, world_tag_id=1)


def test_motion_blur_rescue(tmp_path):
    """The generator's bottle shaking: blur defeats the decoder in many frames; the tolerant
    detector plus template alignment recovers poses there, as accurate as the others."""
    from tacit.perception.synthetic import simulate

    shake = simulate("shake_bottle", seed=0, rate=FPS, noise="none").clean.between(2.5, 6.5)
    video = render_video(shake, tmp_path, seed=0, fps=FPS)
    base = TrackConfig(
        tag_size=0.04,
        object_tag=0,
        world_tag=1,
        world_tag_size=0.1,
        world_pose=tuple(float(v) for v in video.world_pose.split(",")),
    )
    plain = track(video.video, video.camera, replace(base, blur_rescue=False))
    rescued = track(video.video, video.camera, base)
    assert rescued.rescued >= 5 and rescued.object_frames == plain.object_frames + rescued.rescued
    dp, da = errors(rescued.trajectory, video.truth)
    assert math.sqrt(np.mean(dp**2)) < 0.005 and math.degrees(math.sqrt(np.mean(da**2))) < 2.0


def test_camera_faces_the_tag():
    from tacit.perception.render import viewing_direction

    up = np.tile([0.0, 0.0, 0.0, 1.0], (5, 1))
    np.testing.assert_allclose(
        viewing_direction(up), [-math.cos(math.radians(50)), 0, -math.sin(math.radians(50))]
    )
    # a pen writing on a board at x = 0.75: its tag faces -x, the camera looks along +x
    board = Rotation.from_euler("y", [[-90.0]] * 5, degrees=True).as_quat()
    d = viewing_direction(board)
    assert d[0] > 0.8 and abs(d[1]) < 1e-9 and d[2] == pytest.approx(-0.5)


def test_camera_for_another_image_size_is_exit_2(rendered, tmp_path, capsys):
    cam = tmp_path / "camera.json"
    Camera(600.0, 600.0, 639.5, 359.5, 1280, 720).write(cam)
    args = [
        "track",
        str(rendered.video),
        "--camera",
        str(cam),
        "--tag-size",
        "0.04",
        "--object-tag",
        "0",
        "--out",
        str(tmp_path / "o.csv"),
    ]
    assert main(args) == 2
    assert "640x480" in capsys.readouterr().err


@pytest.mark.parametrize("flag, value", [("--object-tag", "587"), ("--world-tag", "-1")])
def test_tag_id_outside_the_family_is_exit_2_before_reading(
    rendered, tmp_path, capsys, flag, value
):
    ids = {"--object-tag": "0", flag: value}
    argv = ["track", str(rendered.video), "--camera", str(rendered.camera_file), "--tag-size",
            "0.04", "--out", str(tmp_path / "o.csv")]  # fmt: skip
    for name, tag in ids.items():
        argv += [name, tag]
    if flag == "--world-tag":
        argv += ["--world-tag-size", "0.1"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err and "[0, 586]" in err
    assert not (tmp_path / "o.csv").exists()


def _chain(tmp_path, task, noise):
    """``tacit simulate TASK --noise NOISE --video``, then the ``track`` command it prints:
    tracked.csv against truth.csv, as a user runs them (position errors [m], angles [rad])."""
    import contextlib
    import io
    import shlex

    out = tmp_path / "sim"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["simulate", str(task), "--noise", noise, "--video", "--out", str(out)]) == 0
    command = next(line for line in printed.getvalue().splitlines() if "track it:" in line)
    argv = shlex.split(command.split("track it:", 1)[1])
    assert argv[0] == "tacit" and main(argv[1:]) == 0
    tracked, truth = Trajectory.read(out / "tracked.csv"), Trajectory.read(out / "truth.csv")
    position, quat = truth.sample(tracked.t)
    return tracked.position - position, rotation_angle_between(tracked.quat, quat)


def test_the_video_chain_has_no_systematic_offset(tmp_path):
    """checkout_scan rendered without nuisances and tracked back has no steady offset. (It had
    one of 2.5 mm along the line of sight: the renderer point-sampled its tags and the alignment
    template was sharper than the frames, so the 21 px tag looked 0.3 % too small, too far.)"""
    dp, da = _chain(tmp_path, "checkout_scan", "none")
    offset = np.linalg.norm(dp.mean(axis=0))
    rms = math.sqrt(np.mean(np.sum(dp**2, axis=1)))
    # measured: offset 0.57 mm, RMS 1.25 mm (before: offset 2.54 mm, RMS 3.02 mm)
    assert offset < 0.001, f"mean offset {1000 * offset:.2f} mm {np.round(1000 * dp.mean(0), 2)}"
    assert rms < 0.002, f"position RMS {1000 * rms:.2f} mm"
    assert math.degrees(math.sqrt(np.mean(da**2))) < 0.5
