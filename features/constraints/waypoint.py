"""``waypoint``: the object stays within ``tolerance`` of ``position`` for the whole interval.

Made from an approved ``intermediary_point`` (its ``position``; the tolerance from the compile
settings). An approved ``orientation_hold`` covering at least ``cover_fraction`` of the dwell
gives it its ``orientation`` and ``orientation_tolerance``. Overlapping waypoints more than
``merge_distance`` apart contradict; closer ones merge (length-weighted position, the larger
tolerance).

Judge: ``waypoint_error`` [m], the largest distance to ``position`` over the interval, within
``tolerance``; with an orientation also ``orientation_error`` [rad], the largest rotation angle to
it, within ``orientation_tolerance``. Rows: the same distance (squared) and angle (as a cosine)
at every knot of the interval, aimed at ``margin`` of each tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.features.constraints.base import (
    Attitude,
    CompileConfig,
    CompileContext,
    Constraint,
    Draft,
    Drawing,
    JudgeConfig,
    Measure,
    ObjectMotion,
    Place,
    Quat,
    Sphere,
    Vec3,
    Verdict,
    largest,
    overlap,
    rounded,
    weighted_mean,
)

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.moves import RigidMove


@dataclass(frozen=True, kw_only=True)
class Waypoint(Constraint):
    """Stay within ``tolerance`` [m] of ``position`` [m] for the whole interval."""

    kind: ClassVar[str] = "waypoint"
    feature: ClassVar[str] = "intermediary_point"
    ORDER: ClassVar[int] = 10
    COLOR: ClassVar[tuple[float, float, float]] = (0.85, 0.15, 0.15)
    SCHEMA: ClassVar[dict[str, Any]] = {
        "required": ["position", "tolerance"],
        "properties": {
            "position": {"$ref": "#/$defs/vector3"},
            "tolerance": {"$ref": "#/$defs/positive"},
            "orientation": {"$ref": "#/$defs/quaternion"},
            "orientation_tolerance": {"$ref": "#/$defs/nonnegative"},
        },
    }

    position: Vec3
    tolerance: float  # [m]
    orientation: Quat | None = None
    orientation_tolerance: float | None = None  # [rad]

    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        out: dict[str, Any] = {"position": move.point(self.position)}
        if self.orientation is not None:
            out["orientation"] = move.orientation(self.orientation)
        return out

    def rotation_tolerance(self, config: JudgeConfig) -> float:
        """``orientation_tolerance`` [rad], the judge's default when the spec gives none."""
        tol = self.orientation_tolerance
        return config.waypoint_orientation_tolerance if tol is None else tol

    # ----- compile --------------------------------------------------------------------------
    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        return {
            "position": rounded(feature["position"]),
            "tolerance": ctx.config.waypoint_tolerance,
        }

    @classmethod
    def conflict(cls, a: dict, b: dict, config: CompileConfig) -> str | None:
        gap = float(np.linalg.norm(np.subtract(a["position"], b["position"])))
        if gap > config.merge_distance:
            return f"the object cannot be at two places {gap:.3f} m apart at once"
        return None

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        return {
            "position": weighted_mean(group, "position"),
            "tolerance": largest(group, "tolerance"),
        }

    @classmethod
    def relate(cls, drafts: list[Draft], config: CompileConfig) -> None:
        """Give each waypoint the orientation of the approved hold that covers most of its
        dwell (at least ``cover_fraction`` of it)."""
        holds = [d for d in drafts if d.kind == "orientation_hold"]
        for wp in (d for d in drafts if d.kind == cls.kind):
            need = config.cover_fraction * max(wp.duration, 1e-9)
            best = max(holds, key=lambda h: overlap(h, wp), default=None)
            if best is None or overlap(best, wp) < need:
                continue
            wp.fields["orientation"] = best.fields["orientation"]
            wp.fields["orientation_tolerance"] = best.fields["tolerance"]
            wp.source = wp.source + [s for s in best.source if s not in wp.source]
        return None

    # ----- optimiser ------------------------------------------------------------------------
    def rows(self, ctx: KnotContext) -> None:
        index = ctx.knots(self)
        aim = ctx.aim("aim", ctx.aims.margin)
        rot_tol = self.rotation_tolerance(ctx.judge)
        upper = math.pi - ctx.aims.margin * rot_tol if self.orientation is not None else math.inf
        slack = ctx.slack(upper)
        point = ctx.param("position", self.position)
        ctx.within_distance(index, point, ctx.param("tolerance", self.tolerance), aim, slack)
        if self.orientation is not None:
            rotation = ctx.param("rotation", Rotation.from_quat(self.orientation).as_matrix())
            ctx.within_angle(index, rotation, ctx.param("rotation_tolerance", rot_tol), aim, slack)

    def path_keys(self):
        positions = [
            (self.t_start, np.asarray(self.position)),
            (self.t_end, np.asarray(self.position)),
        ]
        if self.orientation is None:
            return positions, []
        q = np.asarray(self.orientation)
        return positions, [(self.t_start, q), (self.t_end, q)]

    def demands(self, config: JudgeConfig) -> tuple:
        ends = (self.t_start, self.t_end)
        out: list = [Place(ends, (self.position, self.position), self.tolerance)]
        if self.orientation is not None:
            tolerance = self.rotation_tolerance(config)
            out.append(Attitude(self.t_start, self.t_end, self.orientation, tolerance))
        return tuple(out)

    # ----- judge ----------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        distance = np.linalg.norm(motion.position[inside] - np.asarray(self.position), axis=1)
        measures = [
            Measure("waypoint_error", "position error", float(distance.max()), self.tolerance, "m")
        ]
        if self.orientation is not None:
            target = Rotation.from_quat(self.orientation)
            angle = float((target.inv() * motion.rotation[inside]).magnitude().max())
            measures.append(
                Measure(
                    "orientation_error",
                    "orientation error",
                    angle,
                    self.rotation_tolerance(config),
                    "rad",
                )
            )
        return Verdict(tuple(measures))

    # ----- drawing --------------------------------------------------------------------------
    def drawing(self) -> Drawing:
        base = super().drawing()
        return Drawing(
            base.id,
            base.label,
            base.color,
            base.t_start,
            base.t_end,
            spheres=(Sphere(self.position, self.tolerance, "waypoints"),),
        )
