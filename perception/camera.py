"""Pinhole camera intrinsics with OpenCV's 5-parameter distortion, and their files.

``camera.json`` (docs/formats.md): ``fx, fy, cx, cy`` [px], ``width, height`` [px] and
``dist``, the distortion coefficients in OpenCV order ``k1 k2 p1 p2 k3``. Calibrations as labs
ship them are read too (``read_calibration``): OpenCV YAML/XML in its common spellings
(``camera_matrix``/``distortion_coefficients``, ``K``/``D``, ``cameraMatrix``/``distCoeffs``;
``!!opencv-matrix`` through ``cv::FileStorage``), ROS ``camera_info`` YAML and Kalibr camchains.
A calibration is fitted to the frames it is used on (``load_camera``): another size with the
same aspect ratio is scaled (with a note), another aspect ratio is refused, and without a stated
size a principal point outside the frames is refused. Pixel coordinates follow OpenCV:
the centre of the top-left pixel is (0, 0), x to the right, y down; the camera frame has z along
the optical axis, x right, y down.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import read_json, write_json

FIELDS = ("fx", "fy", "cx", "cy", "width", "height", "dist")
N_DIST = 5


@dataclass(frozen=True)
class Camera:
    """Intrinsics of a pinhole camera with radial-tangential distortion.

    fx, fy: focal lengths [px]; cx, cy: principal point [px]; width, height: image size [px];
    dist: (5,) distortion ``k1 k2 p1 p2 k3`` (OpenCV order, dimensionless).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    dist: tuple[float, ...] = field(default=(0.0,) * N_DIST)

    def __post_init__(self) -> None:
        dist = tuple(float(d) for d in np.asarray(self.dist, dtype=float).reshape(-1))
        if len(dist) != N_DIST:
            raise ValueError(f"dist: expected {N_DIST} coefficients (k1 k2 p1 p2 k3)")
        object.__setattr__(self, "dist", dist)
        for name in ("fx", "fy", "cx", "cy"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    # ----- constructors -------------------------------------------------------------------
    @classmethod
    def from_fov(cls, width: int = 640, height: int = 480, hfov_deg: float = 60.0) -> Camera:
        """An ideal camera (square pixels, centred, no distortion) with horizontal FOV [deg]."""
        f = 0.5 * width / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, width, height)

    @classmethod
    def from_matrix(
        cls, matrix: np.ndarray, width: int, height: int, dist: Sequence[float] = ()
    ) -> Camera:
        """From a 3x3 camera matrix and up to 5 distortion coefficients (missing ones are 0)."""
        k = np.asarray(matrix, dtype=float).reshape(3, 3)
        d = np.zeros(N_DIST)
        d[: len(dist)] = np.asarray(dist, dtype=float).reshape(-1)[:N_DIST]
        return cls(k[0, 0], k[1, 1], k[0, 2], k[1, 2], width, height, tuple(d))

    # ----- arrays for OpenCV ----------------------------------------------------------------
    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> np.ndarray:
        """(5,) distortion coefficients as OpenCV expects them."""
        return np.asarray(self.dist, dtype=float)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) [px], the order OpenCV uses."""
        return self.width, self.height

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) of points (N, 3) [m] given in the camera frame, with distortion."""
        import cv2

        pts = np.ascontiguousarray(np.asarray(points_camera, dtype=float).reshape(-1, 3))
        pixels, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), self.matrix, self.dist_coeffs)
        return pixels.reshape(-1, 2)

    def to_dict(self) -> dict:
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "width": self.width,
            "height": self.height,
            "dist": list(self.dist),
        }

    # ----- files --------------------------------------------------------------------------
    def write(self, path: str | os.PathLike) -> None:
        """Write ``camera.json`` (docs/formats.md), atomically."""
        write_json(path, self.to_dict())

    @classmethod
    def read(cls, path: str | os.PathLike) -> Camera:
        """Read any calibration file ``read_calibration`` takes; it must state its image size
        (``load_camera`` fits a calibration to the frames of a video instead)."""
        return read_calibration(path).for_frame(None)


# ----- calibration files ---------------------------------------------------------------------
MATRIX_KEYS = ("camera_matrix", "K", "k", "cameraMatrix")
DIST_KEYS = (
    "distortion_coefficients",
    "D",
    "d",
    "distCoeffs",
    "dist_coeffs",
    "distortion",
    "dist",
)
SIZE_KEYS = (("image_width", "image_height"), ("width", "height"), ("imageWidth", "imageHeight"))
SIZE_PAIRS = ("imageSize", "image_size", "resolution", "size")
RADTAN = ("plumb_bob", "radtan", "radial-tangential", "rational_polynomial", "")
FISHEYE = ("equidistant", "fisheye", "kannala_brandt", "equi")
# [1] relative: 1280x720 -> 854x480 is a scaling, 1280x720 -> 640x480 is not
ASPECT_TOLERANCE = 0.01
# [1] of the frame size: a principal point further than this from the centre (outside the
# central 80 %) belongs to other frames; real lenses stay within a few per cent of it
PRINCIPAL_MARGIN = 0.4


@dataclass(frozen=True, eq=False)
class CalibrationFile:
    """A calibration as its file states it.

    matrix: (3, 3) camera matrix K [px]; dist: (5,) ``k1 k2 p1 p2 k3``; size: (width, height)
    [px] of the images it was made with, None when the file does not say; source: the file,
    for messages. ``for_frame`` turns it into the ``Camera`` of frames of a given size.
    """

    matrix: np.ndarray
    dist: tuple[float, ...]
    size: tuple[int, int] | None
    source: str

    def for_frame(self, frame: tuple[int, int] | None, notes: list[str] | None = None) -> Camera:
        """The ``Camera`` for frames of ``frame`` = (width, height) [px] (None: the file's size).

        Another size with the same aspect ratio (within 1 %) scales the intrinsics, with a note
        (OpenCV pixel centres: ``c' = (c + 0.5) s - 0.5``; distortion acts on normalised
        coordinates and is unchanged); another aspect ratio is refused (a crop or another
        sensor mode). Without a stated size the calibration is taken as made for these frames
        unless its principal point lies outside them (or outside their central 80 %: a
        calibration at twice the resolution puts it at their corner), which is refused.
        """
        k, where = self.matrix, self.source
        if frame is None:
            if self.size is None:
                raise InputError(
                    "the calibration does not state its image size (image_width and "
                    "image_height, or resolution)",
                    where,
                )
            return Camera.from_matrix(k, self.size[0], self.size[1], self.dist)
        width, height = frame
        cx, cy = k[0, 2], k[1, 2]
        if self.size is None:
            off_x, off_y = abs(cx - (width - 1) / 2) / width, abs(cy - (height - 1) / 2) / height
            if max(off_x, off_y) > PRINCIPAL_MARGIN:
                raise InputError(
                    f"the principal point ({cx:.1f}, {cy:.1f}) px lies outside the "
                    f"{width}x{height} frames (or at their edge: outside their central "
                    f"{200 * PRINCIPAL_MARGIN:.0f} %) and the calibration states no image size: "
                    "it was "
                    f"most likely made at a higher resolution (about {2 * cx + 1:.0f}x"
                    f"{2 * cy + 1:.0f}); add its image_width and image_height so that it can be "
                    f"scaled, or calibrate at {width}x{height}",
                    where,
                )
            if notes is not None:
                notes.append(
                    f"{where}: no image size in the calibration; taken as made for the "
                    f"{width}x{height} frames (principal point {cx:.1f}, {cy:.1f})"
                )
            return Camera.from_matrix(k, width, height, self.dist)
        w0, h0 = self.size
        if (w0, h0) == (width, height):
            return Camera.from_matrix(k, width, height, self.dist)
        sx, sy = width / w0, height / h0
        if abs(sx / sy - 1.0) > ASPECT_TOLERANCE:
            raise InputError(
                f"the calibration is for {w0}x{h0} images (aspect {w0 / h0:.3f}) but the frames "
                f"are {width}x{height} ({width / height:.3f}): another aspect ratio is a crop or "
                f"another sensor mode, which scaling cannot undo; calibrate at {width}x{height}",
                where,
            )
        scaled = np.array(
            [
                [k[0, 0] * sx, k[0, 1] * sx, (k[0, 2] + 0.5) * sx - 0.5],
                [0.0, k[1, 1] * sy, (k[1, 2] + 0.5) * sy - 0.5],
                [0.0, 0.0, 1.0],
            ]
        )
        if notes is not None:
            notes.append(
                f"{where}: calibrated at {w0}x{h0}, the frames are {width}x{height}: intrinsics "
                f"scaled by {sx:.4g}" + (f" x {sy:.4g}" if abs(sx - sy) > 1e-12 else "")
            )
        return Camera.from_matrix(scaled, width, height, self.dist)


def load_camera(
    path: str | os.PathLike, frame: tuple[int, int] | None = None, notes: list[str] | None = None
) -> Camera:
    """The camera of ``path`` (any ``read_calibration`` file) for frames of ``frame`` =
    (width, height) [px]; see ``CalibrationFile.for_frame``. Notes (a scaling) go to ``notes``."""
    return read_calibration(path).for_frame(frame, notes)


def read_calibration(path: str | os.PathLike) -> CalibrationFile:
    """A calibration file: ``camera.json``; OpenCV YAML/XML (``cv::FileStorage``, keys
    ``camera_matrix``/``distortion_coefficients``, ``K``/``D`` or ``cameraMatrix``/
    ``distCoeffs``, ``!!opencv-matrix`` or plain lists); a ROS ``camera_info`` YAML (the
    ``camera_calibration`` file, or a message with ``K``/``D`` or ``k``/``d``); a Kalibr
    camchain (``cam0: {intrinsics: [fu, fv, pu, pv], distortion_coeffs, resolution}``;
    ``camchain.yaml#cam1`` picks a camera of several). Bad input raises ``InputError``.
    """
    text_path = str(path)
    path, camera = Path(path), None
    if not path.exists() and "#" in path.name:
        name, _, camera = path.name.rpartition("#")
        path = path.with_name(name)
    where = str(path)
    if not path.is_file():
        raise InputError("camera file not found", text_path)
    suffix = path.suffix.lower()
    if suffix == ".xml":
        tree = _filestorage_tree(path)
    elif suffix in (".yaml", ".yml"):
        tree = _yaml_tree(path)
    else:
        tree = read_json(path)
    if not isinstance(tree, dict):
        raise InputError("expected a mapping of calibration fields", where)
    return _interpret(tree, where, camera)


def _yaml_tree(path: Path):
    """OpenCV's own YAML (``%YAML:1.0``, ``!!opencv-matrix``) through ``cv::FileStorage``;
    other YAML (ROS, Kalibr) through PyYAML."""
    from tacit.core.fileio import parse_yaml, read_text

    text = read_text(path)
    if text.lstrip().startswith("%YAML:") or "!!opencv-matrix" in text:
        return _filestorage_tree(path)
    try:
        return parse_yaml(text, str(path))
    except InputError as err:
        try:
            return _filestorage_tree(path)
        except InputError:
            raise err from None


def _filestorage_tree(path: Path):
    """The whole file as dicts, lists, numbers and arrays (``!!opencv-matrix`` -> ndarray)."""
    import cv2

    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        opened = fs.isOpened()
    except (cv2.error, SystemError) as err:  # OpenCV's parse error, raised through its binding
        reason = " ".join(str(err.__cause__ or err).split())[-200:]
        raise InputError(f"not a readable OpenCV calibration file ({reason})", str(path)) from err
    if not opened:
        raise InputError("not a readable OpenCV calibration file", str(path))
    try:
        return _filestorage_node(fs.root())
    finally:
        fs.release()


def _filestorage_node(node):
    if node.isMap():
        keys = node.keys()
        if {"rows", "cols", "data"} <= set(keys):
            return node.mat()
        return {k: _filestorage_node(node.getNode(k)) for k in keys}
    if node.isSeq():
        return [_filestorage_node(node.at(i)) for i in range(node.size())]
    if node.isInt():
        return int(node.real())
    if node.isReal():
        return node.real()
    if node.isString():
        return node.string()
    return None


def _interpret(data: dict, where: str, camera: str | None) -> CalibrationFile:
    cams = sorted(k for k, v in data.items() if isinstance(v, dict) and "intrinsics" in v)
    if cams or camera is not None:
        if camera is not None:
            if camera not in cams:
                raise InputError(
                    f"no camera {camera!r} in the camchain (it has {', '.join(cams) or 'none'})",
                    where,
                )
        elif len(cams) > 1:
            raise InputError(
                f"a camchain of {len(cams)} cameras ({', '.join(cams)}): choose one as "
                f"{Path(where).name}#{cams[0]}",
                where,
            )
        name = camera or cams[0]
        return _kalibr(data[name], f"{where}: {name}")
    if "intrinsics" in data and ("distortion_coeffs" in data or "camera_model" in data):
        return _kalibr(data, where)
    if any(k in data for k in ("fx", "fy", "cx", "cy")):
        cam = _from_json(data, where)
        return CalibrationFile(cam.matrix, cam.dist, cam.size, where)
    return _opencv(data, where)


def _first(data: dict, keys: tuple[str, ...]):
    for key in keys:
        if key in data and data[key] is not None:
            return key, data[key]
    return None, None


def _opencv(data: dict, where: str) -> CalibrationFile:
    """OpenCV and ROS spellings (``MATRIX_KEYS``, ``DIST_KEYS``, ``SIZE_KEYS``)."""
    key, value = _first(data, MATRIX_KEYS)
    if key is None:
        raise InputError(
            "missing the camera matrix: expected camera_matrix, K or cameraMatrix (OpenCV, ROS), "
            "fx, fy, cx, cy (camera.json) or a Kalibr camchain",
            where,
        )
    matrix = _matrix(value, where, key)
    if matrix.size != 9:
        raise InputError(f"field '{key}': expected 9 numbers (3x3), got {matrix.size}", where)
    model = str(data.get("distortion_model") or "").strip().lower()
    if model in FISHEYE:
        raise InputError(
            f"distortion_model {model}: the fisheye (equidistant) model is not supported; "
            "calibrate with the pinhole radial-tangential model (plumb_bob)",
            where,
        )
    if model not in RADTAN:
        raise InputError(
            f"distortion_model {model!r}: expected plumb_bob (radial-tangential)", where
        )
    dist_key, dist_value = _first(data, DIST_KEYS)
    if dist_key is None:
        raise InputError(
            "missing the distortion coefficients: expected distortion_coefficients, D or "
            "distCoeffs (k1 k2 p1 p2 [k3]; zeros for none)",
            where,
        )
    dist = _dist(_matrix(dist_value, where, dist_key), where, dist_key)
    return CalibrationFile(matrix.reshape(3, 3), dist, _size(data, where), where)


def _matrix(value, where: str, name: str) -> np.ndarray:
    """A matrix as a list, nested lists, ``{rows, cols, data}`` (ROS) or an array."""
    if isinstance(value, dict):
        value = value.get("data")
    try:
        out = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise InputError(f"field '{name}': expected a matrix of numbers", where) from err
    if not np.all(np.isfinite(out)):
        raise InputError(f"field '{name}': expected finite numbers", where)
    return out


def _size(data: dict, where: str) -> tuple[int, int] | None:
    for wk, hk in SIZE_KEYS:
        if wk in data and hk in data:
            return int(_number(data, wk, where, True)), int(_number(data, hk, where, True))
    key, value = _first(data, SIZE_PAIRS)
    if key is not None:
        return _pair(value, where, key)
    return None


def _pair(value, where: str, name: str) -> tuple[int, int]:
    try:
        w, h = (float(v) for v in np.asarray(value, dtype=float).reshape(-1))
    except (TypeError, ValueError) as err:
        raise InputError(f"field '{name}': expected [width, height] in pixels", where) from err
    if not (w > 0 and h > 0 and w == int(w) and h == int(h)):
        raise InputError(f"field '{name}': expected positive whole numbers of pixels", where)
    return int(w), int(h)


def _kalibr(cam: dict, where: str) -> CalibrationFile:
    """One camera of a Kalibr camchain: pinhole, ``intrinsics: [fu, fv, pu, pv]``,
    ``distortion_model: radtan`` with ``distortion_coeffs: [k1, k2, r1, r2]`` (OpenCV's
    k1 k2 p1 p2), ``resolution: [width, height]``."""
    model = str(cam.get("camera_model", "pinhole")).strip().lower()
    if model != "pinhole":
        raise InputError(f"camera_model {model}: only Kalibr's pinhole model is supported", where)
    distortion = str(cam.get("distortion_model", "radtan")).strip().lower()
    if distortion in FISHEYE:
        raise InputError(
            f"distortion_model {distortion}: Kalibr's equidistant (fisheye) model is not "
            "supported; calibrate with pinhole-radtan",
            where,
        )
    if distortion not in ("radtan", "none"):
        raise InputError(f"distortion_model {distortion!r}: expected radtan", where)
    intrinsics = _matrix(cam.get("intrinsics"), where, "intrinsics")
    if intrinsics.size != 4 or np.any(intrinsics[:2] <= 0):
        raise InputError("field 'intrinsics': expected [fu, fv, pu, pv] with fu, fv > 0", where)
    fu, fv, pu, pv = intrinsics
    coeffs = cam.get("distortion_coeffs", [0.0, 0.0, 0.0, 0.0])
    dist = _dist(_matrix(coeffs, where, "distortion_coeffs"), where, "distortion_coeffs")
    size = _pair(cam["resolution"], where, "resolution") if "resolution" in cam else None
    matrix = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    return CalibrationFile(matrix, dist, size, where)


def _number(data: dict, name: str, where: str, integer: bool = False) -> float:
    if name not in data:
        raise InputError(f"missing field '{name}' (camera.json needs {', '.join(FIELDS)})", where)
    value = data[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"field '{name}': expected a number, got {value!r}", where)
    if integer and (value != int(value) or value <= 0):
        raise InputError(f"field '{name}': expected a positive whole number of pixels", where)
    return value


def _dist(values, where: str, name: str = "dist") -> tuple[float, ...]:
    try:
        d = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise InputError(f"field '{name}': expected a list of numbers", where) from err
    if len(d) < 4 or not np.all(np.isfinite(d)):
        raise InputError(
            f"field '{name}': expected 4 or 5 finite numbers (k1 k2 p1 p2 [k3]), got {len(d)}",
            where,
        )
    if len(d) > N_DIST and np.any(d[N_DIST:] != 0.0):
        raise InputError(
            f"field '{name}': {len(d)} coefficients; only the 5-parameter model "
            "(k1 k2 p1 p2 k3) is supported",
            where,
        )
    out = np.zeros(N_DIST)
    out[: min(len(d), N_DIST)] = d[:N_DIST]
    return tuple(out)


def _from_json(data, where: str) -> Camera:
    if not isinstance(data, dict):
        raise InputError("expected a JSON object with fx, fy, cx, cy, width, height, dist", where)
    fx, fy, cx, cy = (_number(data, n, where) for n in ("fx", "fy", "cx", "cy"))
    width, height = (_number(data, n, where, integer=True) for n in ("width", "height"))
    if fx <= 0 or fy <= 0:
        raise InputError(
            f"fields 'fx', 'fy': expected positive focal lengths, got {fx}, {fy}", where
        )
    if "dist" not in data:
        raise InputError("missing field 'dist' (k1 k2 p1 p2 k3; use [0,0,0,0,0] for none)", where)
    return Camera(fx, fy, cx, cy, int(width), int(height), _dist(data["dist"], where))


@dataclass(frozen=True)
class Calibration:
    """Result of ``calibrate``: the camera, the RMS reprojection error [px], the views used."""

    camera: Camera
    rms: float
    used: tuple[str, ...]
    rejected: tuple[str, ...]


def calibrate(
    images: Sequence[str | os.PathLike],
    pattern: tuple[int, int],
    square: float,
    fix_k3: bool = True,
) -> Calibration:
    """Intrinsics from photos of a chessboard (``cv2.calibrateCamera``).

    pattern: inner corners (columns, rows), e.g. (9, 6); square: the squares' edge [m] (sets
    only the scale of the board poses, not the intrinsics). k3 is fixed at 0 unless ``fix_k3``
    is False (wide-angle lenses); a board must be found in at least 3 images.
    """
    import cv2

    cols, rows = pattern
    if cols < 2 or rows < 2:
        raise InputError(f"--pattern: expected at least 2x2 inner corners, got {cols}x{rows}")
    if not square > 0:
        raise InputError(f"--square: expected a positive edge in metres, got {square}")
    board = np.zeros((rows * cols, 3), np.float32)
    board[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    obj, img, used, rejected, size = [], [], [], [], None
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    for path in images:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if gray is None:
            raise InputError("cannot read this file as an image", str(path))
        if size is None:
            size = gray.shape[::-1]
        elif gray.shape[::-1] != size:
            raise InputError(
                f"image is {gray.shape[1]}x{gray.shape[0]}, the first was {size[0]}x{size[1]}",
                str(path),
            )
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        found, corners = cv2.findChessboardCorners(gray, (cols, rows), flags=flags)
        if not found:
            rejected.append(str(path))
            continue
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria)
        obj.append(board)
        img.append(corners)
        used.append(str(path))
    if len(used) < 3:
        raise InputError(
            f"a {cols}x{rows} chessboard was found in {len(used)} of {len(used) + len(rejected)} "
            "images; calibration needs at least 3"
        )
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, k, dist, _, _ = cv2.calibrateCamera(obj, img, size, None, None, flags=flags)
    camera = Camera.from_matrix(k, size[0], size[1], np.asarray(dist).reshape(-1)[:N_DIST])
    return Calibration(camera, float(rms), tuple(used), tuple(rejected))
