"""``surface_contact``: the reference point stays ``offset`` above a plane, along a recorded path.

Made from an approved ``surface_proximity`` feature: ``plane`` is its surface in the features
file (``normal``, ``point``, and ``axes``/``extent`` for drawing), ``offset`` its measured
``distance``, ``path`` the demonstration every ``1 / path_rate`` s (and at the end) projected
onto the plane at ``offset``, ``surface`` the surface id. Overlapping contacts with one surface
merge (length-weighted offset, the path re-sampled over the union); contacts with different
surfaces never merge.

Judge: ``surface_distance_error`` [m], the largest ``|height - offset|``, within the surface
tolerance (2 mm), and ``path_error`` [m], the largest in-plane distance to the path at the same
time (linear in time between path samples), within the path tolerance (1 cm); both decide
``held``. Rows: the same two distances at every knot of the interval, aimed at ``margin``.
Downstream the path is projected onto the plane and lifted by ``offset``
(:meth:`SurfaceContact.targets`): moving the plane along its normal moves the contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tacit.core.errors import InputError
from tacit.features.constraints.base import (
    CompileContext,
    Constraint,
    Draft,
    Drawing,
    JudgeConfig,
    Measure,
    ObjectMotion,
    Place,
    PlaneDrawing,
    Vec3,
    Verdict,
    floats,
    rounded,
    unit,
    unit_floats,
    weighted_mean,
)

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.moves import RigidMove


@dataclass(frozen=True)
class Plane:
    """A plane in the world: unit ``normal`` to the free side, a ``point`` on it [m].

    ``axes`` (two unit in-plane axes) and ``extent`` ([[u_min, u_max], [v_min, v_max]] [m] along
    them from ``point``) are optional and only used to draw the surface.
    """

    normal: Vec3
    point: Vec3
    axes: tuple[Vec3, Vec3] | None = None
    extent: tuple[tuple[float, float], tuple[float, float]] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", unit_floats(self.normal))
        object.__setattr__(self, "point", floats(self.point))
        if self.axes is not None:
            object.__setattr__(self, "axes", tuple(floats(a) for a in self.axes))
        if self.extent is not None:
            object.__setattr__(self, "extent", tuple(floats(e) for e in self.extent))

    @classmethod
    def from_dict(cls, data: dict) -> Plane:
        return cls(data["normal"], data["point"], data.get("axes"), data.get("extent"))

    def moved(self, move: RigidMove) -> Plane:
        """The plane moved rigidly: normal and axes turned, point moved, extent kept (it is
        measured along the axes from the point)."""
        axes = None if self.axes is None else tuple(move.vector(a) for a in self.axes)
        return Plane(move.vector(self.normal), move.point(self.point), axes, self.extent)

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"normal": list(self.normal), "point": list(self.point)}
        if self.axes is not None:
            out["axes"] = [list(a) for a in self.axes]
        if self.extent is not None:
            out["extent"] = [list(e) for e in self.extent]
        return out

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (M,) [m] of world points (M, 3) above the plane."""
        return (np.asarray(points, float) - self.point) @ np.asarray(self.normal)


def plane_path(
    ctx: CompileContext, t_start: float, t_end: float, plane: Plane, offset: float
) -> list[list[float]]:
    """[t, x, y, z] samples: the demo on [t_start, t_end] (spec time) at ``offset`` above the
    plane, every ``1 / path_rate`` s from ``t_start`` and at ``t_end``."""
    step = 1.0 / ctx.config.path_rate
    times = t_start + step * np.arange(int(math.floor((t_end - t_start) / step + 1e-9)) + 1)
    if t_end - times[-1] > 1e-3 * step:
        times = np.append(times, t_end)
    if len(times) < 2:
        times = np.array([t_start, t_end])
    position, _ = ctx.demo.sample(times + ctx.t0)
    normal = np.asarray(plane.normal)
    position = position - np.outer(plane.height(position) - offset, normal)
    times = np.asarray(rounded(times))
    return [[float(t), *rounded(p)] for t, p in zip(times, position, strict=True)]


@dataclass(frozen=True, kw_only=True)
class SurfaceContact(Constraint):
    """Keep the reference point ``offset`` [m] above ``plane`` along ``path`` ([t, x, y, z])."""

    kind: ClassVar[str] = "surface_contact"
    feature: ClassVar[str] = "surface_proximity"
    ORDER: ClassVar[int] = 20
    COLOR: ClassVar[tuple[float, float, float]] = (0.10, 0.55, 0.95)
    SCHEMA: ClassVar[dict[str, Any]] = {
        "required": ["plane", "offset", "path"],
        "properties": {
            "surface": {"type": ["string", "integer"]},
            "plane": {"$ref": "#/$defs/plane"},
            "offset": {"type": "number"},
            "path": {"type": "array", "items": {"$ref": "#/$defs/path_sample"}, "minItems": 2},
        },
    }
    DEFS: ClassVar[dict[str, Any]] = {
        "plane": {
            "type": "object",
            "description": "normal: unit, pointing to the free side; point: on the plane; axes "
            "and extent (optional, for drawing): the surface's in-plane axes and "
            "[[u_min,u_max],[v_min,v_max]] along them from point",
            "required": ["normal", "point"],
            "additionalProperties": False,
            "properties": {
                "normal": {"$ref": "#/$defs/vector3"},
                "point": {"$ref": "#/$defs/vector3"},
                "axes": {
                    "type": "array",
                    "items": {"$ref": "#/$defs/vector3"},
                    "minItems": 2,
                    "maxItems": 2,
                },
                "extent": {
                    "type": "array",
                    "items": {
                        "type": "array",
                        "items": {"type": "number"},
                        "minItems": 2,
                        "maxItems": 2,
                    },
                    "minItems": 2,
                    "maxItems": 2,
                },
            },
        },
        "path_sample": {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 4,
            "maxItems": 4,
            "description": "[t, x, y, z]: time [s] and world position [m] of the reference point",
        },
    }
    CONVERT: ClassVar[dict[str, Any]] = {
        "plane": lambda v: v if isinstance(v, Plane) else Plane.from_dict(v),
        "path": lambda v: tuple(floats(s) for s in v),
        "surface": lambda v: v if isinstance(v, str) else int(v),
    }

    plane: Plane
    offset: float  # [m]
    path: tuple[tuple[float, float, float, float], ...]
    surface: str | int | None = None

    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        """The plane and its in-plane path move together (the path's times stay)."""
        samples = np.asarray(self.path, float)
        moved = np.column_stack([samples[:, 0], move.points(samples[:, 1:])])
        return {"plane": self.plane.moved(move), "path": tuple(map(tuple, moved.tolist()))}

    def retime_fields(self, scale: float) -> dict[str, Any]:
        samples = np.asarray(self.path, float)
        samples[:, 0] *= scale
        return {"path": tuple(map(tuple, samples.tolist()))}

    def targets(self) -> tuple[np.ndarray, np.ndarray]:
        """Times (M,) [s] and world positions (M, 3) [m]: the path on the plane at ``offset``."""
        samples = np.asarray(self.path, float)
        points = samples[:, 1:]
        normal = np.asarray(self.plane.normal)
        points = points - np.outer(self.plane.height(points) - self.offset, normal)
        return samples[:, 0], points

    def targets_at(self, t: np.ndarray) -> np.ndarray:
        """The path's target positions (n, 3) [m] at times ``t`` (n,) [s], linear in time."""
        path_t, path_xyz = self.targets()
        return np.stack([np.interp(t, path_t, col) for col in path_xyz.T], axis=-1)

    # ----- the spec file --------------------------------------------------------------------
    @classmethod
    def validate(cls, doc: dict, path: str, where: str) -> None:
        from tacit.features.checks import TIME_SLACK, check_nonzero

        check_nonzero(doc["plane"]["normal"], f"{path}.plane.normal", where)
        samples = doc["path"]
        for j, sample in enumerate(samples):
            t = sample[0]
            if not doc["t_start"] - TIME_SLACK <= t <= doc["t_end"] + TIME_SLACK:
                raise InputError(
                    f"expected a time within [t_start, t_end] = [{doc['t_start']!r}, "
                    f"{doc['t_end']!r}], got {t!r}",
                    f"{where}: {path}.path[{j}][0]",
                )
            if j and t <= samples[j - 1][0]:
                raise InputError(
                    f"expected times increasing along the path, got {t!r} after "
                    f"{samples[j - 1][0]!r}",
                    f"{where}: {path}.path[{j}][0]",
                )

    # ----- compile --------------------------------------------------------------------------
    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        sid = feature["surface"]
        if sid not in ctx.surfaces:
            known = ", ".join(repr(s) for s in ctx.surfaces)
            known = known or "none (detect was run without --scene)"
            raise InputError(
                f"surface {sid!r} is not in the file's surfaces (listed: {known})",
                f"{ctx.where}: $.features[{draft.index[0]}].surface",
            )
        surface = ctx.surfaces[sid]
        plane = Plane(
            normal=unit(surface["normal"]),
            point=rounded(surface["point"]),
            axes=None if "axes" not in surface else [unit(a) for a in surface["axes"]],
            extent=None if "extent" not in surface else [rounded(e) for e in surface["extent"]],
        )
        offset = rounded(feature["distance"])
        return {
            "plane": plane,
            "offset": offset,
            "path": plane_path(ctx, draft.t_start, draft.t_end, plane, offset),
            "surface": sid,
        }

    @classmethod
    def group_key(cls, fields: dict[str, Any]) -> Any:
        return fields["surface"]

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        first = group[0].fields
        offset = weighted_mean(group, "offset")
        path = plane_path(ctx, merged.t_start, merged.t_end, first["plane"], offset)
        return {**first, "offset": offset, "path": path}

    # ----- optimiser ------------------------------------------------------------------------
    def rows(self, ctx: KnotContext) -> None:
        import casadi as ca

        path = np.asarray(self.path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 4 or len(path) < 2:
            raise InputError("expected a path of [t, x, y, z] samples", f"{ctx.where}.path")
        index = ctx.knots(self)
        aim = ctx.aim("aim", ctx.aims.margin)
        slack = ctx.slack()
        normal = ctx.param("normal", self.plane.normal)
        point = ctx.param("point", self.plane.point)
        offset = ctx.param("offset", self.offset)
        targets = ctx.param("targets", self.targets_at(ctx.t[index]).T)  # (3, n)
        p = ctx.positions(index)
        height = ca.mtimes(normal.T, p - ca.repmat(point, 1, len(index)))  # (1, n)
        surface_tol = ctx.param("surface_tolerance", ctx.judge.surface_tolerance)
        ctx.leq((height - offset) ** 2 - (aim * surface_tol + slack) ** 2)
        d = p - targets
        d_plane = d - ca.mtimes(normal, ca.mtimes(normal.T, d))
        path_tol = ctx.param("path_tolerance", ctx.judge.path_tolerance)
        ctx.leq(ca.sum1(d_plane**2) - (aim * path_tol + slack) ** 2)

    def path_keys(self):
        times, points = self.targets()
        return list(zip(times, points, strict=True)), []

    def demands(self, config: JudgeConfig) -> tuple:
        times, points = self.targets()
        tolerance = math.hypot(config.surface_tolerance, config.path_tolerance)
        return (Place(tuple(times), tuple(map(tuple, points)), tolerance),)

    # ----- judge ----------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        points = motion.position[inside]
        distance = float(np.abs(self.plane.height(points) - self.offset).max())
        normal = np.asarray(self.plane.normal)
        delta = points - self.targets_at(motion.t[inside])
        in_plane = delta - np.outer(delta @ normal, normal)
        path_error = float(np.linalg.norm(in_plane, axis=1).max())
        return Verdict(
            (
                Measure(
                    "surface_distance_error",
                    "surface distance error",
                    distance,
                    config.surface_tolerance,
                    "m",
                ),
                Measure(
                    "path_error", "in-plane path error", path_error, config.path_tolerance, "m"
                ),
            )
        )

    # ----- drawing --------------------------------------------------------------------------
    def drawing(self) -> Drawing:
        base = super().drawing()
        plane = PlaneDrawing(
            self.plane.normal,
            self.plane.point,
            self.plane.axes,
            self.plane.extent,
            tuple(tuple(float(v) for v in s[1:4]) for s in self.path),
        )
        return Drawing(base.id, base.label, base.color, base.t_start, base.t_end, planes=(plane,))
