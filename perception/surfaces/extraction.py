"""Plane extraction: RANSAC planes, split into connected patches, one ``Surface`` each.

The method, step by step, is the package's docstring (``tacit.perception.surfaces``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tacit.core.errors import InputError
from tacit.perception.surfaces.facing import face_demo
from tacit.perception.surfaces.model import Surface, SurfaceConfig

RANSAC_BLOCK = 1_000_000  # [1] point-hypothesis distances evaluated at once


@dataclass(frozen=True)
class _Patch:
    points: np.ndarray  # (M, 3) [m] inliers of one connected patch (voxel centroids)
    count: int  # [1] original cloud points in those voxels
    area: float  # [m^2] occupied grid area


@dataclass
class Extraction:
    """What one extraction found and the figures it derived from the cloud."""

    threshold: float = 0.0  # [m] RANSAC inlier distance used (adaptive unless configured)
    noise: float | None = None  # [m] noise sigma estimated on the dominant plane, if estimated
    spacing: float = 0.0  # [m] median nearest-neighbour distance after downsampling
    surfaces: list[Surface] = field(default_factory=list)


def _as_points(cloud: Any) -> np.ndarray:
    if hasattr(cloud, "points") and not isinstance(cloud, np.ndarray):
        points = np.asarray(cloud.points, dtype=float)
    else:
        points = np.asarray(cloud, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"expected points of shape (N, 3), got {points.shape}", "cloud")
    return points[np.isfinite(points).all(axis=1)]


def _voxel_downsample(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """((M, 3) voxel centroids [m], (M,) number of original points in each voxel)."""
    if voxel <= 0 or len(points) == 0:
        return points, np.ones(len(points), dtype=np.int64)
    keys = np.floor((points - points.min(axis=0)) / voxel).astype(np.int64)
    dims = keys.max(axis=0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    centroids = np.stack(
        [np.bincount(inverse, weights=points[:, k], minlength=len(counts)) for k in range(3)],
        axis=1,
    )
    return centroids / counts[:, None], counts.astype(np.int64)


def _hypotheses(sample: np.ndarray, config: SurfaceConfig) -> tuple[np.ndarray, np.ndarray]:
    """((H, 3) unit normals, (H,) offsets) of ``config.iterations`` planes through
    ``config.ransac_n`` distinct seeded random points of ``sample`` (degenerate draws have a zero
    normal)."""
    rng = np.random.default_rng(config.seed)
    n, k = len(sample), min(config.ransac_n, len(sample))
    picks = rng.integers(0, n, (config.iterations, k))
    for _ in range(100):  # redraw the rows that pick a point twice
        ordered = np.sort(picks, axis=1)
        twice = np.flatnonzero((ordered[:, 1:] == ordered[:, :-1]).any(axis=1))
        if not len(twice):
            break
        picks[twice] = rng.integers(0, n, (len(twice), k))
    chosen = sample[picks]  # (H, k, 3)
    if k == 3:
        normals = np.cross(chosen[:, 1] - chosen[:, 0], chosen[:, 2] - chosen[:, 0])
    else:
        centred = chosen - chosen.mean(axis=1, keepdims=True)
        normals = np.linalg.svd(centred)[2][:, 2]
    norms = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, norms, out=np.zeros_like(normals), where=norms > 1e-12)
    return normals, -np.einsum("hj,hj->h", normals, chosen[:, 0])


def _best_plane(sample: np.ndarray, threshold: float, config: SurfaceConfig):
    """(unit normal (3,), offset) of the RANSAC plane of ``sample``: the hypothesis with the
    most points within ``threshold`` (then the lowest RMS distance of those), refitted by least
    squares to them; None when no hypothesis holds 3 points."""
    normals, offsets = _hypotheses(sample, config)
    counts = np.zeros(len(normals), np.int64)
    block = max(1, RANSAC_BLOCK // max(len(sample), 1))
    for start in range(0, len(normals), block):
        d = sample @ normals[start : start + block].T
        d += offsets[start : start + block]
        np.abs(d, out=d)
        counts[start : start + block] = np.count_nonzero(d < threshold, axis=0)
    counts[~normals.any(axis=1)] = 0
    # ties in the inlier count go to the lowest RMS distance, then to the first drawn
    tied = np.flatnonzero(counts == counts.max())
    d = np.abs(sample @ normals[tied].T + offsets[tied])
    rms = np.sqrt(np.where(d < threshold, d * d, 0.0).sum(axis=0) / max(int(counts.max()), 1))
    best = int(tied[np.argmin(rms)])
    if counts[best] < 3:
        return None
    inliers = np.abs(sample @ normals[best] + offsets[best]) < threshold
    centroid, vt = _fit_plane(sample[inliers])
    return vt[2], -float(vt[2] @ centroid)


def _ransac(
    points: np.ndarray, threshold: float, config: SurfaceConfig, narrow: bool = True
) -> np.ndarray:
    """Indices of the inliers of the best plane of ``points``, repeatably.

    The hypothesis is found on at most ``ransac_sample`` points (a seeded subsample): all
    ``iterations`` seeded hypotheses are scored at once in NumPy (``_best_plane``: most inliers,
    then the lowest RMS distance, as Open3D's ``segment_plane`` scores them, with no early stop),
    so the same input gives the same planes. The hypothesis is then refined on all points:
    least-squares plane of the inliers, inliers again (three times); with the adaptive
    threshold, the inlier slab narrows to 3 sigma of this plane's own residuals (robust MAD), so
    that a near, precise plane does not swallow the bottoms of the objects on it while a far,
    noisy one keeps its points.
    """
    sample = points
    if len(points) > config.ransac_sample:
        rng = np.random.default_rng(config.seed)
        sample = points[rng.choice(len(points), config.ransac_sample, replace=False)]
    plane = _best_plane(sample, threshold, config)
    if plane is None:
        return np.zeros(0, dtype=np.int64)
    normal, offset = plane
    scale = np.linalg.norm(normal)
    if not np.isfinite(scale) or scale == 0:
        return np.zeros(0, dtype=np.int64)
    inliers = np.flatnonzero(np.abs(points @ normal + offset) < threshold * scale)
    slab = threshold
    for _ in range(3):
        if len(inliers) < 10:
            break
        centroid, vt = _fit_plane(points[inliers])
        residuals = (points - centroid) @ vt[2]
        if narrow and config.distance_threshold is None:
            # this plane's own noise (a depth sensor's grows with range): 3 sigma, never wider
            # than the cloud-wide threshold that found it
            sigma = 1.4826 * float(np.median(np.abs(residuals[inliers])))
            slab = float(np.clip(3.0 * sigma, config.min_threshold, threshold))
        inliers = np.flatnonzero(np.abs(residuals) < slab)
    return inliers


def _fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's SVD of the centred points: (centroid (3,), V^T (3, 3)), rows by spread."""
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    return centroid, vt


def _spacing(points: np.ndarray) -> float:
    """[m] median nearest-neighbour distance (of at most 20000 seeded sample points to the
    whole cloud, so that sampling does not inflate it)."""
    from scipy.spatial import cKDTree

    if len(points) < 2:
        return 0.0
    sample = points
    if len(points) > 20000:
        sample = points[np.random.default_rng(0).choice(len(points), 20000, replace=False)]
    distances, _ = cKDTree(points).query(sample, k=2)
    return float(np.median(distances[:, 1]))


def _adaptive_threshold(points: np.ndarray, config: SurfaceConfig) -> tuple[float, float | None]:
    """(threshold [m], noise sigma [m] or None) from the dominant plane's residuals."""
    if config.distance_threshold is not None:
        return config.distance_threshold, None
    inliers = _ransac(points, config.coarse_threshold, config, narrow=False)
    if len(inliers) < 10:
        return config.coarse_threshold, None
    centroid, vt = _fit_plane(points[inliers])
    residuals = (points[inliers] - centroid) @ vt[2]
    sigma = 1.4826 * float(np.median(np.abs(residuals - np.median(residuals))))
    return float(np.clip(3.0 * sigma, config.min_threshold, config.max_threshold)), sigma


def _patches(
    points: np.ndarray, weights: np.ndarray, cell: float, config: SurfaceConfig
) -> list[_Patch]:
    """Split one plane's inliers into connected patches on a 2D occupancy grid.

    Before labelling, empty cells with at least 5 of 8 occupied neighbours are filled (twice):
    the holes that sparse sampling leaves inside a patch; this bridges gaps of one cell, so gaps
    of 2 cells or more (``cluster_gap`` is 3) keep patches apart. Then the grid is opened (3x3):
    strips under 3 cells wide vanish, such as the thin lines that perpendicular faces leave in a
    plane's inlier slab (a box side crossing a board), while solid patches keep their shape.
    Points in cells removed by the opening belong to no patch.
    """
    from scipy import ndimage

    centroid, vt = _fit_plane(points)
    uv = (points - centroid) @ vt[:2].T
    ij = np.floor((uv - uv.min(axis=0)) / cell).astype(np.int64)
    shape = tuple(ij.max(axis=0) + 1)
    if shape[0] * shape[1] > 50_000_000:  # a plane kilometres wide: no sensible scene
        raise InputError(
            f"plane spans {shape} grid cells of {cell} m; is the cloud in metres?", "cloud"
        )
    grid = np.zeros(shape, dtype=bool)
    grid[ij[:, 0], ij[:, 1]] = True
    square = np.ones((3, 3), dtype=bool)
    for _ in range(2):  # fill the holes of sparse sampling: empty cells with 5+ full neighbours
        neighbours = ndimage.convolve(grid.astype(np.int8), square.astype(np.int8), mode="constant")
        grid |= neighbours >= 5
    grid = ndimage.binary_opening(np.pad(grid, 1), structure=square)[1:-1, 1:-1]
    labels, count = ndimage.label(grid, structure=square)
    point_labels = labels[ij[:, 0], ij[:, 1]]
    cells_per_label = np.bincount(labels.ravel(), minlength=count + 1)
    points_per_label = np.bincount(point_labels, weights=weights, minlength=count + 1)
    patches = []
    for label in range(1, count + 1):
        area = float(cells_per_label[label]) * cell * cell
        if points_per_label[label] >= config.min_points and area >= config.min_area:
            mine = point_labels == label
            if np.count_nonzero(mine) >= 3:
                patches.append(_Patch(points[mine], int(points_per_label[label]), area))
    return patches


def _orient(
    normal: np.ndarray,
    point: np.ndarray,
    scene: np.ndarray,
    threshold: float,
    config: SurfaceConfig,
) -> float:
    """+1 or -1: the sign that turns ``normal`` to the free side of the plane through ``point``.

    1. Towards the sensor, when its position is known and it is not (nearly) in the plane: a
       sensor only sees the free side of a surface.
    2. A horizontal plane (normal within ``horizontal_angle`` of z): +z. The default world is z
       up, so support surfaces (tables, floors) face up.
    3. Otherwise towards the side that holds most of the scene's other points (further than
       3 thresholds from the plane): a wall or board faces the room in front of it.
    """
    if config.viewpoint is not None:
        height = float((np.asarray(config.viewpoint) - point) @ normal)
        if abs(height) > max(5.0 * threshold, 0.05):
            return 1.0 if height > 0 else -1.0
    if abs(normal[2]) >= math.cos(config.horizontal_angle):
        return 1.0 if normal[2] > 0 else -1.0
    distance = (scene - point) @ normal
    far = np.abs(distance) > 3.0 * threshold
    above = int(np.count_nonzero(distance[far] > 0))
    below = int(np.count_nonzero(far)) - above
    return 1.0 if above >= below else -1.0


def _min_area_angle(uv: np.ndarray) -> float:
    """[rad] direction of an edge of the smallest rectangle around ``uv`` (N, 2): rotating
    calipers on the convex hull (one of the rectangle's edges lies on a hull edge)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = uv[ConvexHull(uv).vertices]
    except (QhullError, ValueError):
        return 0.0
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), 0.5 * np.pi))
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    u = hull[:, 0] * c + hull[:, 1] * s  # (angles, vertices)
    v = -hull[:, 0] * s + hull[:, 1] * c
    areas = np.ptp(u, axis=1) * np.ptp(v, axis=1)
    return float(angles[np.argmin(areas)])


def _extent(
    points: np.ndarray, centroid: np.ndarray, axes: np.ndarray, config: SurfaceConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(centre point (3,), symmetric extent (2, 2)) of ``points`` along ``axes``, robustly."""
    uv = (points - centroid) @ axes.T
    p = config.extent_percentile
    lo, hi = np.percentile(uv, [p, 100.0 - p], axis=0)
    # the p and 100 - p percentiles of a uniform spread cover 1 - 2p/100 of its width
    half = 0.5 * (hi - lo) / (1.0 - 2.0 * p / 100.0)
    return centroid + 0.5 * (lo + hi) @ axes, np.stack([-half, half], axis=1)


def _signed_frame(first: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(2, 3) right-handed in-plane axes: ``first`` with its largest component made positive
    (a deterministic sign), then ``normal x first``."""
    first = first * (1.0 if first[np.argmax(np.abs(first))] > 0 else -1.0)
    return np.stack([first, np.cross(normal, first)])


def _surface(
    patch: _Patch, scene: np.ndarray, threshold: float, config: SurfaceConfig
) -> tuple[Surface, float]:
    """(surface, tightest rectangle area [m^2]) of one patch."""
    centroid, vt = _fit_plane(patch.points)
    normal = vt[2] * _orient(vt[2], centroid, scene, threshold, config)
    svd_axes = _signed_frame(vt[0], normal)
    # the smallest enclosing rectangle: its area filters small surfaces whatever the axes (the
    # SVD axes of a square are arbitrary, and a square's rectangle along its diagonals is twice
    # its area), and its edges are the axes when config.axes == "min_area"
    angle = _min_area_angle((patch.points - centroid) @ svd_axes.T)
    first = math.cos(angle) * svd_axes[0] + math.sin(angle) * svd_axes[1]
    tight = _signed_frame(first, normal)
    tight_point, tight_extent = _extent(patch.points, centroid, tight, config)
    sizes = tight_extent[:, 1] - tight_extent[:, 0]
    if sizes[1] > sizes[0]:  # longest side first, as the SVD orders its axes
        tight = _signed_frame(tight[1], normal)
        tight_point, tight_extent = _extent(patch.points, centroid, tight, config)
    tight_area = float(np.prod(sizes))
    if config.axes == "min_area":
        axes, point, extent = tight, tight_point, tight_extent
    else:
        axes = svd_axes
        point, extent = _extent(patch.points, centroid, axes, config)
    return Surface("", normal, point, axes, extent, patch.count), tight_area


def extract_surfaces(
    cloud: Any, config: SurfaceConfig | None = None, demo: np.ndarray | None = None
) -> list[Surface]:
    """Planar surfaces of a point cloud, largest first.

    Parameters
    ----------
    cloud : (N, 3) array [m] or ``open3d.geometry.PointCloud``; non-finite points are ignored.
    config : extraction parameters (``SurfaceConfig()`` by default).
    demo : (M, 3) [m] positions of a demonstration in the same frame, if known: each normal
        then points to the side the demonstration is on (``face_demo``).

    Returns
    -------
    list of ``Surface`` with ids ``surface-0``, ``surface-1``, ... by decreasing inlier count;
    empty when the cloud holds no plane large enough.
    """
    return extract(cloud, config, demo).surfaces


def extract(
    cloud: Any, config: SurfaceConfig | None = None, demo: np.ndarray | None = None
) -> Extraction:
    """``extract_surfaces`` with its diagnostics (threshold, noise, spacing)."""
    config = config or SurfaceConfig()
    points, weights = _voxel_downsample(_as_points(cloud), config.voxel_size)
    state = Extraction()
    if len(points) < config.ransac_n or weights.sum() < config.min_points:
        return state
    state.spacing = _spacing(points)
    state.threshold, state.noise = _adaptive_threshold(points, config)
    # grid cells of a third of the gap separate patches further apart than the gap (the hole
    # filling bridges single empty cells), and must be coarse enough for it to fill a sparse patch
    cell = max(config.cluster_gap / 3.0, 2.5 * state.spacing)
    remaining, remaining_weights = points, weights
    found: list[Surface] = []
    attempts = 0
    while len(remaining) >= config.ransac_n and attempts < 3 * config.max_planes:
        attempts += 1
        inliers = _ransac(remaining, state.threshold, config)
        if len(inliers) < config.ransac_n or remaining_weights[inliers].sum() < config.min_points:
            break
        for patch in _patches(remaining[inliers], remaining_weights[inliers], cell, config):
            surface, rectangle = _surface(patch, points, state.threshold, config)
            # both over-estimate the true area (grid: partly covered boundary cells; rectangle:
            # non-rectangular shapes), so the smaller is the tighter figure
            if min(patch.area, rectangle) >= config.min_area:
                found.append(surface)
        keep = np.ones(len(remaining), dtype=bool)
        keep[inliers] = False
        remaining, remaining_weights = remaining[keep], remaining_weights[keep]
    found.sort(key=lambda s: -s.points)
    state.surfaces = face_demo(
        [
            Surface(f"surface-{k}", s.normal, s.point, s.axes, s.extent, s.points)
            for k, s in enumerate(found[: config.max_planes])
        ],
        demo,
    )
    return state
