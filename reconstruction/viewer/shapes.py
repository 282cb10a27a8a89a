"""Shapes of the replay scene: lines, plane boxes, cones, colours as meshcat wants them."""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.core.pose import check_pose7
from tacit.features.constraints.base import Cone, PlaneDrawing
from tacit.reconstruction.methods import hex_color

if TYPE_CHECKING:
    from tacit.reconstruction.viewer.scene import ViewerConfig

with warnings.catch_warnings():  # meshcat 0.3 imports pyzmq's deprecated tornado ioloop shim
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat.geometry as mg


def _hex(rgb: tuple[float, float, float]) -> int:
    """The RGB triple in [0, 1] as meshcat's integer colour (``methods.hex_color``'s digits)."""
    return int(hex_color(rgb)[1:], 16)


def _line(points: np.ndarray, color: tuple[float, float, float]) -> mg.Line:
    geometry = mg.PointsGeometry(np.asarray(points, dtype=np.float32).T)
    return mg.Line(geometry, mg.LineBasicMaterial(color=_hex(color)))


def _plane_frame(normal: np.ndarray, axes: Any = None) -> np.ndarray:
    """(3, 3) rotation whose columns are the in-plane axes u, v and the unit normal."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    if axes is not None:
        u = np.asarray(axes[0], dtype=float)
    else:
        u = np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.cross(n, [0.0, 1.0, 0.0])
    u = u - n * (u @ n)
    u = u / np.linalg.norm(u)
    return np.column_stack([u, np.cross(n, u), n])


def _same_plane(normal: np.ndarray, point: np.ndarray, planes: list) -> bool:
    """Whether a plane (unit normal, point) is one of ``planes`` (within 5 deg and 1 cm)."""
    return any(
        abs(n @ normal) > math.cos(math.radians(5)) and abs((point - p) @ n) < 0.01
        for n, p in planes
    )


def _surface_box(
    vis: Any,
    path: str,
    frame: np.ndarray,
    center: np.ndarray,
    size: tuple,
    config: ViewerConfig,
    color: tuple[float, float, float],
    thickness: float | None = None,
) -> None:
    thickness = config.surface_thickness if thickness is None else thickness
    matrix = np.eye(4)
    matrix[:3, :3] = frame
    # the box's top face lies in the plane: the thickness goes to the side behind the normal
    matrix[:3, 3] = center - frame[:, 2] * thickness / 2
    material = mg.MeshLambertMaterial(color=_hex(color), transparent=True, opacity=0.45)
    vis[path].set_object(mg.Box([size[0], size[1], thickness]), material)
    vis[path].set_transform(matrix)


def _draw_plane(
    vis: Any,
    path: str,
    plane: PlaneDrawing,
    color: tuple[float, float, float],
    fallback: np.ndarray | None,
    config: ViewerConfig,
) -> None:
    """A plane of a drawing as a thin box: its extent, else around its points (or ``fallback``
    (M, 3), what the path does in the interval) plus a margin."""
    normal = np.asarray(plane.normal, float)
    point = np.asarray(plane.point, float)
    frame = _plane_frame(normal, plane.axes)
    if plane.extent is not None:
        (u0, u1), (v0, v1) = plane.extent
        lo, hi = np.array([u0, v0], float), np.array([u1, v1], float)
    else:
        if plane.points:
            pts = np.asarray(plane.points, float)
        elif fallback is not None and len(fallback):
            pts = fallback
        else:
            pts = point[None]
        uv = (pts - point) @ frame[:, :2]
        lo = uv.min(axis=0) - config.surface_margin
        hi = uv.max(axis=0) + config.surface_margin
    center = point + frame[:, :2] @ ((lo + hi) / 2)
    _surface_box(vis, path, frame, center, tuple(hi - lo), config, color)


def _draw_cone(node: Any, cone: Cone, apex: np.ndarray, color: tuple) -> None:
    """A translucent cone of ``cone.half_angle`` about ``cone.direction``, apex at ``apex`` (3,)
    [m], and a thin arrow along the direction. Meshcat's cylinders lie along their y axis,
    centred on the origin; a top radius of 0 makes a cone whose apex is at +y."""
    d = np.asarray(cone.direction, float)
    d = d / np.linalg.norm(d)
    frame = _plane_frame(d)  # columns u, v, d
    length = float(cone.length)
    radius = length * math.tan(min(float(cone.half_angle), math.radians(80.0)))
    opening = np.eye(4)  # y -> -d: the apex (+y) at the bottom, the cone opens along d
    opening[:3, :3] = np.column_stack([frame[:, 0], -d, np.cross(frame[:, 0], -d)])
    opening[:3, 3] = apex + d * length / 2
    material = mg.MeshLambertMaterial(color=_hex(color), transparent=True, opacity=0.35)
    node["cone"].set_object(mg.Cylinder(length, radiusTop=0.0, radiusBottom=radius), material)
    node["cone"].set_transform(opening)
    shaft = np.eye(4)  # y -> d
    shaft[:3, :3] = np.column_stack([frame[:, 0], d, np.cross(frame[:, 0], d)])
    shaft[:3, 3] = apex + d * 0.6 * length
    node["arrow"].set_object(
        mg.Cylinder(1.2 * length, radius=0.002), mg.MeshLambertMaterial(color=_hex(color))
    )
    node["arrow"].set_transform(shaft)


def _translation(xyz: np.ndarray) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = xyz
    return matrix


def pose_matrix(pose: Any, what: str = "pose") -> np.ndarray:
    """A (4, 4) homogeneous matrix from a pinocchio SE3, a (4, 4) array or 7 numbers
    ``[x, y, z, qx, qy, qz, qw]`` (scalar-last quaternion, as in ``metrics.json``; checked by
    ``core.pose.check_pose7``)."""
    if hasattr(pose, "homogeneous"):
        return np.array(pose.homogeneous, dtype=float)
    arr = np.asarray(pose, dtype=float)
    if arr.shape == (4, 4):
        return arr.copy()
    position, quat = check_pose7(arr, what)
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(quat).as_matrix()
    matrix[:3, 3] = position
    return matrix
