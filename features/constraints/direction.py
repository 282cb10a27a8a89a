"""``direction``: while the object moves, its velocity stays within ``tolerance`` of ``direction``.

Made from an approved ``constant_direction`` feature (its ``direction``; its ``tolerance``, else
the file's detector setting). Overlapping directions further apart than the larger tolerance
contradict; others merge (length-weighted mean direction, the larger tolerance).

Judge: ``direction_error`` [rad], the largest angle between the velocity and ``direction`` over
the samples of the interval where the object moves (speed >= ``v_rest``), within ``tolerance``
(10 deg when the spec gives none). A direction at rest is undefined: samples at rest are not
judged, and an interval spent entirely at rest holds (error 0, ``moving_fraction`` 0).

Rows, at every knot of the interval with the judge's velocities: the convex cone
``sqrt(|v_perp|^2 + eps^2) - eps <= tan(aim tolerance) v_par`` (one branch, forward only; at
rest it allows no sideways motion). The smoothing ``eps`` is chosen from the tolerance, the aim
and ``v_rest`` so that every knot that satisfies the row and moves (speed >= ``v_rest``) lies
within the tolerance as the judge measures it: ``eps = (tan^2 tol - tan^2 a) v_rest cos(tol) /
(2 tan a)``, ``a = aim tol``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tacit.features.constraints.base import (
    CompileConfig,
    CompileContext,
    Constraint,
    Draft,
    Heading,
    JudgeConfig,
    Measure,
    ObjectMotion,
    Vec3,
    Verdict,
    angle,
    largest,
    rounded,
    unit,
    weighted_mean,
)

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.moves import RigidMove

EPS_FLOOR = 1e-6  # [m/s] smallest smoothing of the lateral speed (the row stays smooth)


def cone_smoothing(tolerance: float, aimed: float, v_rest: float) -> float:
    """``eps`` [m/s] of the direction row aimed at ``aimed`` [rad] (see the module docstring)."""
    t_aim = math.tan(aimed)
    if t_aim <= 1e-12:
        return EPS_FLOOR
    eps = (math.tan(tolerance) ** 2 - t_aim**2) * v_rest * math.cos(tolerance) / (2.0 * t_aim)
    return max(eps, EPS_FLOOR)


@dataclass(frozen=True, kw_only=True)
class Direction(Constraint):
    """Move along ``direction`` (unit, world) within ``tolerance`` [rad] while moving."""

    kind: ClassVar[str] = "direction"
    feature: ClassVar[str] = "constant_direction"
    ORDER: ClassVar[int] = 50
    COLOR: ClassVar[tuple[float, float, float]] = (0.95, 0.75, 0.10)
    SCHEMA: ClassVar[dict[str, Any]] = {
        "required": ["direction"],
        "properties": {
            "direction": {"$ref": "#/$defs/vector3"},
            "tolerance": {"$ref": "#/$defs/nonnegative"},
        },
    }

    direction: Vec3  # unit, world frame
    tolerance: float | None = None  # [rad]

    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        return {"direction": move.vector(self.direction)}

    def cone(self, config: JudgeConfig) -> float:
        """The angle [rad] that decides held: ``tolerance``, else the judge's default."""
        return config.direction_tolerance if self.tolerance is None else self.tolerance

    # ----- compile --------------------------------------------------------------------------
    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        tol = ctx.tolerance(feature, "constant_direction")
        return {"direction": unit(feature["direction"]), "tolerance": rounded(tol)}

    @classmethod
    def conflict(cls, a: dict, b: dict, config: CompileConfig) -> str | None:
        between = angle(a["direction"], b["direction"])
        if between > max(a["tolerance"], b["tolerance"]):
            return f"directions differ by {math.degrees(between):.1f} deg, more than the tolerance"
        return None

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        return {
            "direction": unit(weighted_mean(group, "direction")),
            "tolerance": largest(group, "tolerance"),
        }

    # ----- optimiser ------------------------------------------------------------------------
    def rows(self, ctx: KnotContext) -> None:
        import casadi as ca

        index = ctx.knots(self)
        tol = self.cone(ctx.judge)
        aim = ctx.aim("aim", ctx.aims.margin)
        eps_value = cone_smoothing(tol, ctx.aims.margin * tol, ctx.judge.v_rest)
        eps = ctx.aim("smoothing", eps_value, at_tolerance=EPS_FLOOR)
        d = ctx.param("direction", self.direction)
        v = ctx.velocity(index)
        v_par = ca.mtimes(d.T, v)
        v_perp = v - ca.mtimes(d, v_par)
        # sqrt(|v_perp|^2 + eps^2) - eps, written so that it is exactly 0 at rest
        perp2 = ca.sum1(v_perp**2)
        lateral = perp2 / (ca.sqrt(perp2 + eps**2) + eps)
        ctx.leq(lateral - ca.tan(aim * ctx.param("tolerance", tol)) * v_par - ctx.slack())

    def slack_scale(self, config: JudgeConfig) -> float:
        """The slack is a lateral speed [m/s]: the cone's width at the slowest speed judged."""
        return math.tan(self.cone(config)) * config.v_rest

    def demands(self, config: JudgeConfig) -> tuple:
        return (Heading(self.t_start, self.t_end, self.direction, self.cone(config)),)

    # ----- judge ----------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        moving = inside & (motion.speed >= config.v_rest)
        error = 0.0  # no moving sample: nothing deviates
        if moving.any():
            unit_v = motion.velocity[moving] / motion.speed[moving, None]
            cos = np.clip(unit_v @ np.asarray(self.direction), -1.0, 1.0)
            error = float(np.arccos(cos).max())
        return Verdict(
            (Measure("direction_error", "direction error", error, self.cone(config), "rad"),),
            {"moving_fraction": float(moving.sum() / inside.sum())},
        )
