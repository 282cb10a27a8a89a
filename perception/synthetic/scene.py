"""Synthetic scenes in the default world: a table top at z = 0 (or a table tilted by any angle,
as a table that is not level in the robot's frame), optionally a vertical board, a leaning board
or a wall, clutter boxes on the table and outlier points, as a depth sensor would see them.

The true planes are returned in the surfaces format of docs/formats.md (id, normal to the free side,
point, two in-plane axes, extent along them, inlier count), largest first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

TABLE_X = (0.15, 0.85)  # [m] table top extent in the world
TABLE_Y = (-0.45, 0.45)  # [m]
SLAB = 0.05  # [m] depth of a surface's slab in the scene file


@dataclass(frozen=True)
class PlaneTruth:
    """A true rectangle: centre point, unit normal (free side), axes (2, 3), half sizes [m]."""

    id: str
    point: np.ndarray
    normal: np.ndarray
    axes: np.ndarray
    half: tuple[float, float]
    density: float = 20000.0  # [points / m^2] sampled by the sensor (7 mm spacing)

    @property
    def area(self) -> float:
        return 4.0 * self.half[0] * self.half[1]

    def sample(self, rng: np.random.Generator, sigma: float) -> np.ndarray:
        n = int(self.area * self.density)
        uv = rng.uniform(-1.0, 1.0, (n, 2)) * np.asarray(self.half)
        pts = self.point + uv @ self.axes
        return pts + rng.normal(0.0, sigma, (n, 1)) * self.normal

    def to_dict(self, points: int) -> dict:
        return {
            "id": self.id,
            "normal": self.normal.tolist(),
            "point": self.point.tolist(),
            "axes": self.axes.tolist(),
            "extent": [[-self.half[0], self.half[0]], [-self.half[1], self.half[1]]],
            "points": int(points),
        }


def table() -> PlaneTruth:
    cx, cy = np.mean(TABLE_X), np.mean(TABLE_Y)
    return PlaneTruth(
        "table",
        np.array([cx, cy, 0.0]),
        np.array([0.0, 0.0, 1.0]),
        np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
        ((TABLE_X[1] - TABLE_X[0]) / 2, (TABLE_Y[1] - TABLE_Y[0]) / 2),
    )


def rectangle(
    id: str, centre: np.ndarray, normal: np.ndarray, first: np.ndarray, half: tuple[float, float]
) -> PlaneTruth:
    """A true rectangle of any pose: ``normal`` to its free side, ``first`` along its first axis
    (made orthogonal to the normal), half sizes [m] along ``first`` and ``normal x first``."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.asarray(first, float) - n * (np.asarray(first, float) @ n)
    u /= np.linalg.norm(u)
    return PlaneTruth(id, np.asarray(centre, float), n, np.stack([u, np.cross(n, u)]), half)


def tilted_table(
    tilt: float, azimuth: float, centre=(0.5, 0.0, 0.1), half=(0.3, 0.3)
) -> tuple[PlaneTruth, np.ndarray]:
    """A table top tilted by ``tilt`` [rad] about the horizontal axis at ``azimuth`` [rad] (from
    world x) through ``centre``; returns the plane and the rotation (3, 3) that tilts a level
    table into it (for what stands on it)."""
    from scipy.spatial.transform import Rotation

    axis = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    rot = Rotation.from_rotvec(tilt * axis).as_matrix()
    plane = rectangle("table", np.asarray(centre, float), rot[:, 2], rot[:, 0], half)
    return plane, rot


def leaning_board(
    lean: float, azimuth: float = 0.0, centre=(0.74, 0.0, 0.34), half=(0.35, 0.28)
) -> PlaneTruth:
    """A board (an easel; a wall when ``lean`` is 90 deg) at ``lean`` [rad] from horizontal,
    facing the robot: its normal points towards the world origin's side, turned by ``azimuth``
    [rad] about z, and up when it leans. The first axis is horizontal."""
    n = np.array(
        [-math.sin(lean) * math.cos(azimuth), -math.sin(lean) * math.sin(azimuth), math.cos(lean)]
    )
    horizontal = np.cross([0.0, 0.0, 1.0], n)
    return rectangle("board", np.asarray(centre, float), n, horizontal, half)


def board(x: float = 0.75, y: tuple[float, float] = (-0.35, 0.35), z=(0.05, 0.65)) -> PlaneTruth:
    """A vertical board facing the robot (normal -x) at world x = ``x``."""
    return PlaneTruth(
        "board",
        np.array([x, np.mean(y), np.mean(z)]),
        np.array([-1.0, 0.0, 0.0]),
        np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        ((y[1] - y[0]) / 2, (z[1] - z[0]) / 2),
    )


@dataclass(frozen=True)
class Scene:
    """planes: the true surfaces; boxes: (centre, size) clutter standing on a level table, turned
    by ``box_rotation`` (3, 3) about ``box_pivot`` [m] when the table is tilted."""

    planes: list[PlaneTruth]
    boxes: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # (centre, size)
    box_rotation: np.ndarray | None = None
    box_pivot: np.ndarray | None = None
    # obstacles in the way of the task, (id, centre, size) [m], axis-aligned, seen on all faces
    blocks: list[tuple[str, np.ndarray, np.ndarray]] = field(default_factory=list)

    def obstacles(self) -> list[dict]:
        """The true obstacles as ``tacit.scene`` entries: each plane a slab (a support) under
        its rectangle, the clutter boxes and the blocks."""
        from scipy.spatial.transform import Rotation

        out = []
        for p in self.planes:
            frame = np.stack([p.axes[0], p.axes[1], p.normal], axis=1)
            if np.linalg.det(frame) < 0:
                frame[:, 1] *= -1
            centre = p.point - 0.5 * SLAB * p.normal
            quat = Rotation.from_matrix(frame).as_quat()
            out.append({"id": p.id, "shape": "box", "role": "support",
                        "size": [2 * p.half[0], 2 * p.half[1], SLAB],
                        "pose": [*map(float, centre), *map(float, quat)]})  # fmt: skip
        rot = np.eye(3) if self.box_rotation is None else np.asarray(self.box_rotation, float)
        pivot = np.zeros(3) if self.box_pivot is None else np.asarray(self.box_pivot, float)
        quat = Rotation.from_matrix(rot).as_quat()
        for i, (centre, size) in enumerate(self.boxes):
            c = rot @ (np.asarray(centre, float) - pivot) + pivot
            out.append({"id": f"clutter-{i}", "shape": "box", "size": [float(v) for v in size],
                        "pose": [*map(float, c), *map(float, quat)]})  # fmt: skip
        for ident, centre, size in self.blocks:
            out.append({"id": ident, "shape": "box", "size": [float(v) for v in size],
                        "pose": [*map(float, centre), 0.0, 0.0, 0.0, 1.0]})  # fmt: skip
        return out

    def surfaces(self, counts: list[int] | None = None) -> list[dict]:
        """True surfaces in the docs/formats.md format, largest (by area) first."""
        order = sorted(range(len(self.planes)), key=lambda i: -self.planes[i].area)
        counts = counts or [int(p.area * p.density) for p in self.planes]
        return [self.planes[i].to_dict(counts[i]) for i in order]

    def point_cloud(self, rng: np.random.Generator, sigma: float = 0.002) -> np.ndarray:
        """Points (M, 3) [m]: planes, box clutter (five faces each), 1 % outliers."""
        parts = [p.sample(rng, sigma) for p in self.planes]
        for centre, size in self.boxes:
            pts = box_points(rng, centre, size, sigma)
            if self.box_rotation is not None:
                pivot = np.zeros(3) if self.box_pivot is None else np.asarray(self.box_pivot)
                pts = (pts - pivot) @ np.asarray(self.box_rotation).T + pivot
            parts.append(pts)
        for _, centre, size in self.blocks:
            parts.append(box_points(rng, centre, size, sigma, bottom=True))
        pts = np.concatenate(parts)
        n_out = len(pts) // 100
        lo, hi = np.array([0.1, -0.5, -0.05]), np.array([0.9, 0.5, 0.7])
        outliers = rng.uniform(lo, hi, (n_out, 3))
        return np.concatenate([pts, outliers])


def box_points(rng, centre, size, sigma, density=20000.0, bottom=False) -> np.ndarray:
    """Points on the top and the four sides of a box standing on the table (and its bottom,
    for a box that does not stand on it: a shelf)."""
    c, s = np.asarray(centre, float), np.asarray(size, float)
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            if axis == 2 and sign < 0 and not bottom:
                continue  # the bottom face touches the table
            others = [a for a in range(3) if a != axis]
            n = int(density * s[others[0]] * s[others[1]]) + 1
            pts = np.tile(c, (n, 1))
            pts[:, axis] += sign * s[axis] / 2 + rng.normal(0, sigma, n)
            for a in others:
                pts[:, a] += rng.uniform(-s[a] / 2, s[a] / 2, n)
            faces.append(pts)
    return np.concatenate(faces)


def write_ply(path, points: np.ndarray) -> None:
    """Binary little-endian PLY of float32 xyz points, written atomically (Open3D reads it)."""
    from tacit.core.fileio import atomic_open

    pts = np.ascontiguousarray(points, dtype="<f4")
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(pts)}\nproperty float x\nproperty float y\nproperty float z\n"
        "end_header\n"
    )
    with atomic_open(path, "wb") as handle:
        handle.write(header.encode("ascii"))
        handle.write(pts.tobytes())
