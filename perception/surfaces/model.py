"""The surface and the extraction settings: ``Surface``, ``SurfaceConfig`` and their checks.

A ``Surface`` is one bounded planar patch in the ``surfaces.json`` layout (docs/formats.md);
``SurfaceConfig`` holds the parameters of plane extraction (``extraction``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from tacit.core.errors import InputError
from tacit.perception.surfaces.facing import demo_side

SURFACES_FORMAT = "tacit.surfaces"
SURFACES_VERSION = 1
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
