"""The world's obstacles in the replay scene, and where each method collides."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from tacit.reconstruction.viewer.shapes import _hex, _plane_frame, _translation, pose_matrix

with warnings.catch_warnings():  # meshcat 0.3 imports pyzmq's deprecated tornado ioloop shim
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat.geometry as mg

OBSTACLE_COLOR = (0.55, 0.35, 0.30)
COLLISION_COLOR = (0.90, 0.10, 0.10)


def add_obstacles(
    vis: Any,
    obstacles: list[dict],
    collisions: Mapping[str, dict] | None = None,
    paths: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> None:
    """Draw the world's obstacles (``tacit.scene`` entries, ``metrics.json``'s ``world``) under
    ``task/obstacles/<id>``, and per method a red marker on its object path at the time of its
    deepest collision (``collisions``: method -> its ``collisions`` entry; ``paths``: method ->
    (t (N,) [s], object positions (N, 3) [m])) under ``task/collisions/<method>``."""
    for o in obstacles:
        node = vis["task"]["obstacles"][str(o["id"])]
        opacity = 0.25 if o.get("role") == "support" else 0.6
        material = mg.MeshLambertMaterial(color=_hex(OBSTACLE_COLOR), transparent=True,
                                          opacity=opacity)  # fmt: skip
        shape = o["shape"]
        if shape == "plane":
            frame = _plane_frame(np.asarray(o["normal"], float))
            matrix = np.eye(4)
            matrix[:3, :3] = frame
            matrix[:3, 3] = np.asarray(o["point"], float) - frame[:, 2] * 0.0025
            node.set_object(mg.Box([2.0, 2.0, 0.005]), material)
            node.set_transform(matrix)
            continue
        matrix = pose_matrix(o["pose"], f"obstacle {o['id']}")
        if shape == "box":
            node.set_object(mg.Box(list(o["size"])), material)
        elif shape == "sphere":
            node.set_object(mg.Sphere(float(o["radius"])), material)
        elif shape == "cylinder":  # meshcat's cylinder runs along its y axis
            matrix = matrix @ np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]])
            node.set_object(mg.Cylinder(float(o["length"]), float(o["radius"])), material)
        else:
            from scipy.spatial import ConvexHull

            points = np.asarray(o["vertices"], float)
            hull = ConvexHull(points)
            node.set_object(mg.TriangularMeshGeometry(points, hull.simplices), material)
        node.set_transform(matrix)
    for name, entry in (collisions or {}).items():
        if not entry or not entry.get("samples") or paths is None or name not in paths:
            continue
        t, xyz = paths[name]
        k = int(np.argmin(np.abs(np.asarray(t) - entry["worst"]["t"])))
        node = vis["task"]["collisions"][name]
        node.set_object(mg.Sphere(0.02), mg.MeshLambertMaterial(color=_hex(COLLISION_COLOR)))
        node.set_transform(_translation(np.asarray(xyz[k], float)))
