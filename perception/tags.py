"""AprilTag detection (OpenCV ArUco) and tag poses from both planar (IPPE) solutions.

Tag frame (docs/formats.md, OpenCV's ArUco convention): origin at the centre of the black
square, x to the right and y up as the tag image is printed, z out of the face; ``size`` is the
black square's edge [m]. The detector returns the corners in the order top-left, top-right,
bottom-right, bottom-left of the printed tag, which is the order ``SOLVEPNP_IPPE_SQUARE`` wants
for the object points ``(-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2)``.

A planar square seen by a camera has two poses that explain its corners almost equally well
(the tag tilted towards or away from the camera). ``tag_pose_candidates`` returns both IPPE
solutions with their reprojection errors, best first; the tracker picks between them over time.

The defaults are the settings that locate the corners best and find every tag without false
detections (docs/guide/perception.md gives the figures, ``benchmarks/tracking.py`` measures
them): the AprilTag corner refinement (the upstream AprilTag quad fit) locates the corners of
rendered tags more closely than ``SUBPIX``/``CONTOUR``, and the decoding parameters below find
every tag of the real test photos (real data ``apriltag/``, ``tests/test_tags_real.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tacit.core.errors import InputError
from tacit.perception.camera import Camera

# family name -> cv2.aruco dictionary constant name
FAMILIES = {
    "tag36h11": "DICT_APRILTAG_36h11",
    "tag36h10": "DICT_APRILTAG_36h10",
    "tag25h9": "DICT_APRILTAG_25h9",
    "tag16h5": "DICT_APRILTAG_16h5",
}


def family_size(family: str) -> int:
    """How many tag ids a family has (tag36h11: 587)."""
    import cv2

    return int(
        cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, FAMILIES[family])).bytesList.shape[0]
    )


REFINEMENTS = {
    "ecc": "CORNER_REFINE_APRILTAG",  # then whole-tag template alignment (TagDetector.align)
    "apriltag": "CORNER_REFINE_APRILTAG",
    "subpix": "CORNER_REFINE_SUBPIX",
    "contour": "CORNER_REFINE_CONTOUR",
    "none": "CORNER_REFINE_NONE",
}
APRILTAG_PIXEL_OFFSET = 0.5  # [px] AprilTag corner coordinates minus OpenCV's
BLUR_GRID = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5)  # [px] image blur sigmas tried per tag id
BLUR_DEFAULT = 0.5  # [px] blur assumed before a tag's estimate exists (a sharp camera)


@dataclass(frozen=True)
class DetectorConfig:
    """Tag detector settings; the defaults are tuned on real photos (module docstring)."""

    family: str = "tag36h11"
    refine: str = "ecc"  # corner refinement, one of REFINEMENTS
    ecc_iterations: int = 10  # template alignment iterations (refine = "ecc")
    ecc_min_correlation: float = 0.75  # below it the alignment is rejected (quad fit kept)
    ecc_max_shift: float = 1.5  # [px] an alignment moving a corner further is rejected
    valid_bit_threshold: float = 0.66  # [fraction of a cell] bit decision margin (OpenCV 5)
    error_correction_rate: float = 0.6  # fraction of the family's correctable bits used
    pixels_per_cell: int = 6  # [px] resolution of the bit sampling grid
    ignored_margin_per_cell: float = 0.13  # [fraction of a cell] ignored at the cell border
    quad_decimate: float = 0.0  # AprilTag quad detection on a decimated image (0 = off)
    # [px] sigma of the image's blur beyond the pixel area (optics, defocus, resampling), which
    # the alignment template is given; None: estimated per tag id from its first detections
    blur: float | None = None
    blur_frames: int = 5  # detections per tag id that the blur estimate uses

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise InputError(
                f"unknown tag family {self.family!r}: expected one of {', '.join(FAMILIES)}"
            )
        if self.refine not in REFINEMENTS:
            raise InputError(
                f"unknown corner refinement {self.refine!r}: expected one of "
                f"{', '.join(REFINEMENTS)}"
            )


@dataclass(frozen=True)
class Detection:
    """One detected tag: ``id`` and its corners (4, 2) [px] TL, TR, BR, BL as printed."""

    id: int
    corners: np.ndarray


@dataclass(frozen=True)
class PoseCandidates:
    """Both IPPE solutions for one tag, best (lowest reprojection error) first.

    tag2camera: 2 poses as rotation vectors ``rvec`` (2, 3) [rad] and translations ``tvec``
    (2, 3) [m]; ``error`` (2,) the RMS reprojection error of each [px].
    """

    rvec: np.ndarray
    tvec: np.ndarray
    error: np.ndarray

    @property
    def quat(self) -> np.ndarray:
        """(2, 4) tag2camera rotations, scalar last."""
        from scipy.spatial.transform import Rotation

        return Rotation.from_rotvec(self.rvec).as_quat()


def tag_object_points(size: float) -> np.ndarray:
    """(4, 3) corners [m] in the tag frame, in detection order TL, TR, BR, BL."""
    h = 0.5 * float(size)
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


class TagDetector:
    """``cv2.aruco.ArucoDetector`` with the settings of a ``DetectorConfig``."""

    def __init__(self, config: DetectorConfig = DetectorConfig()):
        import cv2

        self.config = config
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = getattr(cv2.aruco, REFINEMENTS[config.refine])
        params.validBitIdThreshold = config.valid_bit_threshold
        params.errorCorrectionRate = config.error_correction_rate
        params.perspectiveRemovePixelPerCell = config.pixels_per_cell
        params.perspectiveRemoveIgnoredMarginPerCell = config.ignored_margin_per_cell
        params.aprilTagQuadDecimate = config.quad_decimate
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, FAMILIES[config.family]))
        self._dictionary = dictionary
        self._templates: dict[tuple[int, int], np.ndarray] = {}
        self._blur_votes: dict[int, list[np.ndarray]] = {}  # tag id -> cc per BLUR_GRID sigma
        self._detector = cv2.aruco.ArucoDetector(dictionary, params)

    def detect(self, image: np.ndarray, align: set[int] | None = None) -> list[Detection]:
        """Tags in a grayscale (H, W) or BGR (H, W, 3) uint8 image.

        With ``refine = "ecc"``, the tags in ``align`` (default: all) are template-aligned.
        """
        import cv2

        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self._detector.detectMarkers(image)
        if ids is None:
            return []
        # the AprilTag quad fit puts pixel centres at +0.5 (upstream convention); OpenCV at 0
        shift = APRILTAG_PIXEL_OFFSET if self.config.refine in ("apriltag", "ecc") else 0.0
        found = [
            Detection(int(i), np.asarray(c, dtype=float).reshape(4, 2) - shift)
            for c, i in zip(corners, ids.reshape(-1), strict=True)
        ]
        if self.config.refine == "ecc":
            found = [
                Detection(d.id, self.align(image, d)) if align is None or d.id in align else d
                for d in found
            ]
        return found

    def _template(self, tag_id: int, cell_px: int) -> np.ndarray:
        """The tag with one cell of white around it, ``cell_px`` pixels per cell, float32."""
        import cv2

        key = (tag_id, cell_px)
        if key not in self._templates:
            cells = self._dictionary.markerSize + 2
            fine = 16
            marker = cv2.aruco.generateImageMarker(self._dictionary, tag_id, cells * fine)
            marker = cv2.copyMakeBorder(
                marker, fine, fine, fine, fine, cv2.BORDER_CONSTANT, value=255
            )
            side = (cells + 2) * cell_px
            self._templates[key] = cv2.resize(
                marker.astype(np.float32), (side, side), interpolation=cv2.INTER_AREA
            )
        return self._templates[key]

    def blur(self, tag_id: int) -> float:
        """The image blur sigma [px] the template of ``tag_id`` is given: the configured one, or
        the estimate (the sigma of ``BLUR_GRID`` whose alignments correlated best over the tag's
        first ``blur_frames`` detections, refined by a parabola through its neighbours)."""
        if self.config.blur is not None:
            return self.config.blur
        votes = self._blur_votes.get(tag_id)
        if not votes:
            return BLUR_DEFAULT
        score = np.sum(votes, axis=0)
        k = int(np.argmax(score))
        if 0 < k < len(BLUR_GRID) - 1:
            left, mid, right = score[k - 1 : k + 2]
            curvature = left - 2.0 * mid + right
            if curvature < 0.0:
                step = BLUR_GRID[1] - BLUR_GRID[0]
                return float(BLUR_GRID[k] + 0.5 * step * (left - right) / curvature)
        return float(BLUR_GRID[k])

    def align(self, image: np.ndarray, detection: Detection) -> np.ndarray:
        """Corners (4, 2) [px] refined by aligning the whole tag image to the frame.

        ``cv2.findTransformECC`` (homography, correlation coefficient: insensitive to lighting
        gain and offset) starts from the quad fit; it uses every pixel of the tag, not only its
        edges, and locates the corners of small rendered tags more closely than it. A poor
        alignment (low correlation, or corners moved further than ``ecc_max_shift``) keeps the
        quad fit's corners. While the blur of a tag id is being estimated, each of its
        alignments is tried at every sigma of ``BLUR_GRID`` and the best one is kept.
        """
        cfg = self.config
        votes = self._blur_votes.setdefault(detection.id, [])
        if cfg.blur is None and len(votes) < cfg.blur_frames:
            tries = [
                self.ecc(image, detection.id, detection.corners, cfg.ecc_iterations, blur=b)
                for b in BLUR_GRID
            ]
            if all(t is not None for t in tries):
                votes.append(np.array([t[1] for t in tries]))
            found = max((t for t in tries if t is not None), key=lambda t: t[1], default=None)
        else:
            found = self.ecc(image, detection.id, detection.corners, cfg.ecc_iterations)
        if found is None:
            return detection.corners
        refined, cc = found
        moved = float(np.linalg.norm(refined - detection.corners, axis=-1).max())
        if cc < cfg.ecc_min_correlation or moved > cfg.ecc_max_shift:
            return detection.corners
        return refined

    def ecc(
        self,
        image: np.ndarray,
        tag_id: int,
        corners: np.ndarray,
        iterations: int,
        smooth: int = 1,
        blur: float | None = None,
    ) -> tuple[np.ndarray, float] | None:
        """Template alignment from ``corners`` (4, 2): (corners, correlation) or None.

        The template is blurred as the frame is, seen from the template: ECC compares the
        frame resampled into template coordinates (bilinear, variance 1/6 px^2 per axis) whose
        pixels integrate over their area (1/12 px^2) and carry the image's own blur (``blur``
        [px], default :meth:`blur`), all mapped through the local Jacobian of the homography
        (foreshortening makes it anisotropic). A sharp template fitted to a blurred tag of a
        few pixels per cell finds it too small: blur thins the one-cell black border, so its
        outer edge moves inwards, and a tag that looks too small looks too far away.
        """
        import cv2

        cells = self._dictionary.markerSize + 2
        edges = np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=-1)
        side = float(edges.mean())
        # template pixels no larger than image pixels, so that only blur has to be added
        cell_px = max(4, int(np.ceil(edges.max() / cells)))
        template = self._template(tag_id, cell_px)
        a, b = cell_px - 0.5, (cells + 1) * cell_px - 0.5  # black square corners in the template
        tpl_corners = np.array([[a, a], [b, a], [b, b], [a, b]], np.float32)
        h, w = image.shape[:2]
        margin = 0.5 * side
        x0, y0 = np.maximum(np.floor(corners.min(axis=0) - margin).astype(int), 0)
        x1, y1 = np.minimum(np.ceil(corners.max(axis=0) + margin).astype(int), [w, h])
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        roi = image[y0:y1, x0:x1].astype(np.float32)
        start = cv2.getPerspectiveTransform(tpl_corners, (corners - [x0, y0]).astype(np.float32))
        sigma = self.blur(tag_id) if blur is None else blur
        template = _blurred_template(template, start, sigma)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, iterations, 1e-4)
        try:
            cc, warp = cv2.findTransformECC(
                template,
                roi,
                start.astype(np.float32),
                cv2.MOTION_HOMOGRAPHY,
                criteria,
                None,
                smooth,
            )
        except cv2.error:  # did not converge
            return None
        refined = cv2.perspectiveTransform(
            tpl_corners.reshape(-1, 1, 2).astype(np.float64), warp.astype(np.float64)
        ).reshape(4, 2) + [x0, y0]
        if not np.all(np.isfinite(refined)):
            return None
        return refined, float(cc)

    def find(self, image: np.ndarray, tag_id: int) -> Detection | None:
        """The tag ``tag_id`` (the largest one if it appears twice), or None."""
        found = [d for d in self.detect(image, align={tag_id}) if d.id == tag_id]
        if not found:
            return None
        return max(found, key=lambda d: perimeter(d.corners))


def _blurred_template(template: np.ndarray, tpl2image: np.ndarray, sigma: float) -> np.ndarray:
    """``template`` (S, S) blurred as the frame looks once ECC resamples it into template
    coordinates: covariance ``A (sigma^2 + 1/12 + 1/6) A^T - 1/12`` [template px^2] with ``A``
    the Jacobian of image -> template at the template's centre (``tpl2image`` a homography);
    the template's own pixel area (1/12) is already in it."""
    import cv2

    c = 0.5 * (template.shape[0] - 1)

    def to_image(x: float, y: float) -> np.ndarray:
        p = tpl2image @ np.array([x, y, 1.0])
        return p[:2] / p[2]

    jac = np.column_stack(
        [
            0.5 * (to_image(c + 1, c) - to_image(c - 1, c)),
            0.5 * (to_image(c, c + 1) - to_image(c, c - 1)),
        ]
    )  # template -> image [image px / template px]
    try:
        a = np.linalg.inv(jac)
    except np.linalg.LinAlgError:
        return template
    cov = a @ a.T * (sigma**2 + 1.0 / 12.0 + 1.0 / 6.0) - np.eye(2) / 12.0
    w, v = np.linalg.eigh(cov)
    w = np.maximum(w, 1e-6)  # a template blurrier than the frame in some direction: leave it
    if w.max() < 0.01:
        return template
    r = int(np.ceil(3.0 * np.sqrt(w.max())))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    p = v @ np.diag(1.0 / w) @ v.T
    kernel = np.exp(-0.5 * (p[0, 0] * xx * xx + 2.0 * p[0, 1] * xx * yy + p[1, 1] * yy * yy))
    kernel = (kernel / kernel.sum()).astype(np.float32)
    return cv2.filter2D(template, -1, kernel, borderType=cv2.BORDER_REPLICATE)


def perimeter(corners: np.ndarray) -> float:
    return float(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=-1).sum())


def tag_pose_candidates(corners: np.ndarray, size: float, camera: Camera) -> PoseCandidates:
    """Both tag2camera poses of a square tag of edge ``size`` [m] with ``corners`` (4, 2) [px]."""
    import cv2

    obj = tag_object_points(size)
    img = np.ascontiguousarray(np.asarray(corners, dtype=float).reshape(4, 1, 2))
    n, rvecs, tvecs, errors = cv2.solvePnPGeneric(
        obj,
        img,
        camera.matrix,
        camera.dist_coeffs,
        flags=cv2.SOLVEPNP_IPPE_SQUARE,
    )
    rvec = np.asarray(rvecs, dtype=float).reshape(-1, 3)
    tvec = np.asarray(tvecs, dtype=float).reshape(-1, 3)
    err = np.asarray(errors, dtype=float).reshape(-1)
    if n == 1:  # degenerate view: both solutions coincide
        rvec, tvec, err = np.repeat(rvec, 2, 0), np.repeat(tvec, 2, 0), np.repeat(err, 2)
    order = np.argsort(err[:2], kind="stable")
    return PoseCandidates(rvec[order], tvec[order], err[order])


def project_tag_corners(tag2camera_matrix: np.ndarray, size: float, camera: Camera) -> np.ndarray:
    """Pixels (4, 2) of a tag's corners (detection order) for a tag2camera pose (4, 4)."""
    m = np.asarray(tag2camera_matrix, dtype=float).reshape(4, 4)
    pts = tag_object_points(size) @ m[:3, :3].T + m[:3, 3]
    return camera.project(pts)


class Rectifier:
    """Removes lens distortion before detection, so that tag edges are straight lines.

    The AprilTag quad fit fits straight lines to the tag's edges; on a distorted image those
    edges are curved and the fitted corners move by up to half a pixel for mild distortion.
    Detecting on the rectified image avoids that bias. The rectified camera keeps the focal
    lengths and grows the image so that no pixel of the original is lost; ``camera`` is it.
    """

    def __init__(self, camera: Camera):
        import cv2

        self.source = camera
        if not np.any(camera.dist_coeffs):
            self.camera, self._maps = camera, None
            return
        w, h = camera.width, camera.height
        edge = np.concatenate(
            [
                np.stack([np.arange(w), np.zeros(w)], -1),
                np.stack([np.arange(w), np.full(w, h - 1)], -1),
                np.stack([np.zeros(h), np.arange(h)], -1),
                np.stack([np.full(h, w - 1), np.arange(h)], -1),
            ]
        ).astype(np.float64)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        ideal = cv2.undistortPoints(
            edge.reshape(-1, 1, 2),
            camera.matrix,
            camera.dist_coeffs,
            None,
            None,
            camera.matrix,
            criteria,
        ).reshape(-1, 2)
        lo = np.floor(ideal.min(axis=0))
        hi = np.ceil(ideal.max(axis=0))
        # grow by at most half the image on each side (strong distortion: keep it bounded)
        lo = np.maximum(lo, [-0.5 * w, -0.5 * h])
        hi = np.minimum(hi, [1.5 * w, 1.5 * h])
        lo = np.minimum(lo, 0.0)
        hi = np.maximum(hi, [w - 1, h - 1])
        size = (int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1)
        self.camera = Camera(
            camera.fx, camera.fy, camera.cx - lo[0], camera.cy - lo[1], size[0], size[1]
        )
        self._maps = cv2.initUndistortRectifyMap(
            camera.matrix, camera.dist_coeffs, None, self.camera.matrix, size, cv2.CV_16SC2
        )

    def apply(self, image: np.ndarray) -> np.ndarray:
        """The rectified image (bilinear); the input itself when there is no distortion."""
        import cv2

        if self._maps is None:
            return image
        return cv2.remap(image, self._maps[0], self._maps[1], cv2.INTER_LINEAR)
