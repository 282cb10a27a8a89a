"""coal's shapes of the arm's parts and of the obstacles, and their signed distance: what the
collision judge measures and the sampling of self-collision pairs (``collision.arm``) uses."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tacit.perception.world import Obstacle
    from tacit.reconstruction.collision.arm import Part


def hull_shape(part: Part):
    """The coal shape of a part: its box, else the convex hull of its points."""
    import coal

    if part.box is not None and part.name != "object":
        return coal.Box(*part.box)
    points = coal.StdVec_Vec3s()
    points.extend([np.asarray(p, float) for p in part.hull])
    return coal.Convex.convexHull(points, False, "Qt")


def obstacle_shape(obstacle: Obstacle):
    """The coal shape and its world transform (4, 4) of an obstacle."""
    import coal

    if obstacle.shape == "plane":
        n = np.asarray(obstacle.normal, float)
        return coal.Halfspace(n, float(n @ obstacle.point)), np.eye(4)
    if obstacle.shape == "box":
        return coal.Box(*np.asarray(obstacle.size, float)), obstacle.pose
    if obstacle.shape == "sphere":
        return coal.Sphere(float(obstacle.radius)), obstacle.pose
    if obstacle.shape == "cylinder":
        return coal.Cylinder(float(obstacle.radius), float(obstacle.length)), obstacle.pose
    points = coal.StdVec_Vec3s()
    points.extend([np.asarray(p, float) for p in obstacle.vertices])
    return coal.Convex.convexHull(points, False, "Qt"), obstacle.pose


class DistanceQuery:
    """coal's signed distances [m] between shapes at world poses, one request and result
    reused (making them is most of a small query's cost), the poses' transforms made once per
    ``key`` (a sample and a part, say) when one is given."""

    def __init__(self):
        import coal

        self._coal = coal
        self._request, self._result = coal.DistanceRequest(), coal.DistanceResult()
        self._transforms: dict = {}

    def transform(self, matrix: np.ndarray, key=None):
        """coal's transform of a pose (4, 4), kept under ``key`` (None: not kept)."""
        if key is not None and key in self._transforms:
            return self._transforms[key]
        out = self._coal.Transform3s(
            np.ascontiguousarray(matrix[:3, :3]), np.ascontiguousarray(matrix[:3, 3])
        )
        if key is not None:
            self._transforms[key] = out
        return out

    def distance(self, a, pose_a: np.ndarray, b, pose_b: np.ndarray, key_a=None, key_b=None):
        """The signed distance [m] of shape ``a`` at ``pose_a`` to ``b`` at ``pose_b``."""
        self._result.clear()  # a result keeps the nearest it has seen
        return float(
            self._coal.distance(
                a, self.transform(pose_a, key_a), b, self.transform(pose_b, key_b),
                self._request, self._result,
            )
        )  # fmt: skip


def pair_distance(a, pose_a: np.ndarray, b, pose_b: np.ndarray) -> float:
    """coal's signed distance [m] between two shapes at world poses (4, 4)."""
    return DistanceQuery().distance(a, pose_a, b, pose_b)
