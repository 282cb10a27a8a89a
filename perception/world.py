"""The world the optimiser and the collision judge see: obstacles in the world frame.

An :class:`Obstacle` is one primitive (box, sphere, cylinder, plane) or a mesh, placed in the
world. Obstacles come from a ``tacit.scene`` file of primitives (:func:`read_scene_file`), from
a scene's support surfaces (each a slab under its plane within its extent, :func:`slab`) and
from a point cloud's clusters (``perception.obstacles``). ``role`` says what an obstacle is to
the task: ``"support"`` (a surface things rest on or wipe, from a surface or a plane) or
``"obstacle"`` (anything else); the contact exemptions (``reconstruction.collision.exempt``)
only ever exempt supports.

Signed distances (:meth:`Obstacle.distance`) are exact for the primitives and, for a mesh, those
of its convex hull (the decomposition both the optimiser's rows and the judge use); positive
outside, negative inside, metres.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.fileio import read_json

SCENE_FORMAT = "tacit.scene"
SHAPES = ("box", "sphere", "cylinder", "plane", "mesh")
SLAB_THICKNESS = 0.05  # [m] depth of the slab under a support surface
SLAB_MARGIN = 0.0  # [m] a slab covers the surface's extent exactly


@dataclass(frozen=True, eq=False)
class Obstacle:
    """One obstacle in the world frame.

    pose: (4, 4) obstacle2world (a box's centre, a cylinder's centre with its axis the local z);
    size: (3,) a box's full edge lengths [m]; radius, length [m] of spheres and cylinders;
    normal, point: a plane's (the free side is the normal's); vertices: (M, 3) a mesh's convex
    hull points in its own frame [m]. ``surface``: the id of the scene surface it stands for.
    """

    id: str
    shape: str
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    size: np.ndarray | None = None
    radius: float = 0.0
    length: float = 0.0
    normal: np.ndarray | None = None
    point: np.ndarray | None = None
    vertices: np.ndarray | None = None
    role: str = "obstacle"
    surface: str | None = None
    source: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The obstacle as a ``tacit.scene`` entry (meshes by their hull points)."""
        out: dict[str, Any] = {"id": self.id, "shape": self.shape, "role": self.role}
        if self.shape == "plane":
            out["normal"] = [float(v) for v in self.normal]
            out["point"] = [float(v) for v in self.point]
            return out
        out["pose"] = pose7(self.pose)
        if self.shape == "box":
            out["size"] = [float(v) for v in self.size]
        if self.shape in ("sphere", "cylinder"):
            out["radius"] = float(self.radius)
        if self.shape == "cylinder":
            out["length"] = float(self.length)
        if self.shape == "mesh":
            out["vertices"] = np.round(self.vertices, 6).tolist()
        if self.surface is not None:
            out["surface"] = self.surface
        return out

    # ----- geometry -------------------------------------------------------------------------
    def local(self, points: np.ndarray) -> np.ndarray:
        """``points`` (N, 3) [m] in the obstacle's own frame."""
        rot, trans = self.pose[:3, :3], self.pose[:3, 3]
        return (np.asarray(points, float) - trans) @ rot

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) [m] of ``points`` (N, 3) to the obstacle (negative inside)."""
        points = np.atleast_2d(np.asarray(points, float))
        if self.shape == "plane":
            return (points - self.point) @ self.normal
        x = self.local(points)
        if self.shape == "sphere":
            return np.linalg.norm(x, axis=1) - self.radius
        if self.shape == "box":
            return _box_sdf(x, 0.5 * np.asarray(self.size, float))
        if self.shape == "cylinder":
            q = np.stack(
                [np.hypot(x[:, 0], x[:, 1]) - self.radius, np.abs(x[:, 2]) - 0.5 * self.length],
                axis=1,
            )
            return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
        return _hull_sdf(x, self.hull_planes())

    def hull_planes(self) -> np.ndarray:
        """A mesh's convex hull as planes (F, 4) ``n . x + b <= 0`` inside, in its own frame."""
        from scipy.spatial import ConvexHull

        return ConvexHull(self.vertices).equations

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """A sphere (centre (3,) [m], radius [m]) holding the obstacle (a plane: infinite)."""
        centre = self.pose[:3, 3].copy()
        if self.shape == "plane":
            return np.asarray(self.point, float), np.inf
        if self.shape == "sphere":
            return centre, float(self.radius)
        if self.shape == "box":
            return centre, float(0.5 * np.linalg.norm(self.size))
        if self.shape == "cylinder":
            return centre, float(np.hypot(self.radius, 0.5 * self.length))
        local = 0.5 * (self.vertices.min(axis=0) + self.vertices.max(axis=0))
        radius = float(np.linalg.norm(self.vertices - local, axis=1).max())
        return self.pose[:3, :3] @ local + centre, radius


def _box_sdf(x: np.ndarray, half: np.ndarray) -> np.ndarray:
    q = np.abs(x) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _hull_sdf(x: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Signed distance to a convex polytope: exact inside (the nearest face), outside the
    exact distance by projection onto the faces that the point is beyond (a lower bound that is
    exact in front of a face)."""
    d = x @ planes[:, :3].T + planes[:, 3]
    return d.max(axis=1)


def pose7(matrix: np.ndarray) -> list[float]:
    quat = Rotation.from_matrix(matrix[:3, :3]).as_quat()
    return [float(v) for v in (*matrix[:3, 3], *quat)]


def pose_matrix(values: Any, where: str) -> np.ndarray:
    """A ``[x, y, z, qx, qy, qz, qw]`` pose as (4, 4); ``InputError`` naming ``where``."""
    arr = _numbers(values, 7, where)
    quat = arr[3:]
    norm = float(np.linalg.norm(quat))
    if not 0.5 <= norm <= 2.0:
        raise InputError(f"quaternion norm {norm:.3g} is not near 1", where)
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(quat / norm).as_matrix()
    out[:3, 3] = arr[:3]
    return out


def _numbers(values: Any, n: int, where: str, positive: bool = False) -> np.ndarray:
    if not isinstance(values, list | tuple) or len(values) != n:
        raise InputError(f"expected a list of {n} numbers, got {values!r}", where)
    try:
        arr = np.asarray([float(v) for v in values], float)
    except (TypeError, ValueError):
        raise InputError(f"expected numbers, got {values!r}", where) from None
    if not np.all(np.isfinite(arr)):
        raise InputError("expected finite numbers", where)
    if positive and np.any(arr <= 0):
        raise InputError(f"expected positive sizes [m], got {values!r}", where)
    return arr


def _positive(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise InputError(f"expected a positive number [m], got {value!r}", where)
    return float(value)


# ----- the scene file ----------------------------------------------------------------------
def is_scene_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a ``tacit.scene`` JSON (by its ``format`` field)."""
    path = Path(path)
    if path.suffix.lower() != ".json" or not path.is_file():
        return False
    try:
        doc = read_json(path)
    except InputError:
        return False
    return isinstance(doc, dict) and doc.get("format") == SCENE_FORMAT


def read_scene_file(path: str | os.PathLike) -> list[Obstacle]:
    """The obstacles of a ``tacit.scene`` file; bad input is an ``InputError`` naming the file
    and the JSON path (``obstacles[2].size``)."""
    path = Path(path)
    doc = read_json(path)
    if not isinstance(doc, dict) or doc.get("format") != SCENE_FORMAT:
        raise InputError(f'expected "format": "{SCENE_FORMAT}"', f"{path}: format")
    if doc.get("version", 1) != 1:
        raise InputError(f"unsupported version {doc.get('version')!r} (expected 1)", f"{path}")
    entries = doc.get("obstacles")
    if not isinstance(entries, list):
        raise InputError("expected a list of obstacles", f"{path}: obstacles")
    out, seen = [], set()
    for i, entry in enumerate(entries):
        where = f"{path}: obstacles[{i}]"
        obstacle = obstacle_from_dict(entry, where, path.parent, str(path))
        if obstacle.id in seen:
            raise InputError(f"duplicate id {obstacle.id!r}", f"{where}.id")
        seen.add(obstacle.id)
        out.append(obstacle)
    return out


def obstacle_from_dict(entry: Any, where: str, folder: Path, source: str = "") -> Obstacle:
    """One ``tacit.scene`` entry as an :class:`Obstacle` (mesh paths relative to ``folder``)."""
    if not isinstance(entry, dict):
        raise InputError(f"expected an object, got {type(entry).__name__}", where)
    ident, shape = entry.get("id"), entry.get("shape")
    if not isinstance(ident, str) or not ident:
        raise InputError(f"expected a non-empty string id, got {ident!r}", f"{where}.id")
    if shape not in SHAPES:
        raise InputError(
            f"shape must be one of {', '.join(SHAPES)}, got {shape!r}", f"{where}.shape"
        )
    role = entry.get("role", "support" if shape == "plane" else "obstacle")
    if role not in ("support", "obstacle"):
        raise InputError(f"role must be support or obstacle, got {role!r}", f"{where}.role")
    common = {"id": ident, "shape": shape, "role": role, "source": source}
    if shape == "plane":
        normal = _numbers(entry.get("normal"), 3, f"{where}.normal")
        if np.linalg.norm(normal) < 1e-9:
            raise InputError("the normal is zero", f"{where}.normal")
        point = _numbers(entry.get("point"), 3, f"{where}.point")
        return Obstacle(**common, normal=normal / np.linalg.norm(normal), point=point)
    pose = pose_matrix(entry.get("pose"), f"{where}.pose")
    if shape == "box":
        size = _numbers(entry.get("size"), 3, f"{where}.size", positive=True)
        return Obstacle(**common, pose=pose, size=size)
    if shape == "sphere":
        return Obstacle(
            **common, pose=pose, radius=_positive(entry.get("radius"), f"{where}.radius")
        )
    if shape == "cylinder":
        radius = _positive(entry.get("radius"), f"{where}.radius")
        length = _positive(entry.get("length"), f"{where}.length")
        return Obstacle(**common, pose=pose, radius=radius, length=length)
    if "vertices" in entry:  # as written by Obstacle.to_dict
        vertices = np.asarray(entry["vertices"], float).reshape(-1, 3)
    else:
        vertices = _mesh_vertices(entry.get("path"), folder, f"{where}.path")
    return Obstacle(**common, pose=pose, vertices=vertices)


def _mesh_vertices(value: Any, folder: Path, where: str) -> np.ndarray:
    """The convex hull points (M, 3) of a mesh file (STL, OBJ, PLY) relative to ``folder``."""
    if not isinstance(value, str) or not value:
        raise InputError("expected the mesh file's path", where)
    path = (folder / value).resolve()
    if not path.is_file():
        raise InputError(f"mesh file not found: {path}", where)
    import open3d as o3d

    mesh = o3d.io.read_triangle_mesh(str(path))
    points = np.asarray(mesh.vertices, float)
    if len(points) < 4:
        raise InputError(f"cannot read a mesh with at least 4 vertices from {path}", where)
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except QhullError as err:
        raise InputError(f"the mesh is flat or degenerate ({path})", where) from err
    return points[hull.vertices]


def write_scene_file(path: str | os.PathLike, obstacles: list[Obstacle]) -> None:
    """Write obstacles as a ``tacit.scene`` file (atomically)."""
    from tacit.core.fileio import write_json

    write_json(path, scene_document(obstacles))


def scene_document(obstacles: list[Obstacle]) -> dict[str, Any]:
    return {"format": SCENE_FORMAT, "version": 1, "obstacles": [o.to_dict() for o in obstacles]}


# ----- surfaces as slabs -------------------------------------------------------------------
def slab(surface: Any, thickness: float = SLAB_THICKNESS, margin: float = SLAB_MARGIN) -> Obstacle:
    """A support surface (``perception.surfaces.Surface`` or its dict) as a box under its plane:
    its extent (grown by ``margin``) in the plane, ``thickness`` deep on the side away from the
    normal, its top face in the plane."""
    from tacit.perception.surfaces import Surface

    s = surface if isinstance(surface, Surface) else Surface.from_dict(dict(surface))
    (u0, u1), (v0, v1) = s.extent
    size = np.array([u1 - u0 + 2 * margin, v1 - v0 + 2 * margin, thickness])
    centre = s.point + 0.5 * (u0 + u1) * s.axes[0] + 0.5 * (v0 + v1) * s.axes[1]
    centre = centre - 0.5 * thickness * s.normal
    pose = np.eye(4)
    pose[:3, :3] = np.stack([s.axes[0], s.axes[1], s.normal], axis=1)
    pose[:3, 3] = centre
    return Obstacle(
        s.id, "box", pose=pose, size=size, role="support", surface=s.id, source="surface"
    )


def support_plane(point: np.ndarray, normal: np.ndarray, ident: str = "base-support") -> Obstacle:
    """The plane a base stands on, as a support (the free side is ``normal``'s)."""
    normal = np.asarray(normal, float)
    return Obstacle(
        ident, "plane", normal=normal / np.linalg.norm(normal), point=np.asarray(point, float),
        role="support", source="base",
    )  # fmt: skip


@dataclass(frozen=True)
class World:
    """Every obstacle of a reconstruction (ids unique)."""

    obstacles: tuple[Obstacle, ...] = ()

    def __len__(self) -> int:
        return len(self.obstacles)

    def __iter__(self):
        return iter(self.obstacles)

    def with_obstacles(self, more: list[Obstacle]) -> World:
        ids = {o.id for o in self.obstacles}
        added = []
        for o in more:
            ident, n = o.id, 2
            while ident in ids:  # the same id from two scenes: keep both, renamed
                ident, n = f"{o.id}-{n}", n + 1
            ids.add(ident)
            added.append(o if ident == o.id else _renamed(o, ident))
        return World(self.obstacles + tuple(added))

    def to_list(self) -> list[dict[str, Any]]:
        return [o.to_dict() for o in self.obstacles]


def _renamed(o: Obstacle, ident: str) -> Obstacle:
    from dataclasses import replace

    return replace(o, id=ident)
