"""``orientation_hold``: the object's orientation stays within ``tolerance`` of ``orientation``.

Made from an approved ``orientation_hold`` feature (its ``orientation`` and ``tolerance``).
Overlapping holds whose orientations differ by more than the sum of their tolerances
contradict; others merge (length-weighted mean rotation, the larger tolerance).

Judge: ``max_angle`` [rad], the largest rotation angle to ``orientation`` over the interval,
within ``tolerance`` (``orientation_error`` is its excess over the tolerance, 0 when held).
Rows: that angle, as a cosine, at every knot of the interval, aimed at ``margin`` of it.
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
    JudgeConfig,
    Measure,
    ObjectMotion,
    Quat,
    Verdict,
    largest,
    quat_angle,
    rounded,
    unit,
    weights,
)

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.moves import RigidMove


@dataclass(frozen=True, kw_only=True)
class OrientationHold(Constraint):
    """Keep the object2world orientation within ``tolerance`` [rad] of ``orientation``."""

    kind: ClassVar[str] = "orientation_hold"
    feature: ClassVar[str] = "orientation_hold"
    ORDER: ClassVar[int] = 60
    COLOR: ClassVar[tuple[float, float, float]] = (0.10, 0.80, 0.80)
    SCHEMA: ClassVar[dict[str, Any]] = {
        "required": ["orientation", "tolerance"],
        "properties": {
            "orientation": {"$ref": "#/$defs/quaternion"},
            "tolerance": {"$ref": "#/$defs/nonnegative"},
        },
    }

    orientation: Quat  # object2world (qx, qy, qz, qw)
    tolerance: float  # [rad]

    # ----- compile --------------------------------------------------------------------------
    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        return {"orientation": move.orientation(self.orientation)}

    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        return {
            "orientation": unit(feature["orientation"]),
            "tolerance": rounded(feature["tolerance"]),
        }

    @classmethod
    def conflict(cls, a: dict, b: dict, config: CompileConfig) -> str | None:
        angle = quat_angle(a["orientation"], b["orientation"])
        if angle > a["tolerance"] + b["tolerance"]:
            return f"held orientations differ by {math.degrees(angle):.1f} deg"
        return None

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        quats = Rotation.from_quat([d.fields["orientation"] for d in group])
        quat = quats.mean(weights=weights(group)).as_quat()
        return {
            "orientation": unit(quat if quat[3] >= 0 else -quat),
            "tolerance": largest(group, "tolerance"),
        }

    # ----- optimiser ------------------------------------------------------------------------
    def rows(self, ctx: KnotContext) -> None:
        index = ctx.knots(self)
        slack = ctx.slack(math.pi - ctx.aims.margin * self.tolerance)
        rotation = ctx.param("rotation", Rotation.from_quat(self.orientation).as_matrix())
        tolerance = ctx.param("tolerance", self.tolerance)
        ctx.within_angle(index, rotation, tolerance, ctx.aim("aim", ctx.aims.margin), slack)

    def path_keys(self):
        q = np.asarray(self.orientation)
        return [], [(self.t_start, q), (self.t_end, q)]

    def demands(self, config: JudgeConfig) -> tuple:
        return (Attitude(self.t_start, self.t_end, self.orientation, self.tolerance),)

    # ----- judge ----------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        target = Rotation.from_quat(self.orientation)
        angle = float((target.inv() * motion.rotation[inside]).magnitude().max())
        return Verdict(
            (Measure("max_angle", "orientation error", angle, self.tolerance, "rad"),),
            {"orientation_error": max(angle - self.tolerance, 0.0)},
        )
