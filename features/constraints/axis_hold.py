"""``axis_hold``: one object axis stays within ``tolerance`` of a world ``direction`` ("keep it
upright"); rotation about that axis is free.

Made from an approved ``axis_hold`` feature (its ``axis`` in the object frame, ``direction`` in
the world and ``tolerance``, else the file's detector setting). Overlapping axis holds whose
axes, or whose directions, differ by more than the larger tolerance contradict (one cone cannot
stand for both). Others merge into one over the union: the length-weighted mean axis and mean
direction, and the tolerance widened so that every merged hold's motion still lies inside
(``max_i tolerance_i + angle(axis_i, axis) + angle(direction_i, direction)``: the demonstration
keeps what it was approved for, as a merged speed limit keeps the largest limit). An axis hold
overlapping an approved ``orientation_hold`` contradicts it when the hold's orientation puts the
axis further from ``direction`` than the two tolerances together.

Judge: ``max_angle`` [rad], the largest angle between the object's axis in the world,
``R(t) axis``, and ``direction`` over the interval, within ``tolerance`` (``tilt_error`` is its
excess, 0 when held). Rows: that angle as a cosine, ``direction . R_k axis >= cos(aim tolerance
+ slack)`` at every knot of the interval (``direction . R axis = vec(R) . vec(direction
axis^T)``, linear in the rotation), aimed at ``margin`` of the tolerance; nothing about the
rotation about the axis. Drawing: a cone of half-angle ``tolerance`` about ``direction`` (and an
arrow along it) on the path at the middle of the interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.features.constraints.base import (
    AxisAttitude,
    CompileConfig,
    CompileContext,
    Cone,
    Constraint,
    Contradiction,
    Draft,
    Drawing,
    JudgeConfig,
    Measure,
    ObjectMotion,
    Vec3,
    Verdict,
    angle,
    overlap,
    rounded,
    unit,
    weighted_mean,
)

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.moves import RigidMove


def axis_angles(rotation: Rotation, axis: Any, direction: Any) -> np.ndarray:
    """Angles (N,) [rad] between the object ``axis`` (3,) turned into the world by ``rotation``
    (N object2world rotations) and the world ``direction`` (3,)."""
    cos = rotation.apply(np.asarray(axis, float)) @ np.asarray(direction, float)
    return np.arccos(np.clip(cos, -1.0, 1.0))


@dataclass(frozen=True, kw_only=True)
class AxisHold(Constraint):
    """Keep the object ``axis`` (unit, object frame) within ``tolerance`` [rad] of ``direction``
    (unit, world frame)."""

    kind: ClassVar[str] = "axis_hold"
    feature: ClassVar[str] = "axis_hold"
    ORDER: ClassVar[int] = 65
    COLOR: ClassVar[tuple[float, float, float]] = (0.25, 0.30, 0.65)
    SCHEMA: ClassVar[dict[str, Any]] = {
        "required": ["axis", "direction", "tolerance"],
        "properties": {
            "axis": {"$ref": "#/$defs/vector3"},
            "direction": {"$ref": "#/$defs/vector3"},
            "tolerance": {"$ref": "#/$defs/nonnegative"},
        },
    }

    axis: Vec3  # unit, object frame
    direction: Vec3  # unit, world frame
    tolerance: float  # [rad]

    # ----- compile --------------------------------------------------------------------------
    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        return {"direction": move.vector(self.direction)}  # the axis is in the object frame

    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        return {
            "axis": unit(feature["axis"]),
            "direction": unit(feature["direction"]),
            "tolerance": rounded(ctx.tolerance(feature, "axis_hold")),
        }

    @classmethod
    def conflict(cls, a: dict, b: dict, config: CompileConfig) -> str | None:
        allowed = max(a["tolerance"], b["tolerance"])
        for key, what in (("axis", "held object axes"), ("direction", "held directions")):
            between = angle(a[key], b[key])
            if between > allowed:
                return f"{what} differ by {math.degrees(between):.1f} deg, more than the tolerance"
        return None

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        axis = unit(weighted_mean(group, "axis"))
        direction = unit(weighted_mean(group, "direction"))
        widest = max(
            d.fields["tolerance"]
            + angle(d.fields["axis"], axis)
            + angle(d.fields["direction"], direction)
            for d in group
        )
        return {"axis": axis, "direction": direction, "tolerance": _round_up(widest)}

    @classmethod
    def relate(cls, drafts: list[Draft], config: CompileConfig) -> Contradiction | None:
        holds = [d for d in drafts if d.kind == "orientation_hold"]
        for d in (d for d in drafts if d.kind == cls.kind):
            for h in holds:
                if overlap(d, h) < config.min_overlap:
                    continue
                world = Rotation.from_quat(h.fields["orientation"]).apply(d.fields["axis"])
                between = angle(world, d.fields["direction"])
                if between > d.fields["tolerance"] + h.fields["tolerance"]:
                    return Contradiction(
                        h,
                        d,
                        f"the held orientation puts the held axis {math.degrees(between):.1f} "
                        "deg from its direction, more than both tolerances",
                    )
        return None

    # ----- optimiser ------------------------------------------------------------------------
    def rows(self, ctx: KnotContext) -> None:
        import casadi as ca

        index = ctx.knots(self)
        aim = ctx.aim("aim", ctx.aims.margin)
        tolerance = ctx.param("tolerance", self.tolerance)
        slack = ctx.slack(math.pi - ctx.aims.margin * self.tolerance)
        axis = ctx.param("axis", self.axis)  # (3, 1) object frame
        direction = ctx.param("direction", self.direction)  # (3, 1) world
        # direction . R axis = sum_ij d_i R_ij a_j = vec(R) . vec(d a^T) (column-major vecs)
        outer = ca.reshape(ca.mtimes(direction, axis.T), 9, 1)
        cos = ca.mtimes(outer.T, ctx.rotations(index))  # (1, n)
        ctx.leq(ca.cos(aim * tolerance + slack) - cos)

    def demands(self, config: JudgeConfig) -> tuple:
        return (AxisAttitude(self.t_start, self.t_end, self.axis, self.direction, self.tolerance),)

    # ----- judge ----------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        worst = float(axis_angles(motion.rotation[inside], self.axis, self.direction).max())
        return Verdict(
            (Measure("max_angle", "axis angle", worst, self.tolerance, "rad"),),
            {"tilt_error": max(worst - self.tolerance, 0.0)},
        )

    # ----- drawing --------------------------------------------------------------------------
    def drawing(self) -> Drawing:
        base = super().drawing()
        cone = Cone(self.direction, self.tolerance, 0.5 * (self.t_start + self.t_end))
        return Drawing(base.id, base.label, base.color, base.t_start, base.t_end, cones=(cone,))


def _round_up(value: float) -> float:
    """``value`` rounded up to the spec's digits (a widened tolerance stays wide enough)."""
    return rounded(math.ceil(value * 1e6) / 1e6)
