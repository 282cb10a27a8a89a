"""A point cloud as obstacles: support surfaces as slabs, the rest as oriented boxes.

The support surfaces are those ``perception.surfaces`` extracts (each becomes a slab under its
plane within its extent, ``perception.world.slab``). The points that lie on none
of them (farther than ``surface_distance`` from every plane inside its extent) are clustered by
Open3D's DBSCAN; every cluster of at least ``min_points`` becomes the smallest oriented box that
holds it (Open3D's minimal oriented bounding box), grown by ``inflate`` on every side for the
sensor's noise. A cluster within ``object_radius`` of the demonstration's first position is
the carried object standing at its start, not an obstacle; so is a cluster whose box the
demonstrated path passes through (the object's own points seen elsewhere along it).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from tacit.perception.world import Obstacle, slab


@dataclass(frozen=True)
class ObstacleConfig:
    surface_distance: float = 0.015  # [m] a point nearer a surface plane (inside it) is on it
    cluster_eps: float = 0.025  # [m] DBSCAN neighbourhood
    min_points: int = 30  # [1] smaller clusters are noise (the outliers of a depth sensor)
    inflate: float = 0.005  # [m] each box grown by this on every side
    object_radius: float = 0.10  # [m] clusters this near the demo's start are the object
    voxel: float = 0.01  # [m] the cloud is downsampled to this before clustering


def cloud_obstacles(
    points: np.ndarray,
    surfaces: list,
    demo: np.ndarray | None = None,
    config: ObstacleConfig | None = None,
    prefix: str = "cluster",
) -> list[Obstacle]:
    """Obstacles (N, 3) world points with their extracted ``surfaces`` (``Surface`` objects or
    dicts): one slab per surface, then one box per off-surface cluster, largest first.
    ``demo``: the demonstrated positions (M, 3) [m], whose start marks the carried object."""
    import open3d as o3d

    from tacit.perception.surfaces import Surface

    config = config or ObstacleConfig()
    surfaces = [s if isinstance(s, Surface) else Surface.from_dict(dict(s)) for s in surfaces]
    out = [slab(s) for s in surfaces]
    pts = np.asarray(points, float)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    off = np.ones(len(pts), bool)
    for s in surfaces:
        near = np.abs(s.signed_distance(pts)) < config.surface_distance
        off &= ~(near & s.contains(pts, margin=config.surface_distance))
        off &= ~(s.contains(pts) & (s.signed_distance(pts) < 0))  # behind a support: inside it
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[off]))
    if config.voxel > 0:
        cloud = cloud.voxel_down_sample(config.voxel)
    rest = np.asarray(cloud.points)
    if len(rest) < config.min_points:
        return out
    labels = np.asarray(cloud.cluster_dbscan(config.cluster_eps, min_points=5))
    boxes = []
    for label in range(int(labels.max()) + 1 if len(labels) else 0):
        members = rest[labels == label]
        if len(members) < config.min_points / max(1.0, config.voxel / 0.005):
            continue
        box = _oriented_box(members, config.inflate)
        if box is None or _is_object(box, members, demo, config):
            continue
        boxes.append(box)
    boxes.sort(key=lambda b: -float(np.prod(b[1])))
    for i, (pose, size) in enumerate(boxes):
        out.append(Obstacle(f"{prefix}-{i}", "box", pose=pose, size=size, source="cloud"))
    return out


def _oriented_box(members: np.ndarray, inflate: float) -> tuple[np.ndarray, np.ndarray] | None:
    import open3d as o3d

    vec = o3d.utility.Vector3dVector(members)
    try:
        obb = o3d.geometry.OrientedBoundingBox.create_from_points(vec, robust=True)
    except RuntimeError:  # flat or too few points: Qhull refuses
        return None
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(obb.R)
    if np.linalg.det(pose[:3, :3]) < 0:
        pose[:3, 2] *= -1
    pose[:3, 3] = np.asarray(obb.center)
    size = np.maximum(np.asarray(obb.extent, float), 1e-3) + 2 * inflate
    return pose, size


def _is_object(box, members: np.ndarray, demo: np.ndarray | None, config: ObstacleConfig) -> bool:
    if demo is None or len(demo) == 0:
        return False
    demo = np.asarray(demo, float)
    if np.linalg.norm(members - demo[0], axis=1).min() < config.object_radius:
        return True
    pose, size = box
    local = (demo - pose[:3, 3]) @ pose[:3, :3]
    return bool(np.any(np.all(np.abs(local) <= 0.5 * size, axis=1)))


def scene_obstacles(
    path: str | os.PathLike, demo: np.ndarray | None = None, config: ObstacleConfig | None = None
) -> tuple[list[Obstacle], list]:
    """Obstacles and surfaces of one ``--scene`` file: a ``tacit.scene`` file (its primitives,
    no surfaces), a surfaces / features JSON (each surface's slab) or a point cloud (slabs and
    clusters). ``demo``: the demonstrated positions, as ``perception.surfaces.load_scene``."""
    from pathlib import Path

    from tacit.perception.surfaces import SurfaceConfig, extract_surfaces, load_scene, read_cloud
    from tacit.perception.world import is_scene_file, read_scene_file

    path = Path(path)
    if is_scene_file(path):
        return read_scene_file(path), []
    if path.suffix.lower() == ".json":
        surfaces = load_scene(path, demo=demo)
        return [slab(s) for s in surfaces], surfaces
    points, viewpoint = read_cloud(path)
    surface_config = SurfaceConfig() if viewpoint is None else SurfaceConfig(viewpoint=viewpoint)
    surfaces = extract_surfaces(points, surface_config, demo)
    return cloud_obstacles(points, surfaces, demo, config), surfaces
