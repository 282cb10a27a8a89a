"""A virtual camera that films a demonstration, so that tests run from pixels to features.

The scene (default world of docs/formats.md: robot base at the origin, table top z = 0):

- a textured table top, the plane z = 0;
- the world tag lying flat on the table (its frame's z up), at ``world_tag2world``;
- the object: a white card in the object's x-y plane facing +z with the object tag printed in its
  middle, so the object frame is the tag frame (docs/formats.md). Its back is plain grey.

A fixed camera looks at the workspace from in front of it (from +x, towards the robot) and from
above, 50 degrees down, so that the object tag, facing up most of the time, stays in view; a tag
that faces sideways on average (a board, a knob) is filmed from the side it faces instead
(``viewing_direction``). The distance is chosen so that the whole demonstration and the world
tag fit in the image.

Each frame: the table and the world tag (static, warped once), the object card warped with
``cv2.warpPerspective`` into its bounding box, averaged over sub-frames across the exposure
(motion blur), a slow change of lighting (gain and gradient), defocus blur, lens distortion (a
remap), sensor noise and video compression. ``level`` scales the nuisances. Everything is seeded.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.core.pose import DualQuaternion
from tacit.core.trajectory import Trajectory
from tacit.perception.camera import Camera
from tacit.perception.tags import FAMILIES, tag_object_points

VIDEO_NAME = "video.mp4"
CAMERA_NAME = "camera.json"


@dataclass(frozen=True)
class Nuisance:
    """Image degradations of one ``level``."""

    noise: float  # [grey levels of 255] sensor noise sigma
    exposure: float  # [frame periods] shutter open time (motion blur)
    lighting: float  # [fraction] amplitude of the gain and gradient changes
    defocus: float  # [px] Gaussian blur sigma
    sub_frames: int  # samples across the exposure


LEVELS = {
    "none": Nuisance(noise=0.0, exposure=0.0, lighting=0.0, defocus=0.0, sub_frames=1),
    "low": Nuisance(noise=1.5, exposure=0.25, lighting=0.10, defocus=0.4, sub_frames=3),
    "default": Nuisance(noise=3.0, exposure=0.5, lighting=0.20, defocus=0.6, sub_frames=5),
    "high": Nuisance(noise=6.0, exposure=1.0, lighting=0.35, defocus=0.9, sub_frames=7),
}
DEFAULT_DIST = (-0.06, 0.02, 0.0, 0.0, 0.0)  # mild barrel distortion of the default camera
ELEVATION = math.radians(50.0)  # camera pitch below the horizon for tags facing up
MIN_ELEVATION = math.radians(30.0)  # ... and for tags facing sideways (a board, a door)
DEFAULT_FPS = 30.0  # [Hz] a common camera rate
SUPERSAMPLE = 4  # [1] cards (tags) are drawn at this many samples per pixel and axis


@dataclass(frozen=True)
class RenderResult:
    """What a rendering wrote and what ``tacit track`` needs to read it back.

    truth: object2world poses at the frame times (video time, from 0 s); ``t_offset`` [s] is the
    input trajectory's time of frame 0. camera2world: the camera pose (1).
    """

    video: Path
    camera_file: Path
    camera: Camera
    camera2world: DualQuaternion
    world_tag2world: DualQuaternion
    object_tag_id: int
    object_tag_size: float
    world_tag_id: int
    world_tag_size: float
    family: str
    fps: float
    n_frames: int
    t_offset: float
    truth: Trajectory = field(repr=False)

    @property
    def world_pose(self) -> str:
        """``x,y,z,qx,qy,qz,qw`` of the world tag in the world, as ``--world-pose`` takes it."""
        values = np.concatenate([self.world_tag2world.position[0], self.world_tag2world.quat[0]])
        return ",".join(f"{v:.9g}" for v in values)

    def track_args(self, out: str | os.PathLike) -> list[str]:
        """Arguments of the ``tacit track`` command that recovers the trajectory into ``out``."""
        return [
            "track",
            str(self.video),
            "--camera",
            str(self.camera_file),
            "--tag-size",
            f"{self.object_tag_size:g}",
            "--object-tag",
            str(self.object_tag_id),
            "--world-tag",
            str(self.world_tag_id),
            "--world-tag-size",
            f"{self.world_tag_size:g}",
            "--world-pose",
            self.world_pose,
            "--out",
            str(out),
        ]

    def command(self, out: str | os.PathLike) -> str:
        return "tacit " + " ".join(self.track_args(out))


# ----- scene pieces ----------------------------------------------------------------------------
def _tag_patch(family: str, tag_id: int, cell_px: int, quiet_cells: int) -> np.ndarray:
    """Float image of a tag with ``quiet_cells`` of white around its 8-cell black square."""
    import cv2

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, FAMILIES[family]))
    cells = dictionary.markerSize + 2
    try:
        marker = cv2.aruco.generateImageMarker(dictionary, int(tag_id), cells * cell_px)
    except cv2.error as err:
        raise InputError(f"tag id {tag_id} does not exist in family {family}") from err
    pad = quiet_cells * cell_px
    patch = cv2.copyMakeBorder(marker, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    # printed paper is not pure black and white
    return 20.0 + patch.astype(np.float32) * ((235.0 - 20.0) / 255.0)


def _table_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """A wood-like grey texture (size, size): low-frequency blotches plus grain along x."""
    import cv2

    tex = np.full((size, size), 125.0, np.float32)
    for cells, amp in ((4, 25.0), (16, 12.0), (64, 6.0)):
        low = rng.normal(0.0, 1.0, (cells, cells)).astype(np.float32)
        tex += amp * cv2.resize(low, (size, size), interpolation=cv2.INTER_CUBIC)
    grain = rng.normal(0.0, 1.0, (size // 2, 8)).astype(np.float32)
    tex += 10.0 * cv2.resize(grain, (size, size), interpolation=cv2.INTER_CUBIC)
    return np.clip(tex, 40.0, 210.0)


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """camera2world (4, 4) for an OpenCV camera (x right, y down, z forward) at ``eye``."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


def viewing_direction(object2world_quat: np.ndarray) -> np.ndarray:
    """Unit (3,) direction the camera looks along, chosen so that it faces the object tag.

    A tag that faces up on average (its z axis within 40 deg of vertical) is filmed from in front
    of the workspace (+x, towards the robot), 50 deg down. A tag that faces sideways on
    average (writing on a board, turning a knob) is filmed from the side it faces, 30 to 50 deg
    down (its mean normal's elevation, clipped).
    """
    from scipy.spatial.transform import Rotation

    normal = Rotation.from_quat(object2world_quat).apply([0.0, 0.0, 1.0]).mean(axis=0)
    horizontal = math.hypot(normal[0], normal[1])
    elevation = math.atan2(normal[2], horizontal)
    if horizontal < 1e-6 or elevation > math.radians(50.0):
        azimuth, pitch = 0.0, ELEVATION
    else:
        azimuth = math.atan2(normal[1], normal[0])
        pitch = min(max(elevation, MIN_ELEVATION), ELEVATION)
    eye = np.array(
        [math.cos(pitch) * math.cos(azimuth), math.cos(pitch) * math.sin(azimuth), math.sin(pitch)]
    )
    return -eye


def _frame_camera(
    points: np.ndarray, camera: Camera, direction: np.ndarray, margin: float = 0.12
) -> np.ndarray:
    """camera2world (4, 4) looking along ``direction`` that keeps ``points`` (N, 3) in view."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = 0.5 * (lo + hi)

    def fits(dist: float) -> bool:
        m = _look_at(target - dist * direction, target)
        pc = (points - m[:3, 3]) @ m[:3, :3]
        if np.any(pc[:, 2] < 0.1):
            return False
        u = camera.fx * pc[:, 0] / pc[:, 2] + camera.cx
        v = camera.fy * pc[:, 1] / pc[:, 2] + camera.cy
        mu, mv = margin * camera.width, margin * camera.height
        return bool(
            np.all((u > mu) & (u < camera.width - mu) & (v > mv) & (v < camera.height - mv))
        )

    lo_d, hi_d = 0.35, 0.35
    while not fits(hi_d):
        hi_d *= 1.5
        if hi_d > 50.0:
            raise InputError("cannot frame the trajectory with the camera (is it finite?)")
    if fits(lo_d):
        return _look_at(target - lo_d * direction, target)
    for _ in range(40):
        mid = 0.5 * (lo_d + hi_d)
        lo_d, hi_d = (lo_d, mid) if fits(mid) else (mid, hi_d)
    return _look_at(target - hi_d * direction, target)


def _homography(quad_px: np.ndarray, patch_shape: tuple[int, int]) -> np.ndarray:
    """Homography from patch pixels (corners at pixel edges) to the image quad (4, 2)."""
    import cv2

    h, w = patch_shape
    src = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    return cv2.getPerspectiveTransform(src.astype(np.float32), quad_px.astype(np.float32))


def _distortion_maps(camera: Camera, pad: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Maps from distorted output pixels to the padded ideal (undistorted) render."""
    import cv2

    if not np.any(camera.dist_coeffs):
        return None
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64), np.arange(camera.height))
    pts = np.stack([u.ravel(), v.ravel()], axis=-1).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    ideal = cv2.undistortPoints(
        pts, camera.matrix, camera.dist_coeffs, None, None, camera.matrix, criteria
    )
    ideal = ideal.reshape(camera.height, camera.width, 2) + pad
    return ideal[..., 0].astype(np.float32), ideal[..., 1].astype(np.float32)


def _open_writer(out_dir: Path, fps: float, size: tuple[int, int]):
    """An mp4v ``video.mp4`` writer, or MJPG ``video.avi`` if this OpenCV cannot write mp4v:
    (writer, the partial file it writes, the final path to rename it to once complete)."""
    import cv2

    for name, fourcc in ((VIDEO_NAME, "mp4v"), ("video.avi", "MJPG")):
        path = out_dir / name
        partial = path.with_name(f".{path.stem}.partial{path.suffix}")  # keeps the container
        writer = cv2.VideoWriter(str(partial), cv2.VideoWriter_fourcc(*fourcc), fps, size)
        if writer.isOpened():
            return writer, partial, path
        writer.release()
        partial.unlink(missing_ok=True)
    raise InputError("this OpenCV build cannot write mp4v or MJPG video", str(out_dir))


# ----- rendering -------------------------------------------------------------------------------
class _Scene:
    """Static parts of the rendering, built once per video."""

    def __init__(
        self,
        camera: Camera,
        camera2world: np.ndarray,
        family: str,
        object_tag_id: int,
        object_tag_size: float,
        world_tag_id: int,
        world_tag_size: float,
        world_tag2world: np.ndarray,
        rng: np.random.Generator,
    ):
        import cv2

        self.camera = camera
        self.world2camera = np.linalg.inv(camera2world)
        # render the ideal image with a border so that barrel distortion finds pixels to fetch
        self.pad = int(0.12 * max(camera.width, camera.height)) if np.any(camera.dist) else 0
        self.size = (camera.width + 2 * self.pad, camera.height + 2 * self.pad)
        self.K = camera.matrix.copy()
        self.K[0, 2] += self.pad
        self.K[1, 2] += self.pad
        self.maps = _distortion_maps(camera, self.pad)
        self.object_patch = None  # _composite (the world tag, below) compares against it
        self._resized: dict[int, np.ndarray] = {}

        # table: a 5 m x 5 m texture around the workspace
        tex = _table_texture(rng, 2048)
        x0, y0, extent = -2.0, -2.5, 5.0
        px = extent / tex.shape[0]
        tex_to_world = np.array([[px, 0.0, x0 + 0.5 * px], [0.0, px, y0 + 0.5 * px], [0, 0, 1]])
        self.background = self._warp_plane(
            tex, np.eye(4), tex_to_world, border=cv2.BORDER_REPLICATE
        )

        # world tag flat on the table
        cell = world_tag_size / 8.0
        patch = _tag_patch(family, world_tag_id, 16, quiet_cells=2)
        half = 0.5 * world_tag_size + 2 * cell
        self._composite(self.background, patch, world_tag2world, half)

        # object card: tag with a 2-cell white quiet zone; grey back
        self.object_cell = object_tag_size / 8.0
        self.object_half = 0.5 * object_tag_size + 2 * self.object_cell
        self.object_patch = _tag_patch(family, object_tag_id, 16, quiet_cells=2)
        self.back_patch = np.full((8, 8), 110.0, np.float32)
        w, h = self.size
        self._xs = np.linspace(-0.5, 0.5, w, dtype=np.float32)[None, :]
        self._ys = np.linspace(-0.5, 0.5, h, dtype=np.float32)[:, None]

    def _warp_plane(self, image, plane2world, tex_to_plane, border):
        import cv2

        m = self.world2camera @ plane2world
        h_img = self.K @ np.column_stack([m[:3, 0], m[:3, 1], m[:3, 3]]) @ tex_to_plane
        return cv2.warpPerspective(
            image, h_img, self.size, flags=cv2.INTER_LINEAR, borderMode=border
        ).astype(np.float32)

    def _quad(self, card2world: np.ndarray, half: float) -> np.ndarray | None:
        """Image corners (4, 2) of a square card of half edge ``half`` [m], TL TR BR BL."""
        m = self.world2camera @ card2world
        corners = tag_object_points(2.0 * half) @ m[:3, :3].T + m[:3, 3]
        if np.any(corners[:, 2] < 0.05):
            return None
        uv = corners[:, :2] / corners[:, 2:] * [self.K[0, 0], self.K[1, 1]] + self.K[:2, 2]
        return uv

    def _composite(
        self,
        image: np.ndarray,
        patch: np.ndarray,
        card2world: np.ndarray,
        half: float,
        offset: tuple[int, int] = (0, 0),
    ) -> None:
        """Paint ``patch`` on the square card into ``image`` (in place), anti-aliased;
        ``image`` is the part of the frame whose top-left pixel is ``offset``."""
        import cv2

        m = self.world2camera @ card2world
        facing = float(np.dot(m[:3, 2], -m[:3, 3])) > 0.0  # card normal towards the camera
        quad = self._quad(card2world, half)
        if quad is None:
            return
        quad = quad - np.asarray(offset, dtype=float)
        if not facing:
            patch = self.back_patch
        h_img, w_img = image.shape
        x0, y0 = np.floor(quad.min(axis=0)).astype(int) - 2
        x1, y1 = np.ceil(quad.max(axis=0)).astype(int) + 2
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w_img), min(y1, h_img)
        if x1 <= x0 or y1 <= y0:
            return
        # area-sampled: drawn at SUPERSAMPLE x the resolution (the patch first resized to about
        # one patch pixel per fine pixel, a box filter), then averaged over each pixel's area
        # as a sensor integrates it; point-sampling the warp instead (one bilinear sample per
        # pixel) aliases the minified side of a slanted tag, which shifts its corners
        n = SUPERSAMPLE
        side = max(
            4, int(np.ceil(n * np.linalg.norm(quad - np.roll(quad, 1, axis=0), axis=-1).max()))
        )
        if side < patch.shape[0]:
            if patch is self.object_patch:  # resized copies of the moving card, reused
                if side not in self._resized:
                    self._resized[side] = cv2.resize(
                        patch, (side, side), interpolation=cv2.INTER_AREA
                    )
                patch = self._resized[side]
            else:
                patch = cv2.resize(patch, (side, side), interpolation=cv2.INTER_AREA)
        # fine pixel centre X = n x + (n - 1) / 2 for the pixel coordinate x of the roi
        fine = np.array([[n, 0.0, (n - 1) / 2.0], [0.0, n, (n - 1) / 2.0], [0.0, 0.0, 1.0]])
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        hom = fine @ shift @ _homography(quad, patch.shape)
        roi = (x1 - x0, y1 - y0)
        big = (n * roi[0], n * roi[1])
        color = cv2.warpPerspective(patch, hom, big, flags=cv2.INTER_LINEAR)
        alpha = cv2.warpPerspective(
            np.ones_like(patch), hom, big, flags=cv2.INTER_LINEAR, borderValue=0.0
        )
        color = cv2.resize(color * alpha, roi, interpolation=cv2.INTER_AREA)
        alpha = cv2.resize(alpha, roi, interpolation=cv2.INTER_AREA)
        view = image[y0:y1, x0:x1]
        view *= 1.0 - alpha
        view += color  # already weighted by the covered area

    def frame(self, object2world: np.ndarray) -> np.ndarray:
        """The ideal (padded, undistorted, unlit) image with the object at poses (S, 4, 4),
        averaged over the S sub-frames of the exposure."""
        image = self.background.copy()
        if len(object2world) == 1:
            self._composite(image, self.object_patch, object2world[0], self.object_half)
            return image
        # average the sub-frames only where the object can be: the union of its quads
        quads = [self._quad(pose, self.object_half) for pose in object2world]
        quads = [q for q in quads if q is not None]
        if not quads:
            return image
        pts = np.concatenate(quads)
        h, w = image.shape
        x0, y0 = np.maximum(np.floor(pts.min(axis=0)).astype(int) - 3, 0)
        x1, y1 = np.minimum(np.ceil(pts.max(axis=0)).astype(int) + 3, [w, h])
        if x1 <= x0 or y1 <= y0:
            return image
        acc = np.zeros((y1 - y0, x1 - x0), np.float32)
        for pose in object2world:
            part = self.background[y0:y1, x0:x1].copy()
            self._composite(part, self.object_patch, pose, self.object_half, offset=(x0, y0))
            acc += part
        image[y0:y1, x0:x1] = acc / len(object2world)
        return image

    def finish(
        self, ideal: np.ndarray, t: float, nuisance: Nuisance, rng: np.random.Generator, phase
    ) -> np.ndarray:
        """Lighting, defocus, distortion and noise: the uint8 BGR frame."""
        import cv2

        image = ideal
        if nuisance.lighting > 0.0:
            a = nuisance.lighting
            gain = 1.0 + 0.6 * a * math.sin(2.0 * math.pi * t / 7.0 + phase[0])
            angle = 2.0 * math.pi * t / 11.0 + phase[1]
            cx, cy = gain * a * math.cos(angle), gain * a * math.sin(angle)
            image = image * (gain + cx * self._xs + cy * self._ys)
        if nuisance.defocus > 0.0:
            image = cv2.GaussianBlur(image, (0, 0), nuisance.defocus)
        if self.maps is not None:
            image = cv2.remap(image, self.maps[0], self.maps[1], cv2.INTER_LINEAR)
        elif self.pad:
            image = image[self.pad : -self.pad, self.pad : -self.pad]
        if nuisance.noise > 0.0:
            noise = rng.standard_normal(image.shape, dtype=np.float32)
            image = image + np.float32(nuisance.noise) * noise
        gray = np.clip(image + 0.5, 0, 255).astype(np.uint8)
        return cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)


def default_world_tag2world(traj: Trajectory) -> DualQuaternion:
    """The world tag flat on the table 12 cm to the side (-y) of the demonstration."""
    p = traj.position
    position = [float(np.mean(p[:, 0])), float(np.min(p[:, 1]) - 0.12), 0.0]
    return DualQuaternion.from_pq(position, [0.0, 0.0, 0.0, 1.0])


def _check_render(traj: Trajectory, level: str, object_tag_id: int, world_tag_id: int) -> None:
    if level not in LEVELS:
        raise InputError(f"unknown noise level {level!r}: expected one of {', '.join(LEVELS)}")
    if object_tag_id == world_tag_id:
        raise InputError("the object tag and the world tag need different ids")
    if len(traj) < 2:
        raise InputError("fewer than 2 samples to render", traj.source)


def _film(scene, sub_poses: np.ndarray, out_dir: Path, fps: float, size, nuisance, rng) -> Path:
    """Write every frame of ``sub_poses`` (n_frames, sub_frames, 4, 4) and return the video's
    path; nothing half-written: the video appears only when complete."""
    from tacit.core.progress import progress

    writer, partial, video = _open_writer(out_dir, fps, size)
    phase = rng.uniform(0.0, 2.0 * math.pi, 2)
    n_frames = len(sub_poses)
    done = False
    try:
        for k in progress(range(n_frames), "render", total=n_frames):
            ideal = scene.frame(sub_poses[k])
            writer.write(scene.finish(ideal, k / fps, nuisance, rng, phase))
        done = True
    finally:
        writer.release()
        if done:
            os.replace(partial, video)
        else:
            partial.unlink(missing_ok=True)
    return video


def render_video(
    traj: Trajectory,
    out_dir: Path,
    *,
    camera: Camera | None = None,
    object_tag_id: int = 0,
    object_tag_size: float = 0.04,
    world_tag_id: int = 1,
    world_tag_size: float = 0.10,
    world_tag2world: DualQuaternion | None = None,
    seed: int = 0,
    fps: float | None = None,
    level: str = "default",
    family: str = "tag36h11",
) -> RenderResult:
    """Film ``traj`` (object2world poses) and write ``video.mp4`` and ``camera.json``.

    Parameters
    ----------
    traj : the demonstration, object2world; the object frame is the object tag's frame.
    out_dir : folder for ``video.mp4`` (``video.avi`` where mp4v is missing) and ``camera.json``.
    camera : intrinsics (default: 640x480, 60 deg horizontal FOV, mild barrel distortion).
    object_tag_size, world_tag_size : black square edges [m].
    world_tag2world : the world tag's pose on the table (default: beside the demonstration).
    fps : video rate [Hz] (default: 30, or the trajectory's median rate when lower).
    level : nuisance level, one of ``none``, ``low``, ``default``, ``high``.

    Returns
    -------
    RenderResult with the files, the camera, the tags and the ground truth at the frame times.
    """

    _check_render(traj, level, object_tag_id, world_tag_id)
    nuisance = LEVELS[level]
    rng = np.random.default_rng(seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if camera is None:
        camera = Camera(**{**Camera.from_fov(640, 480, 60.0).to_dict(), "dist": DEFAULT_DIST})
    world_tag2world = world_tag2world or default_world_tag2world(traj)
    fps = float(fps or min(DEFAULT_FPS, traj.rate))
    if not (fps > 0 and math.isfinite(fps)):
        raise InputError(f"fps: expected a positive video rate in Hz, got {fps}")

    # frame times and the poses across each frame's exposure
    n_frames = int(math.floor(traj.duration * fps + 1e-9)) + 1
    t_frames = traj.t[0] + np.arange(n_frames) / fps
    s = nuisance.sub_frames
    offsets = (np.arange(s) - (s - 1) / 2.0) / max(s - 1, 1) * nuisance.exposure / fps
    position, quat = traj.sample((t_frames[:, None] + offsets[None, :]).ravel())
    sub_poses = DualQuaternion.from_pq(position, quat).as_matrix().reshape(n_frames, s, 4, 4)
    truth_p, truth_q = traj.sample(t_frames)

    world_tag_m = world_tag2world.as_matrix()[0]
    half_w = 0.5 * world_tag_size
    world_corners = tag_object_points(2.0 * half_w) @ world_tag_m[:3, :3].T + world_tag_m[:3, 3]
    card = 0.5 * object_tag_size * 1.5
    cam0 = Camera(**{**camera.to_dict(), "dist": (0.0,) * 5})
    frame_pts = np.concatenate([traj.position + d for d in (np.zeros(3), [0, 0, card])])
    direction = viewing_direction(traj.quat)
    camera2world = _frame_camera(np.concatenate([frame_pts, world_corners]), cam0, direction)

    scene = _Scene(
        camera,
        camera2world,
        family,
        object_tag_id,
        object_tag_size,
        world_tag_id,
        world_tag_size,
        world_tag_m,
        rng,
    )
    camera_file = out_dir / CAMERA_NAME
    video = _film(scene, sub_poses, out_dir, fps, camera.size, nuisance, rng)
    camera.write(camera_file)
    truth = Trajectory(t_frames - t_frames[0], truth_p, truth_q, source=f"{traj.source} (frames)")
    return RenderResult(
        video=video,
        camera_file=camera_file,
        camera=camera,
        camera2world=DualQuaternion.from_matrix(camera2world),
        world_tag2world=world_tag2world,
        object_tag_id=object_tag_id,
        object_tag_size=object_tag_size,
        world_tag_id=world_tag_id,
        world_tag_size=world_tag_size,
        family=family,
        fps=fps,
        n_frames=n_frames,
        t_offset=float(t_frames[0]),
        truth=truth,
    )
