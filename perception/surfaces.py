"""Planar surfaces from a point cloud (docs/formats.md; PAPER section 4.2).

Method, in the order ``extract_surfaces`` applies it:

1. drop non-finite points; voxel-downsample (``voxel_size``) so that point counts measure area
   rather than sensor density, and big clouds stay fast;
2. repeated RANSAC (Open3D ``segment_plane``) on the points not yet explained, repeatably: a
   seeded subsample, a fixed seed and no early stop (see ``_ransac``), then least-squares
   refinement on all points. The inlier distance is adaptive by default: a first coarse RANSAC
   (``coarse_threshold``) on the whole cloud finds the dominant plane, its residuals give a
   robust noise estimate ``sigma = 1.4826 * MAD``, and the threshold is ``clip(3 sigma, min,
   max)``; each plane's inlier slab then narrows to 3 sigma of its own residuals (a depth
   sensor's noise grows with range), never wider than that threshold;
3. each plane's inliers are split into connected patches by a 2D occupancy grid on their in-plane
   coordinates (``_patches``: cells of ``cluster_gap / 3``, or 2.5 point spacings if coarser;
   holes filled, opened, 8-connected ``scipy.ndimage.label``): two patches of one plane further
   apart than ``cluster_gap`` are two surfaces;
4. per patch, the paper's SVD: ``M = U S V^T`` of the centred patch points; the columns of ``V``
   are the axes, the first two span the plane (largest spread first), the third is the normal.
   The in-plane SVD axes are principal directions: well defined for an elongated patch, noisy
   for a nearly square one (about 1.5 deg for a 0.7 x 0.9 m table) and arbitrary for a square
   (whose rectangle along the diagonals is twice its area). ``axes="min_area"`` instead takes
   the edges of the smallest enclosing rectangle (rotating calipers on the convex hull; the
   normal is still the SVD's), which recovers a rectangular table's edges to a few tenths of a
   degree; the default stays the paper's (docs/formats.md).
   The extent along the axes is robust: the ``extent_percentile`` and ``100 - extent_percentile``
   percentiles (0.5 / 99.5 by default) of the in-plane coordinates, so a few stray inliers do
   not stretch it, widened by ``1 / (1 - 2 p / 100)`` (what those percentiles miss of a uniformly
   sampled rectangle). ``point`` is the centre of that rectangle, so the extent is symmetric;
5. patches with fewer than ``min_points`` points or less than ``min_area`` area are dropped; the
   area is the smaller of the occupied grid area (cells times cell area, so sparse scatter counts
   little) and the smallest enclosing rectangle's (both over-estimate the true area). The grid
   is opened (3x3 erosion then dilation) first, which removes the thin lines that
   perpendicular faces leave in a plane's inlier slab;
6. the normal is turned to the free side: the side the demonstration is on, when a demo is given
   (``demo`` positions; ``face_demo``: a tilted table, a wall or a board is used from the side
   the object moves on, whatever the cloud suggests); else (see ``_orient``) towards the sensor
   when its position is known (``viewpoint``; an RGB-D camera; an organised PCD's VIEWPOINT),
   unless the sensor lies in the plane itself; else ``+z`` for a plane within
   ``horizontal_angle`` of horizontal (the default world is z up with the table top at z = 0,
   so a table's normal is +z); else towards the side that holds most of the rest of the scene
   (a wall faces the room);
7. surfaces are listed largest first by inlier count, ids ``surface-0``, ``surface-1``, ...

``points`` counts the original cloud's points in the surface's voxels: the paper's "surface with
the maximum number of visible points" is the primary one. (Fitting uses the voxel centroids, so
that dense near-sensor regions do not outweigh the rest of a patch.)
``axes[0] x axes[1] = normal`` (right-handed).

``surfaces.json``::

    {"format": "tacit.surfaces", "version": 1, "source": "scene.ply", "parameters": {...},
     "surfaces": [{"id": "surface-0", "normal": [nx, ny, nz], "point": [x, y, z],
                   "axes": [[ux, uy, uz], [vx, vy, vz]],
                   "extent": [[u_min, u_max], [v_min, v_max]], "points": 1234}, ...]}

All lengths in metres, in the cloud's frame (the world frame for a scene).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import read_json, write_json

SURFACES_FORMAT = "tacit.surfaces"
SURFACES_VERSION = 1
# suffixes open3d.io.read_point_cloud understands
CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts")
UNIT_TOLERANCE = 1e-3  # [1] how far from 1 a stored normal / axis norm may be


@dataclass(frozen=True)
class SurfaceConfig:
    """Parameters of plane extraction (units beside each field)."""

    voxel_size: float = 0.01  # [m] voxel downsampling before fitting; 0 = use every point
    distance_threshold: float | None = None  # [m] RANSAC inlier distance; None = adaptive
    coarse_threshold: float = 0.03  # [m] inlier distance of the noise-estimating first pass
    min_threshold: float = 0.004  # [m] lower clip of the adaptive threshold
    max_threshold: float = 0.04  # [m] upper clip of the adaptive threshold
    ransac_n: int = 3  # [1] points per RANSAC hypothesis
    iterations: int = 1000  # [1] RANSAC iterations per plane
    ransac_sample: int = 5000  # [1] RANSAC hypotheses come from at most this many points
    min_points: int = 100  # [1] fewest cloud points a surface may have
    min_area: float = 0.01  # [m^2] smallest occupied area a surface may have
    max_planes: int = 8  # [1] most surfaces returned
    cluster_gap: float = 0.04  # [m] patches of one plane further apart than this are separate
    extent_percentile: float = 0.5  # [%] robust extent: this and 100 - this percentile
    axes: str = "svd"  # "svd": principal directions (the paper); "min_area": tightest rectangle
    horizontal_angle: float = math.radians(30.0)  # [rad] a normal this close to z is horizontal
    viewpoint: tuple[float, float, float] | None = None  # [m] sensor position, if known
    seed: int = 0  # RANSAC seed (o3d.utility.random.seed), for repeatable results

    def __post_init__(self) -> None:
        checks = {
            "voxel_size": (self.voxel_size >= 0, ">= 0 m"),
            "distance_threshold": (
                self.distance_threshold is None or self.distance_threshold > 0,
                "> 0 m or None (adaptive)",
            ),
            "coarse_threshold": (self.coarse_threshold > 0, "> 0 m"),
            "min_threshold": (
                0 < self.min_threshold <= self.max_threshold,
                "in (0, max_threshold]",
            ),
            "ransac_n": (self.ransac_n >= 3, "an integer >= 3"),
            "iterations": (self.iterations >= 1, "an integer >= 1"),
            "ransac_sample": (self.ransac_sample >= 10, "an integer >= 10"),
            "min_points": (self.min_points >= 3, "an integer >= 3"),
            "min_area": (self.min_area >= 0, ">= 0 m^2"),
            "max_planes": (self.max_planes >= 1, "an integer >= 1"),
            "cluster_gap": (self.cluster_gap > 0, "> 0 m"),
            "extent_percentile": (0 <= self.extent_percentile < 50, "in [0, 50) %"),
            "horizontal_angle": (0 <= self.horizontal_angle <= math.pi / 2, "in [0, pi/2] rad"),
            "axes": (self.axes in ("svd", "min_area"), '"svd" or "min_area"'),
        }
        for name, (ok, expected) in checks.items():
            if not ok:
                raise InputError(
                    f"expected {expected}, got {getattr(self, name)!r}", f"surfaces.{name}"
                )
        if self.viewpoint is not None:
            vp = np.asarray(self.viewpoint, dtype=float)
            if vp.shape != (3,) or not np.isfinite(vp).all():
                raise InputError("expected 3 finite numbers x,y,z", "surfaces.viewpoint")
            object.__setattr__(self, "viewpoint", tuple(float(v) for v in vp))

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["viewpoint"] = None if self.viewpoint is None else list(self.viewpoint)
        return data


@dataclass(frozen=True, eq=False)
class Surface:
    """One bounded planar patch.

    id: ``surface-<k>``. normal: (3,) unit, pointing to the free side. point: (3,) [m] on the
    plane, the centre of the extent rectangle. axes: (2, 3) unit in-plane axes from the SVD,
    ``axes[0] x axes[1] = normal``. extent: (2, 2) [m] ``[[u_min, u_max], [v_min, v_max]]``
    along the axes, relative to ``point``. points: inlier count.
    """

    id: str
    normal: np.ndarray
    point: np.ndarray
    axes: np.ndarray
    extent: np.ndarray
    points: int = 0
    inferred: bool = False  # inferred from the motion (``features.detectors.surface_inference``)

    def __post_init__(self) -> None:
        for name, shape in (
            ("normal", (3,)),
            ("point", (3,)),
            ("axes", (2, 3)),
            ("extent", (2, 2)),
        ):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ValueError(f"Surface.{name}: expected shape {shape}, got {value.shape}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "points", int(self.points))
        object.__setattr__(self, "inferred", bool(self.inferred))

    @property
    def offset(self) -> float:
        """[m] plane offset d in ``normal . x = d``."""
        return float(self.normal @ self.point)

    @property
    def size(self) -> np.ndarray:
        """(2,) [m] extent lengths along the two axes."""
        return self.extent[:, 1] - self.extent[:, 0]

    @property
    def area(self) -> float:
        """[m^2] area of the extent rectangle."""
        return float(np.prod(self.size))

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) [m] distance of ``points`` (N, 3) from the plane, positive on the free side."""
        points = np.asarray(points, dtype=float)
        return (points - self.point) @ self.normal

    def in_plane(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) [m] coordinates of ``points`` (N, 3) along ``axes``, relative to ``point``."""
        points = np.asarray(points, dtype=float)
        return (points - self.point) @ self.axes.T

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: the projection of ``points`` (N, 3) lies inside the extent grown by
        ``margin`` [m] on every side. Distance from the plane is not checked."""
        uv = self.in_plane(points)
        lo = self.extent[:, 0] - margin
        hi = self.extent[:, 1] + margin
        return np.all((uv >= lo) & (uv <= hi), axis=-1)

    def corners(self) -> np.ndarray:
        """(4, 3) [m] the extent rectangle's corners, counter-clockwise about the normal."""
        (u0, u1), (v0, v1) = self.extent
        uv = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]])
        return self.point + uv @ self.axes

    def flipped(self) -> Surface:
        """The same plane seen from its other side: the normal reversed, and the second axis
        with it (``axes[0] x axes[1] = normal`` still holds; the extent along it mirrors)."""
        (u0, u1), (v0, v1) = self.extent
        return replace(
            self,
            normal=-self.normal,
            axes=np.stack([self.axes[0], -self.axes[1]]),
            extent=np.array([[u0, u1], [-v1, -v0]]),
        )

    def facing(self, points: np.ndarray) -> Surface:
        """This surface with its normal on the side of ``points`` (N, 3) [m] (a demonstration's
        positions): the side the object moves on is the free side (see ``demo_side``)."""
        return self.flipped() if demo_side(self, points) < 0 else self

    def to_dict(self) -> dict[str, Any]:
        doc = {
            "id": self.id,
            "normal": [float(v) for v in self.normal],
            "point": [float(v) for v in self.point],
            "axes": [[float(v) for v in row] for row in self.axes],
            "extent": [[float(v) for v in row] for row in self.extent],
            "points": int(self.points),
        }
        if self.inferred:
            doc["inferred"] = True
        return doc

    @classmethod
    def from_dict(cls, data: Any, where: str = "surface") -> Surface:
        """Validate and build a surface; errors name ``where`` plus the field."""
        if not isinstance(data, dict):
            raise InputError(f"expected an object, got {type(data).__name__}", where)
        missing = [k for k in ("id", "normal", "point", "axes", "extent") if k not in data]
        if missing:
            raise InputError(f"missing field(s) {', '.join(missing)}", where)
        ident = data["id"]
        if isinstance(ident, int) and not isinstance(ident, bool):
            ident = str(ident)  # the features schema allows integer ids
        if not isinstance(ident, str) or not ident:
            raise InputError(f"expected a non-empty string, got {ident!r}", f"{where}.id")
        normal = _numbers(data["normal"], (3,), f"{where}.normal")
        point = _numbers(data["point"], (3,), f"{where}.point")
        axes = _numbers(data["axes"], (2, 3), f"{where}.axes")
        extent = _numbers(data["extent"], (2, 2), f"{where}.extent")
        for name, vectors in (("normal", normal[None]), ("axes", axes)):
            norms = np.linalg.norm(vectors, axis=1)
            if np.any(np.abs(norms - 1.0) > UNIT_TOLERANCE):
                raise InputError(
                    f"expected unit vector(s), got norm(s) {norms.round(4)}", f"{where}.{name}"
                )
        if np.any(np.abs(axes @ normal) > 1e-2) or abs(axes[0] @ axes[1]) > 1e-2:
            raise InputError(
                "expected axes orthogonal to each other and to the normal", f"{where}.axes"
            )
        if np.any(extent[:, 0] > extent[:, 1]):
            raise InputError(
                "expected [[u_min, u_max], [v_min, v_max]] with min <= max", f"{where}.extent"
            )
        count = data.get("points", 0)
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise InputError(f"expected a non-negative integer, got {count!r}", f"{where}.points")
        inferred = data.get("inferred", False)
        if not isinstance(inferred, bool):
            raise InputError(f"expected true or false, got {inferred!r}", f"{where}.inferred")
        return cls(ident, _unit(normal), point, _unit(axes), extent, count, inferred)


FACING_MARGIN = 0.05  # [m] demo samples this far outside a surface's extent still vote
FACING_DEADBAND = 0.001  # [m] samples this close to the plane do not vote


def demo_side(surface: Any, points: np.ndarray) -> int:
    """+1 when ``points`` (N, 3) [m] lie mostly on the side ``surface``'s normal points to,
    -1 when mostly behind it, 0 when they do not say (none over the extent).

    Only samples over the surface (inside its extent grown by ``FACING_MARGIN``; a surface
    without an extent counts all) and off the plane by more than ``FACING_DEADBAND`` vote; the
    majority decides. A demonstration happens in the free space, so where the object moves over
    a surface is its free side, whatever the cloud or the sensor suggested (a table that is not
    level in the robot's frame, a wall, a board seen from behind).
    """
    get = surface.get if isinstance(surface, dict) else lambda k, d=None: getattr(surface, k, d)
    normal = np.asarray(get("normal"), float).reshape(3)
    point = np.asarray(get("point"), float).reshape(3)
    points = np.asarray(points, float).reshape(-1, 3)
    points = points[np.isfinite(points).all(axis=1)]
    rel = points - point
    over = np.ones(len(points), bool)
    axes, extent = get("axes"), get("extent")
    if axes is not None and extent is not None:
        uv = rel @ np.asarray(axes, float).reshape(2, 3).T
        ext = np.asarray(extent, float).reshape(2, 2)
        over = np.all((uv >= ext[:, 0] - FACING_MARGIN) & (uv <= ext[:, 1] + FACING_MARGIN), 1)
    d = rel[over] @ normal
    above = int(np.count_nonzero(d > FACING_DEADBAND))
    below = int(np.count_nonzero(d < -FACING_DEADBAND))
    return 0 if above == below else (1 if above > below else -1)


def face_demo(surfaces: Sequence[Any], points: np.ndarray | None) -> list[Any]:
    """Every surface turned so that its free side is the side the demonstration is on.

    ``surfaces``: ``Surface`` objects or surfaces-format dicts (returned as the same type, a
    dict's other keys kept); ``points`` (N, 3) [m] the demo's positions (None: unchanged).
    Surfaces inferred from the motion itself (``inferred`` true) already face it: kept as they are.
    """
    if points is None:
        return list(surfaces)
    out = []
    for surface in surfaces:
        inferred = (
            surface.get("inferred", False)
            if isinstance(surface, dict)
            else getattr(surface, "inferred", False)
        )
        if inferred or demo_side(surface, points) >= 0:
            out.append(surface)
        elif isinstance(surface, Surface):
            out.append(surface.flipped())
        else:
            doc = dict(surface)
            doc["normal"] = [-float(v) for v in surface["normal"]]
            if surface.get("axes") is not None:
                a, b = (np.asarray(v, float) for v in surface["axes"])
                doc["axes"] = [a.tolist(), (-b).tolist()]
                if surface.get("extent") is not None:
                    (u0, u1), (v0, v1) = surface["extent"]
                    doc["extent"] = [[u0, u1], [-v1, -v0]]
            out.append(doc)
    return out


def _unit(vectors: np.ndarray) -> np.ndarray:
    """Normalise rows, leaving rows that are unit to 1e-12 bit-identical (exact round trips)."""
    norms = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.where(np.abs(norms - 1.0) < 1e-12, vectors, vectors / norms)


def _numbers(value: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise InputError(f"expected numbers of shape {list(shape)}", where) from err
    if array.shape != shape or not np.isfinite(array).all():
        raise InputError(f"expected finite numbers of shape {list(shape)}, got {value!r}", where)
    return array


# ----------------------------------------------------------------------------- extraction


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


def _o3d_cloud(points: np.ndarray):
    import open3d as o3d

    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points)))


def _ransac(
    points: np.ndarray, threshold: float, config: SurfaceConfig, narrow: bool = True
) -> np.ndarray:
    """Indices of the inliers of the best plane of ``points``, repeatably.

    Open3D's ``segment_plane`` finds the hypothesis on at most ``ransac_sample`` points (a seeded
    subsample). With its default early stop, Open3D 0.20 returned different planes from run to
    run of the same seeded call (multi-threaded RANSAC), so it runs all iterations
    (``probability=1.0``) with a fixed seed: the same input then gives the same planes. The
    hypothesis is then refined on all points: least-squares plane of the inliers, inliers again
    (three times); with the adaptive threshold, the inlier slab narrows to 3 sigma of this
    plane's own residuals (robust MAD), so that a near, precise plane does not swallow the
    bottoms of the objects on it while a far, noisy one keeps its points.
    """
    import open3d as o3d

    sample = points
    if len(points) > config.ransac_sample:
        rng = np.random.default_rng(config.seed)
        sample = points[rng.choice(len(points), config.ransac_sample, replace=False)]
    o3d.utility.random.seed(config.seed)
    model, _ = _o3d_cloud(sample).segment_plane(
        distance_threshold=threshold,
        ransac_n=config.ransac_n,
        num_iterations=config.iterations,
        probability=1.0,
    )
    normal, offset = np.asarray(model[:3], dtype=float), float(model[3])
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


# ----------------------------------------------------------------------------- files


def read_cloud(path: str | os.PathLike) -> tuple[np.ndarray, tuple[float, float, float] | None]:
    """Read a point cloud file: ((N, 3) finite points [m], sensor position or None).

    The sensor position comes from an organised PCD's ``VIEWPOINT`` header (an organised cloud
    comes straight from a depth sensor; PCL stores the sensor pose there, the origin by default).
    Open3D prints a warning and returns an empty cloud for a file it cannot parse: that, a
    missing file and a cloud without finite points are ``InputError``s naming the file.
    """
    import open3d as o3d

    path = Path(path)
    if not path.is_file():
        raise InputError("scene file not found", str(path))
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise InputError(
            f"unsupported scene file type {suffix or '(none)'}: expected a point cloud "
            f"({', '.join(CLOUD_SUFFIXES)}) or a surfaces .json",
            str(path),
        )
    previous = o3d.utility.get_verbosity_level()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    try:
        with _quiet_stderr():  # the PLY reader prints its complaints from C
            cloud = o3d.io.read_point_cloud(str(path), remove_nan_points=False)
    except (RuntimeError, ValueError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read point cloud ({err})", str(path)) from err
    finally:
        o3d.utility.set_verbosity_level(previous)
    points = np.asarray(cloud.points, dtype=float)
    if len(points) == 0:
        raise InputError(
            f"not a readable {suffix[1:].upper()} point cloud, or it holds no points", str(path)
        )
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) == 0:
        raise InputError("the point cloud holds no finite points", str(path))
    viewpoint = _pcd_viewpoint(path) if suffix == ".pcd" else None
    return points, viewpoint


@contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence file descriptor 2 (C libraries' own messages) for the duration of the block."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _pcd_viewpoint(path: Path) -> tuple[float, float, float] | None:
    """The VIEWPOINT translation of an organised PCD (HEIGHT > 1), else None."""
    header: dict[str, list[str]] = {}
    try:
        with open(path, "rb") as handle:
            for _ in range(20):
                line = handle.readline().decode("ascii", errors="replace").strip()
                if not line or line.startswith("#"):
                    continue
                key, *values = line.split()
                header[key.upper()] = values
                if key.upper() == "DATA":
                    break
        height = int(header.get("HEIGHT", ["1"])[0])
        viewpoint = [float(v) for v in header.get("VIEWPOINT", ["0", "0", "0"])[:3]]
    except (OSError, ValueError, IndexError):
        return None
    return tuple(viewpoint) if height > 1 else None  # type: ignore[return-value]


def read_surfaces(path: str | os.PathLike) -> list[Surface]:
    """Surfaces from a ``surfaces.json`` (``tacit.surfaces``) or a features file's ``surfaces``."""
    data = read_json(path)
    where = str(path)
    if not isinstance(data, dict):
        raise InputError('expected a JSON object with "format" and "surfaces"', where)
    fmt = data.get("format")
    if fmt not in (SURFACES_FORMAT, "tacit.features"):
        raise InputError(
            f'format: expected "{SURFACES_FORMAT}" (or "tacit.features"), got {fmt!r}', where
        )
    if fmt == SURFACES_FORMAT and data.get("version") != SURFACES_VERSION:
        raise InputError(
            f"version: expected {SURFACES_VERSION}, got {data.get('version')!r}", where
        )
    items = data.get("surfaces")
    if not isinstance(items, list):
        raise InputError("surfaces: expected a list of surfaces", where)
    surfaces = [Surface.from_dict(item, f"{where}: surfaces[{k}]") for k, item in enumerate(items)]
    ids = [s.id for s in surfaces]
    if len(set(ids)) != len(ids):
        raise InputError("surfaces: ids are not unique", where)
    return surfaces


def write_surfaces(
    path: str | os.PathLike,
    surfaces: Sequence[Surface],
    source: str | None = None,
    config: SurfaceConfig | None = None,
) -> None:
    """Write a ``tacit.surfaces`` file atomically."""
    data: dict[str, Any] = {"format": SURFACES_FORMAT, "version": SURFACES_VERSION}
    if source is not None:
        data["source"] = source
    if config is not None:
        data["parameters"] = config.to_dict()
    data["surfaces"] = [s.to_dict() for s in surfaces]
    write_json(path, data)


def load_scene(
    path: str | os.PathLike, config: SurfaceConfig | None = None, demo: np.ndarray | None = None
) -> list[Surface]:
    """Surfaces of a scene file: a point cloud (extracted) or a surfaces / features JSON (read).

    A PCD's sensor viewpoint is used for normal orientation unless ``config.viewpoint`` is set;
    with ``demo`` positions (M, 3) [m] every normal, read or extracted, faces the demonstration.
    Every problem with the file is an ``InputError`` that names it.
    """
    path = Path(path)
    if path.suffix.lower() == ".json":
        return face_demo(read_surfaces(path), demo)
    config = config or SurfaceConfig()
    points, viewpoint = read_cloud(path)
    if config.viewpoint is None and viewpoint is not None:
        config = replace(config, viewpoint=viewpoint)
    return extract_surfaces(points, config, demo)


# ----------------------------------------------------------------------------- RGB-D


def read_intrinsics(path: str | os.PathLike):
    """``open3d.camera.PinholeCameraIntrinsic`` from an Open3D camera JSON (``width``,
    ``height``, column-major ``intrinsic_matrix``) or any camera file ``Camera.read`` takes (a
    tacit ``camera.json``, an OpenCV/ROS calibration YAML); distortion is ignored: depth images
    are taken as rectified."""
    import open3d as o3d

    from tacit.perception.camera import Camera

    where = str(path)
    data = read_json(path) if Path(path).suffix.lower() == ".json" else None
    if data is None or (isinstance(data, dict) and "fx" in data):
        camera = Camera.read(path)
        return o3d.camera.PinholeCameraIntrinsic(
            camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy
        )
    if not isinstance(data, dict):
        raise InputError("expected a JSON object of camera intrinsics", where)
    try:
        width, height = int(data["width"]), int(data["height"])
        k = _numbers(data["intrinsic_matrix"], (9,), f"{where}: intrinsic_matrix")
    except KeyError as err:
        raise InputError(
            f"missing field {err.args[0]!r}: expected width, height and intrinsic_matrix "
            "(Open3D) or fx, fy, cx, cy, width, height, dist (tacit camera.json)",
            where,
        ) from err
    except (TypeError, ValueError) as err:
        raise InputError(f"expected numbers ({err})", where) from err
    k = k.reshape(3, 3).T  # Open3D stores it column-major
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    if width <= 0 or height <= 0 or fx <= 0 or fy <= 0:
        raise InputError(
            f"expected positive width, height, fx, fy; got {width}, {height}, {fx}, {fy}", where
        )
    return o3d.camera.PinholeCameraIntrinsic(width, height, fx, fy, cx, cy)


def cloud_from_rgbd(
    color: str | os.PathLike,
    depth: str | os.PathLike,
    intrinsics: str | os.PathLike,
    depth_scale: float = 1000.0,
    depth_trunc: float = 5.0,
    camera2world: np.ndarray | None = None,
):
    """Back-project an RGB-D pair into an ``open3d.geometry.PointCloud``.

    color, depth: image files (depth 16-bit, ``depth_scale`` units per metre: 1000 for most
    sensors, 5000 for TUM RGB-D). intrinsics: see ``read_intrinsics``. depth_trunc [m]: farther
    depths are dropped. camera2world: (4, 4) pose of the camera (OpenCV axes: x right, y down, z
    forward) in the world; identity (camera frame) by default.
    """
    import open3d as o3d

    if depth_scale <= 0 or depth_trunc <= 0:
        raise InputError(
            f"expected positive depth_scale and depth_trunc, got {depth_scale}, {depth_trunc}",
            "rgbd",
        )
    intrinsic = read_intrinsics(intrinsics)
    images = []
    for path in (color, depth):
        if not Path(path).is_file():
            raise InputError("image file not found", str(path))
        image = o3d.io.read_image(str(path))
        if np.asarray(image).size == 0:
            raise InputError("not a readable image", str(path))
        images.append(image)
    color_image, depth_image = images
    shape = np.asarray(depth_image).shape
    if np.asarray(depth_image).ndim != 2:
        raise InputError(f"expected a single-channel depth image, got shape {shape}", str(depth))
    if shape != (intrinsic.height, intrinsic.width):
        raise InputError(
            f"depth image is {shape[1]}x{shape[0]} but the intrinsics say "
            f"{intrinsic.width}x{intrinsic.height}",
            str(depth),
        )
    if np.asarray(color_image).shape[:2] != shape:
        raise InputError(
            f"colour image size {np.asarray(color_image).shape[:2]} differs from "
            f"the depth image's {shape}",
            str(color),
        )
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        color_image,
        depth_image,
        depth_scale=depth_scale,
        depth_trunc=depth_trunc,
        convert_rgb_to_intensity=False,
    )
    camera2world = np.eye(4) if camera2world is None else np.asarray(camera2world, dtype=float)
    if camera2world.shape != (4, 4):
        raise InputError(f"expected a (4, 4) camera2world matrix, got {camera2world.shape}", "rgbd")
    world2camera = np.linalg.inv(camera2world)
    cloud = o3d.geometry.PointCloud.create_from_rgbd_image(rgbd, intrinsic, world2camera)
    if len(cloud.points) == 0:
        raise InputError(
            f"no valid depth within {depth_trunc} m (is depth_scale {depth_scale} right?)",
            str(depth),
        )
    return cloud


def load_rgbd_scene(
    color: str | os.PathLike,
    depth: str | os.PathLike,
    intrinsics: str | os.PathLike,
    depth_scale: float = 1000.0,
    camera2world: np.ndarray | None = None,
    config: SurfaceConfig | None = None,
    depth_trunc: float = 5.0,
) -> list[Surface]:
    """Surfaces of an RGB-D pair; normals face the camera (its centre is the viewpoint)."""
    cloud = cloud_from_rgbd(color, depth, intrinsics, depth_scale, depth_trunc, camera2world)
    config = config or SurfaceConfig()
    if config.viewpoint is None:
        centre = np.zeros(3) if camera2world is None else np.asarray(camera2world)[:3, 3]
        config = replace(config, viewpoint=tuple(float(v) for v in centre))
    return extract_surfaces(cloud, config)
