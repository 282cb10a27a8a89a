"""Object pose trajectory from an AprilTag video (``tacit track``).

Input: a video file (timestamps from the container, ``CAP_PROP_POS_MSEC``, else frame / fps) or a
folder of images read in name order at ``fps``. Each frame is undistorted (``Rectifier``), the
object tag is searched in a window around its last detection (the whole frame when that fails;
near its last position a tolerant detector plus the template alignment check recovers tags that
motion blur made undecodable), the world tag in its fixed window on about ``world_frames``
frames, and both IPPE poses of each tag are kept (``perception.tags``). Then:

- **World tag**: the camera is fixed and the world tag does not move, so its pose is estimated
  once from all frames: each frame's two candidates vote for the rotation that most frames agree
  with (within ``world_inlier_angle``), the frames' candidates nearest that rotation are the
  inliers, and the pose is their rotation mean (``Rotation.mean``) and median translation.
- **Object tag ambiguity**: in each stretch of frames without a long gap, the frame whose best
  IPPE solution is most clearly better than the other (highest error ratio) anchors the stretch;
  from it, forwards and backwards, each frame takes the candidate closest in rotation to the
  previous accepted pose, unless that candidate reprojects much worse than the other
  (``ambiguity_ratio``) or both are far from it (``max_rotation_step``), when the lower
  reprojection error decides.
- Frames without the object tag (or with a reprojection error above ``max_reprojection_error``)
  are gaps: absent rows of the output.

Poses out: object2world = world_tag2world * inverse(world_tag2camera) * object2camera, where
world_tag2world is the identity (the world frame is the world tag's frame) or ``world_pose``;
without a world tag, object2camera.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.pose import DualQuaternion, check_quaternion, rotation_angle_between
from tacit.core.trajectory import Trajectory
from tacit.perception.camera import Camera
from tacit.perception.tags import (
    Detection,
    DetectorConfig,
    PoseCandidates,
    Rectifier,
    TagDetector,
    family_size,
    perimeter,
    tag_pose_candidates,
)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")


@dataclass(frozen=True)
class TrackConfig:
    """Settings of ``track``; lengths in metres, angles in radians, errors in pixels."""

    tag_size: float  # [m] object tag black square edge
    object_tag: int
    world_tag: int | None = None
    world_tag_size: float | None = None  # [m] default: tag_size
    world_pose: tuple[float, ...] | None = None  # world_tag2world x,y,z,qx,qy,qz,qw
    fps: float | None = None  # [Hz] image folders; overrides a video's timestamps
    tool_offset: tuple[float, float, float] | None = None  # [m] in the object frame
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    max_reprojection_error: float = 4.0  # [px] RMS; worse detections become gaps
    ambiguity_ratio: float = 3.0  # a candidate this many times worse loses regardless
    max_rotation_step: float = math.radians(45.0)  # [rad] beyond it, history is not trusted
    reseed_gap: float = 0.5  # [s] a longer gap starts a new stretch (new anchor)
    world_inlier_angle: float = math.radians(5.0)  # [rad] world tag rotation inlier radius
    world_frames: int = 60  # about this many views of the world tag are aligned and used
    search_margin: float = 1.0  # [tag edges] search window around the last object detection
    search_frames: int = 3  # the window is used this many frames after the last detection
    blur_rescue: bool = True  # retry a missed object tag in its window with a tolerant detector
    rescue_max_shift: float = 0.15  # [tag edges] alignment may move a rescued corner this far

    def __post_init__(self) -> None:
        if not (self.tag_size > 0 and math.isfinite(self.tag_size)):
            raise InputError(f"--tag-size: expected a positive size in metres, got {self.tag_size}")
        if self.world_tag_size is not None and not self.world_tag_size > 0:
            raise InputError(
                f"--world-tag-size: expected a positive size in metres, got {self.world_tag_size}"
            )
        if self.world_tag is not None and self.world_tag == self.object_tag:
            raise InputError("--world-tag must differ from --object-tag")
        count = family_size(self.detector.family)
        for flag, tag in (("--object-tag", self.object_tag), ("--world-tag", self.world_tag)):
            if tag is not None and not 0 <= tag < count:
                raise InputError(
                    f"{flag}: expected an id of {self.detector.family} in [0, {count - 1}], "
                    f"got {tag}"
                )
        if self.world_pose is not None:
            if self.world_tag is None:
                raise InputError("--world-pose places the world tag: it needs --world-tag")
            if len(self.world_pose) != 7:
                raise InputError("--world-pose: expected 7 numbers x,y,z,qx,qy,qz,qw")
            check_quaternion(self.world_pose[3:], "--world-pose")
        if self.fps is not None and not self.fps > 0:
            raise InputError(f"--fps: expected a positive rate in Hz, got {self.fps}")


@dataclass(frozen=True)
class TrackResult:
    """The trajectory and what the tracker saw.

    trajectory: object2world (or object2camera) at the frames where the object tag was seen.
    world_tag2camera: the world tag's estimated pose (1), or None. errors: (M,) RMS reprojection
    errors [px] of the accepted object poses.
    """

    trajectory: Trajectory
    frames: int
    object_frames: int
    world_frames: int  # frames where the world tag was looked for and seen
    world_checked: int  # frames where it was looked for (about ``world_frames`` of them)
    world_inliers: int
    world_tag2camera: DualQuaternion | None
    camera2world: DualQuaternion | None  # the camera's pose in the output frame (world tag)
    errors: np.ndarray
    flips: int  # frames where temporal consistency overruled the lower reprojection error
    rescued: int  # object detections recovered from motion blur (tolerant detector + alignment)
    frame_shape: tuple[int, int]

    @property
    def detection_rate(self) -> float:
        return self.object_frames / self.frames if self.frames else 0.0

    def summary(self) -> str:
        lines = [
            f"frames: {self.frames} ({self.frame_shape[1]}x{self.frame_shape[0]})",
            f"object tag: {self.object_frames} frames ({100.0 * self.detection_rate:.1f} %), "
            f"median reprojection error {np.median(self.errors):.3f} px, "
            f"{self.flips} ambiguous frames resolved by temporal consistency, "
            f"{self.rescued} recovered from motion blur",
        ]
        if self.world_tag2camera is not None:
            lines.append(
                f"world tag: seen in {self.world_frames} of {self.world_checked} frames looked "
                f"at, pose from {self.world_inliers} consistent views; camera at "
                + ",".join(f"{v:.3f}" for v in self.camera2world.position[0])
                + " m in the world"
            )
        return "\n".join(lines)


# ----- frames ----------------------------------------------------------------------------------
class FrameSource:
    """Grayscale frames and their timestamps [s] from a video file or an image folder."""

    def __init__(self, path: str | os.PathLike, fps: float | None = None):
        import cv2

        self.path = Path(path)
        self.fps = fps
        self.images: list[Path] | None = None
        if self.path.is_dir():
            self.images = sorted(
                (p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES),
                key=lambda p: _natural_key(p.name),
            )
            if not self.images:
                raise InputError(
                    f"no images ({', '.join(IMAGE_SUFFIXES)}) in the folder", str(self.path)
                )
            if fps is None:
                raise InputError("an image folder needs --fps (frames per second)", str(self.path))
            self.total = len(self.images)
            return
        if not self.path.exists():
            raise InputError("video file or image folder not found", str(self.path))
        self._cap = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise InputError("cannot read this file as a video", str(self.path))
        self.total = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None
        self._video_fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)

    def __iter__(self) -> Iterator[tuple[float, np.ndarray]]:
        import cv2

        if self.images is not None:
            for k, name in enumerate(self.images):
                image = cv2.imread(str(name), cv2.IMREAD_GRAYSCALE)
                if image is None:
                    raise InputError("cannot read this file as an image", str(name))
                yield k / self.fps, image
            return
        cap, k, t_prev = self._cap, 0, -math.inf
        rate = self.fps or (self._video_fps if self._video_fps > 0 else None)
        try:
            while True:
                ok, frame = cap.read()
                if not ok:
                    break
                msec = cap.get(cv2.CAP_PROP_POS_MSEC)
                if self.fps is None and msec is not None and math.isfinite(msec) and msec > 0:
                    t = msec / 1000.0
                elif rate:
                    t = k / rate
                else:
                    raise InputError("the video has no timestamps: give --fps", str(self.path))
                if k > 0 and t <= t_prev:  # first frame reports 0 with some backends
                    t = t_prev + (1.0 / rate if rate else 1e-3)
                t_prev = t
                yield t, cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
                k += 1
        finally:
            cap.release()
        if k == 0:
            raise InputError("cannot decode any frame of this video", str(self.path))


def frame_size(source: str | os.PathLike, fps: float | None = None) -> tuple[int, int]:
    """(width, height) [px] of the first frame of a video or image folder: the size a camera
    calibration is fitted to (``perception.camera.load_camera``)."""
    for _, image in FrameSource(source, fps):
        return image.shape[1], image.shape[0]
    raise InputError("no frames", str(source))


def _natural_key(name: str) -> list:
    """``frame2.png`` before ``frame10.png``."""
    return [int(s) if s.isdigit() else s.lower() for s in re.split(r"(\d+)", name)]


# ----- pose bookkeeping ------------------------------------------------------------------------
def _to_matrices(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    m = np.tile(np.eye(4), (len(rvec), 1, 1))
    m[:, :3, :3] = Rotation.from_rotvec(rvec).as_matrix()
    m[:, :3, 3] = tvec
    return m


def estimate_static_pose(
    candidates: list[PoseCandidates], inlier_angle: float
) -> tuple[DualQuaternion, int]:
    """The pose (1) of a tag that does not move, from per-frame IPPE candidate pairs.

    Each candidate's support is the number of frames with a candidate within ``inlier_angle``
    [rad]; the best-supported one picks each frame's nearer candidate; inliers within
    ``inlier_angle`` give the rotation mean and the median translation.
    """
    quat = np.stack([c.quat for c in candidates])  # (F, 2, 4)
    tvec = np.stack([c.tvec for c in candidates])  # (F, 2, 3)
    error = np.stack([c.error for c in candidates])  # (F, 2)
    step = max(1, len(candidates) // 300)  # vote with at most ~300 frames
    votes = quat[::step].reshape(-1, 4)
    vote_err = error[::step].reshape(-1)
    # (V, F, 2) angles between each voting candidate and every frame's candidates
    ang = 2.0 * np.arccos(np.clip(np.abs(np.einsum("vi,fki->vfk", votes, quat)), 0.0, 1.0))
    support = (ang.min(axis=2) < inlier_angle).sum(axis=1)
    best = np.flatnonzero(support == support.max())
    ref = votes[best[np.argmin(vote_err[best])]]
    a = rotation_angle_between(quat, ref)  # (F, 2)
    pick = np.argmin(a, axis=1)
    rows = np.arange(len(candidates))
    inliers = a[rows, pick] < inlier_angle
    q_in = quat[rows, pick][inliers]
    rot = Rotation.from_quat(q_in).mean()
    position = np.median(tvec[rows, pick][inliers], axis=0)
    return DualQuaternion.from_pq(position, rot.as_quat()), int(inliers.sum())


def resolve_ambiguity(
    t: np.ndarray,
    candidates: list[PoseCandidates],
    ambiguity_ratio: float,
    max_rotation_step: float,
    reseed_gap: float,
) -> tuple[np.ndarray, int]:
    """Index (F,) of the chosen IPPE candidate per frame, and how many chose the worse one."""
    quat = np.stack([c.quat for c in candidates])  # (F, 2, 4)
    error = np.stack([c.error for c in candidates])  # (F, 2)
    ratio = error[:, 1] / np.maximum(error[:, 0], 1e-9)
    choice = np.zeros(len(t), dtype=int)
    breaks = np.flatnonzero(np.diff(t) > reseed_gap) + 1
    for seg in np.split(np.arange(len(t)), breaks):
        anchor = seg[np.argmax(ratio[seg])]
        choice[anchor] = 0
        for order in (seg[seg > anchor], seg[seg < anchor][::-1]):
            prev = quat[anchor, 0]
            for k in order:
                a = rotation_angle_between(quat[k], prev)
                j = int(np.argmin(a))
                if (
                    a[j] > max_rotation_step
                    or error[k, j] > ambiguity_ratio * error[k, 1 - j] + 0.5
                ):
                    j = 0  # history is not trustworthy here: lowest reprojection error
                choice[k] = j
                prev = quat[k, j]
    return choice, int(np.count_nonzero(choice))


# ----- tracking --------------------------------------------------------------------------------
def _window(corners: np.ndarray, shape: tuple, margin: float) -> tuple[int, int, int, int]:
    """Search window around a tag: its bounding box grown by ``margin`` edge lengths."""
    grow = max(margin * perimeter(corners) / 4.0, 16.0)
    x0, y0 = np.maximum(np.floor(corners.min(axis=0) - grow), 0).astype(int)
    x1, y1 = np.minimum(np.ceil(corners.max(axis=0) + grow), [shape[1], shape[0]]).astype(int)
    return int(x0), int(y0), int(x1), int(y1)


def _detect_in(detector: TagDetector, frame: np.ndarray, window, tag_id: int) -> list[Detection]:
    """Detections of ``tag_id`` inside ``window`` of ``frame``, in frame pixels."""
    x0, y0, x1, y1 = window
    found = detector.detect(frame[y0:y1, x0:x1], align={tag_id})
    return [Detection(d.id, d.corners + [x0, y0]) for d in found if d.id == tag_id]


def _rescue(
    rescue: TagDetector, detector: TagDetector, frame: np.ndarray, window, config: TrackConfig
) -> Detection | None:
    """The object tag in a blurred frame: tolerant detection near ``window``, then alignment.

    The tolerant detector runs on the whole frame (its contour candidates depend on the image
    around the tag) and only a detection of the object's id centred in the window counts.
    """
    x0, y0, x1, y1 = window
    found = [
        d
        for d in rescue.detect(frame)
        if d.id == config.object_tag
        and x0 <= d.corners[:, 0].mean() < x1
        and y0 <= d.corners[:, 1].mean() < y1
    ]
    if not found:
        return None
    quad = max(found, key=lambda d: perimeter(d.corners)).corners
    aligned = detector.ecc(frame, config.object_tag, quad, 3 * config.detector.ecc_iterations)
    if aligned is None:
        return None
    corners, cc = aligned
    moved = float(np.linalg.norm(corners - quad, axis=-1).max())
    if (
        cc < config.detector.ecc_min_correlation
        or moved > config.rescue_max_shift * perimeter(quad) / 4.0
    ):
        return None
    return Detection(config.object_tag, corners)


def _merge(detections: dict[int, Detection], found: list[Detection]) -> None:
    """Add ``found`` to ``detections``; of two detections with one id, keep the larger."""
    for d in found:
        if d.id not in detections or perimeter(d.corners) > perimeter(detections[d.id].corners):
            detections[d.id] = d


def track(source: str | os.PathLike, camera: Camera, config: TrackConfig) -> TrackResult:
    """Track the object tag through a video or image folder; see the module docstring."""
    from tacit.core.progress import progress

    frames = FrameSource(source, config.fps)
    detector = TagDetector(config.detector)
    rectifier = Rectifier(camera)
    ideal = rectifier.camera  # intrinsics of the rectified frames (no distortion)
    world_size = config.world_tag_size or config.tag_size
    t_obj, obj, world = [], [], []
    n_frames, shape, world_checked, world_seen = 0, (0, 0), 0, 0
    # the static world tag needs no more than ~world_frames aligned views
    world_stride = max(1, (frames.total or 0) // config.world_frames)
    object_roi = world_roi = None  # search windows (x0, y0, x1, y1) in the rectified frame
    last_seen, rescued = -1, 0
    rescue = _rescue_detector(config)
    for t, image in progress(frames, f"track {Path(source).name}", total=frames.total):
        n_frames += 1
        shape = image.shape[:2]
        if n_frames == 1 and (image.shape[1], image.shape[0]) != camera.size:
            raise InputError(
                f"frames are {image.shape[1]}x{image.shape[0]} but the camera file is for "
                f"{camera.width}x{camera.height}",
                str(source),
            )
        frame = rectifier.apply(image)
        want_world = config.world_tag is not None and (n_frames - 1) % world_stride == 0
        # the object near where it was a moment ago; the whole frame when that fails
        detections: dict[int, Detection] = {}
        recent = object_roi is not None and n_frames - 1 - last_seen <= config.search_frames
        if recent:
            _merge(detections, _detect_in(detector, frame, object_roi, config.object_tag))
        whole = config.object_tag not in detections
        if whole:
            align = {config.object_tag, config.world_tag} if want_world else {config.object_tag}
            _merge(detections, detector.detect(frame, align=align))
        if want_world and not whole and world_roi is not None:
            _merge(detections, _detect_in(detector, frame, world_roi, config.world_tag))
        elif want_world and not whole:
            _merge(detections, detector.detect(frame, align={config.world_tag}))
        if config.object_tag not in detections and rescue is not None and recent:
            d = _rescue(rescue, detector, frame, object_roi, config)
            if d is not None:
                detections[d.id] = d
                rescued += 1
        d = detections.get(config.object_tag)
        if d is not None:
            c = tag_pose_candidates(d.corners, config.tag_size, ideal)
            if c.error[0] <= config.max_reprojection_error:
                t_obj.append(t)
                obj.append(c)
                object_roi = _window(d.corners, frame.shape, config.search_margin)
                last_seen = n_frames - 1
        if want_world:
            world_checked += 1
            if config.world_tag in detections:
                corners = detections[config.world_tag].corners
                world.append(tag_pose_candidates(corners, world_size, ideal))
                world_seen += 1
                if world_roi is None:  # the camera and the world tag do not move
                    world_roi = _window(corners, frame.shape, config.search_margin)
    _check_object_seen(len(obj), n_frames, config, source)
    t_obj = np.asarray(t_obj)
    choice, flips = resolve_ambiguity(
        t_obj, obj, config.ambiguity_ratio, config.max_rotation_step, config.reseed_gap
    )
    rows = np.arange(len(obj))
    rvec = np.stack([c.rvec for c in obj])[rows, choice]
    tvec = np.stack([c.tvec for c in obj])[rows, choice]
    errors = np.stack([c.error for c in obj])[rows, choice]
    object2camera = DualQuaternion.from_matrix(_to_matrices(rvec, tvec))

    world_tag2camera, camera2world, inliers = _world_frame(world, n_frames, config, source)
    object2world = object2camera if camera2world is None else camera2world * object2camera
    traj = Trajectory(t_obj, object2world.position, object2world.quat, source=str(source))
    traj = traj.continuous()
    if config.tool_offset is not None:
        traj = traj.with_tool_offset(np.asarray(config.tool_offset))
    return TrackResult(
        trajectory=traj,
        frames=n_frames,
        object_frames=len(obj),
        world_frames=world_seen,
        world_checked=world_checked,
        world_inliers=inliers,
        world_tag2camera=world_tag2camera,
        camera2world=camera2world,
        errors=errors,
        flips=flips,
        rescued=rescued,
        frame_shape=shape,
    )


def _rescue_detector(config: TrackConfig) -> TagDetector | None:
    """Motion blur smears the bits of a moving tag: the contour-based ArUco candidates with full
    error correction still find it near where it was; the template alignment then checks it."""
    if not config.blur_rescue:
        return None
    return TagDetector(
        replace(
            config.detector,
            refine="none",
            valid_bit_threshold=0.8,
            error_correction_rate=1.0,
            pixels_per_cell=6,
        )
    )


def _check_object_seen(seen: int, n_frames: int, config: TrackConfig, source) -> None:
    """A trajectory needs the object tag in at least two frames."""
    if not seen:
        raise InputError(
            f"object tag id {config.object_tag} ({config.detector.family}) never seen in "
            f"{n_frames} frames",
            str(source),
        )
    if seen < 2:
        raise InputError(
            f"object tag id {config.object_tag} seen in only 1 of {n_frames} frames; "
            "a trajectory needs at least 2",
            str(source),
        )


def _world_frame(world: list, n_frames: int, config: TrackConfig, source):
    """``(world_tag2camera, camera2world, inliers)`` from the world tag's views; Nones and 0
    without a world tag (the trajectory then stays in the camera frame)."""
    if config.world_tag is None:
        return None, None, 0
    if not world:
        raise InputError(
            f"world tag id {config.world_tag} ({config.detector.family}) never seen in "
            f"{n_frames} frames",
            str(source),
        )
    world_tag2camera, inliers = estimate_static_pose(world, config.world_inlier_angle)
    world_tag2world = (
        DualQuaternion.from_pq(config.world_pose[:3], config.world_pose[3:])
        if config.world_pose is not None
        else DualQuaternion.identity()
    )
    return world_tag2camera, world_tag2world * world_tag2camera.inverse(), inliers
